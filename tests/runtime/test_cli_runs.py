"""End to end on the real simulator: run -> log -> summary, replay --check, Ctrl-C park, calibration."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_amosctl, start_amosctl

from amosctl.profile import load_profile
from amosctl.runtime.calibration import Calibration, load_calibration
from amosctl.runtime.park import park_steps
from amosctl.tomlconfig import validate

pytestmark = pytest.mark.slow

SUMMARY_KEYS = {
    "driver", "profile", "world", "steps", "duration_s", "wall_s", "distance_m", "mean_speed_m_s",
    "energy_j", "energy_per_m_j", "fell", "gait", "mi", "searching_events", "elevation_events", "loop", "log",
}  # fmt: skip


def _mcap_counts(path: Path) -> dict[str, int]:
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    with open(path, "rb") as f:
        for _schema, channel, _msg in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


@pytest.fixture(scope="module")
def rough_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    tmp = tmp_path_factory.mktemp("rough")
    out = run_amosctl("run", "--profile", "rough", "--duration", "5", "--summary-json", "s.json", cwd=tmp)
    assert out.returncode == 0, out.stderr
    return tmp, json.loads((tmp / "s.json").read_text())


def test_run_rough_writes_a_whole_log_and_the_summary(rough_run: tuple[Path, dict]) -> None:
    tmp, summary = rough_run
    assert set(summary) >= SUMMARY_KEYS
    profile = load_profile("rough").profile
    assert summary["world"] == "rough" and summary["gait"] == "tetrapod" and summary["mi"] == 0.06
    assert summary["steps"] == math.ceil(5 / profile.loop.step_s - 1e-9)
    assert summary["forward_m"] > 0.05 and summary["fell"] is False
    # the summary rounds the speed to 0.1 mm/s: half of that is the absolute tolerance at a slow walk
    speed = summary["distance_m"] / summary["duration_s"]
    assert summary["mean_speed_m_s"] == pytest.approx(speed, rel=1e-3, abs=5e-5)
    assert summary["energy_per_m_j"] == pytest.approx(summary["energy_j"] / summary["distance_m"], rel=1e-3)
    assert set(summary["searching_events"]) == {"R1", "R2", "R3", "L1", "L2", "L3"}
    assert {"period_median_ms", "period_p99_ms", "overruns"} <= set(summary["loop"])
    log = tmp / summary["log"]
    assert log.is_file() and not Path(str(log) + ".active").exists()
    counts = _mcap_counts(log)  # the mcap library reads it back whole
    n = summary["steps"] + park_steps(profile.safety.park_time_s, profile.loop.step_s)
    assert counts["/amos/sensors"] == counts["/amos/motors"] == counts["/amos/controller"] == n


def test_replay_check_reports_zero(rough_run: tuple[Path, dict]) -> None:
    tmp, summary = rough_run
    out = run_amosctl("replay", summary["log"], "--check", "--json", cwd=tmp)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["steps"] == summary["steps"]
    assert report["max_abs_diff"] == 0.0 and report["first_divergent_step"] is None


def test_replay_check_finds_a_changed_command(rough_run: tuple[Path, dict], tmp_path: Path) -> None:
    """Copy the log with one recorded motor value changed: --check must name that step."""
    from amosctl.runtime.log import LogWriter, open_log

    tmp, summary = rough_run
    src = open_log(tmp / summary["log"])
    names = json.loads(src.run["snapshot_names"])
    meta = {k: v for k, v in src.run.items() if k not in ("log_format", "snapshot_names")}
    bad = tmp_path / "changed.mcap"
    with LogWriter(bad, meta, names) as w:
        for ev in src.events():
            w.write_event(ev.t, ev.kind, ev.data)
        for rec in src.steps():
            if rec.step == 77:
                rec.command.values[8] += 0.125
            snap = np.array([rec.snapshot[n] for n in names])
            w.write_step(rec.step, rec.t, rec.sensors, rec.command, snap)
    out = run_amosctl("replay", str(bad), "--check", "--json", cwd=tmp_path)
    assert out.returncode == 1
    report = json.loads(out.stdout)
    assert report["first_divergent_step"] == 77
    assert report["max_abs_diff"] == pytest.approx(0.125, abs=1e-12)
    assert report["max_diff_motor"] == 8


def _start_realtime_run(tmp: Path, log: Path) -> subprocess.Popen[str]:
    proc = start_amosctl("run", "--realtime", "--duration", "60", "--log", str(log), "--json", cwd=tmp)
    active = Path(str(log) + ".active")
    deadline = time.monotonic() + 60
    while not active.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(1.5)  # walking by now
    return proc


def test_sigint_parks_stops_and_finishes_the_log(tmp_path: Path) -> None:
    from amosctl.runtime.log import open_log

    log = tmp_path / "int.mcap"
    proc = _start_realtime_run(tmp_path, log)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    summary = json.loads(stdout)
    assert summary["ended"] == "interrupted" and summary["parked"] == "completed"
    assert log.is_file() and not Path(str(log) + ".active").exists()
    reader = open_log(log)  # strict: complete, footer, CRCs
    profile = load_profile("flat").profile
    n_park = park_steps(profile.safety.park_time_s, profile.loop.step_s)
    assert reader.summary().steps == summary["steps"] + n_park
    park = [e for e in reader.events() if e.kind == "park"]
    assert len(park) == 1 and park[0].data["step"] == summary["steps"]
    assert sum(1 for _ in _mcap_counts(log)) > 0


def test_second_sigint_aborts_the_park(tmp_path: Path) -> None:
    from amosctl.runtime.log import open_log

    log = tmp_path / "abort.mcap"
    proc = _start_realtime_run(tmp_path, log)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.4)  # the park takes 1.5 s in real time
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "park aborted" in stderr
    summary = json.loads(stdout)
    assert summary["parked"] == "aborted"
    reader = open_log(log)
    kinds = [e.kind for e in reader.events()]
    assert "park" in kinds and "park_aborted" in kinds
    profile = load_profile("flat").profile
    assert reader.summary().steps < summary["steps"] + park_steps(
        profile.safety.park_time_s, profile.loop.step_s
    )


def test_calibrate_converges_for_all_six_legs(tmp_path: Path) -> None:
    out_file = tmp_path / "cal.toml"
    out = run_amosctl(
        "calibrate-forward-models", "--driver", "sim", "--out", str(out_file), "--json",
        "--log", str(tmp_path / "cal.mcap"), cwd=tmp_path, timeout=170,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    fm = load_profile("flat").profile.controller.forward_model
    calibration, _ = load_calibration(out_file)
    assert calibration.all_converged
    for leg, r in report["legs"].items():
        assert r["converged"] and r["steps_to_convergence"] is not None, leg
        assert r["final_error"] < fm.stop_threshold
    assert (
        calibration.meta.driver == "sim"
        and calibration.meta.mi == load_profile("flat").profile.calibration.mi
    )
    # the file is the report, and it validates as a calibration on its own
    data = tomllib.loads(out_file.read_text())
    assert validate(Calibration, data).forward_models() == calibration.forward_models()


def test_shipped_calibration_is_made_by_the_command() -> None:
    calibration, path = load_calibration(load_profile("flat").profile.run.calibration)
    assert path.name == "amos2-sim.toml"
    assert "calibrate-forward-models" in path.read_text().splitlines()[0]
    assert calibration.all_converged and calibration.meta.driver == "sim"


def test_replay_driver_offset_and_loop(rough_run: tuple[Path, dict]) -> None:
    from amosctl.drivers.base import EndOfStream
    from amosctl.drivers.replay import ReplayDriver

    tmp, summary = rough_run
    log = tmp / summary["log"]
    step_s = load_profile("rough").profile.loop.step_s
    n = summary["steps"]
    skipped = math.ceil(2.0 / step_s - 1e-9)  # recorded steps with log time < 2 s

    def count(driver: ReplayDriver, limit: int) -> int:
        driver.open()
        driver.start()
        k = 0
        try:
            while k < limit:
                driver.read()
                k += 1
        except EndOfStream:
            pass
        driver.close()
        return k

    assert count(ReplayDriver(log), 10 * n) == n  # park steps are not replayed
    first = ReplayDriver(log, start_offset_s=2.0)
    assert count(first, 10 * n) == n - skipped
    assert count(ReplayDriver(log, loop=True), 3 * n) == 3 * n  # no end while looping


def test_replay_at_a_rate_is_paced(rough_run: tuple[Path, dict]) -> None:
    tmp, summary = rough_run
    out = run_amosctl("replay", summary["log"], "--rate", "20", "--json", cwd=tmp)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["steps"] == summary["steps"] and report["max_abs_diff"] == 0.0
    # paced at step_s / 20: it cannot take less than (steps - 1) periods
    assert report["wall_s"] >= (summary["steps"] - 1) * summary["duration_s"] / summary["steps"] / 20
    assert report["loop"]["nominal_ms"] == pytest.approx(summary["duration_s"] / summary["steps"] / 20 * 1e3)


def test_mission_run_reports_criteria_and_damage(tmp_path: Path) -> None:
    from amosctl.runtime.log import open_log

    mission = tmp_path / "m.toml"
    mission.write_text(
        'world = "flat"\ndamage = ["R2.CTr=limp@1"]\n'
        '[[segment]]\ngait = "tetrapod"\nduration_s = 3\n'
        '[[segment]]\ndirection = "stop"\nduration_s = 1\n'
        "[success]\nmin_forward_m = 0.01\nnot_fallen = true\n",
        encoding="utf-8",
    )
    out = run_amosctl("run", "--mission", str(mission), "--json", "--log", "m.mcap", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["ended"] == "mission" and summary["mission_passed"] is True
    names = {c["name"]: c for c in summary["criteria"]}
    assert set(names) == {"min_forward_m", "not_fallen", "completed"}
    assert names["min_forward_m"]["value"] == pytest.approx(summary["forward_m"], abs=1e-3)
    step_s = load_profile("flat").profile.loop.step_s
    assert summary["steps"] == math.ceil(4 / step_s - 1e-9)
    events = list(open_log(tmp_path / "m.mcap").events())
    damage = [e for e in events if e.kind == "damage"]
    assert len(damage) == 1 and damage[0].data["spec"] == "R2.CTr=limp@1"
    assert [e.data["index"] for e in events if e.kind == "segment"] == [0, 1]
    assert [e.data["to"] for e in events if e.kind == "direction"] == ["stop"]
    # an unreachable criterion: exit code 3 and the criterion named
    mission.write_text("[[segment]]\nduration_s = 1\n[success]\nmin_forward_m = 50\n", encoding="utf-8")
    out = run_amosctl("run", "--mission", str(mission), "--json", "--log", "m2.mcap", cwd=tmp_path)
    assert out.returncode == 3 and "min_forward_m" in out.stderr
    assert json.loads(out.stdout)["mission_passed"] is False


@pytest.mark.gl
def test_auto_gait_uses_the_camera_and_replays_exactly(tmp_path: Path) -> None:
    """gait auto on the simulator: classified inline in body time (not paced), terrain events, and still a
    bit-exact replay."""
    from amosctl.runtime.log import open_log

    out = run_amosctl(
        "run", "--gait", "auto", "--world", "loose", "--duration", "4", "--json", "--log", "auto.mcap",
        cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["loop"]["nominal_ms"] is None  # body time: the classifier runs inline, nothing is paced
    reader = open_log(tmp_path / "auto.mcap")
    assert sum(1 for _ in reader.frames()) > 0
    kinds = [e.kind for e in reader.events()]
    assert "terrain" in kinds and kinds.count("gait_switch") >= 1
    from amosctl.drivers.base import EndOfStream
    from amosctl.drivers.replay import ReplayDriver

    n_frames = sum(1 for _ in reader.frames())
    replayed = ReplayDriver(tmp_path / "auto.mcap", camera=True)
    replayed.start()
    with_camera = 0
    try:
        while True:
            reading = replayed.read()
            if reading.camera is not None:
                assert reading.camera.pixels.ndim == 3
                with_camera += 1
    except EndOfStream:
        pass
    assert with_camera == n_frames  # every frame back at its step (none were logged during the park)
    out = run_amosctl("replay", "auto.mcap", "--check", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["max_abs_diff"] == 0.0 and report["first_divergent_step"] is None


def test_a_full_disk_still_parks_and_reports(tmp_path: Path) -> None:
    """The log hits a real write error (file size limit): the robot parks, the summary names the error."""
    import resource

    def limit_file_size() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, 60_000))

    out = run_amosctl(
        "run", "--duration", "20", "--json", "--log", "full.mcap",
        cwd=tmp_path, timeout=120, preexec_fn=limit_file_size,
    )  # fmt: skip
    assert out.returncode == 1
    assert "cannot write log" in out.stderr and "Traceback" not in out.stderr
    summary = json.loads(out.stdout)
    assert summary["ended"] == "error" and summary["parked"] == "completed"
    assert 0 < summary["steps"] < math.ceil(20 / load_profile("flat").profile.loop.step_s)
    assert summary["log"].endswith(".active")
