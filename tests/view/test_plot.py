"""``amosctl plot``: figures of real simulator logs, the data each panel was drawn from, logs that lack a
panel's data, and bad inputs (exit 1 or 2 with a message, never a traceback)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from amosctl.robot import DEFAULT_STEP_S, LEG_NAMES, MotorCommand, SensorReading

SIZE = (800, 600)


def _run(path: Path, damage: list[str] | None = None) -> Path:
    from amosctl.app import RunRequest, run

    result = run(RunRequest(profile="flat", duration_s=5, mi=0.19, damage=damage or [], log=str(path)))
    assert result.error is None and result.log is not None
    return result.log


@pytest.fixture(scope="module")
def flat_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _run(tmp_path_factory.mktemp("flat") / "flat.mcap")


@pytest.fixture(scope="module")
def damaged_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _run(tmp_path_factory.mktemp("damaged") / "damaged.mcap", ["L2.FTi=limp@1"])


def _image(path: Path) -> np.ndarray:
    from matplotlib.image import imread

    return np.asarray(imread(path))


def _assert_drawn(path: Path, size: tuple[int, int] = SIZE) -> None:
    pixels = _image(path)
    assert pixels.shape[:2] == (size[1], size[0]), path
    rgb = pixels[..., :3]
    assert float(rgb.std()) > 0.02, f"{path} is blank"
    assert float(rgb.min()) < 0.2, f"{path} has nothing dark drawn"


@pytest.mark.slow
def test_a_simulator_log_gets_every_panel(flat_log: Path, tmp_path: Path) -> None:
    from amosctl.app.plot import PlotRequest, plot
    from amosctl.runtime.log import open_log

    result = plot(PlotRequest(log=str(flat_log), out=str(tmp_path / "figs"), leg="R2", size_px=SIZE))
    # the path panel reads the simulator's /amos/body/pose (docs/logging.md#the-body-in-the-log)
    assert list(result.files) == ["gait", "mi_terrain", "reflexes", "joints", "power", "path"]
    assert Path(result.files["joints"]).name == "joints-R2.png"
    for file in result.files.values():
        _assert_drawn(Path(file))
    assert "path" not in result.skipped
    assert any("terrain" in n for n in result.notes)  # a run without the camera has no terrain class

    steps = list(open_log(flat_log).steps(snapshot=False))
    gait = result.panels["gait"]
    assert gait.legs == LEG_NAMES and gait.swing.shape == (len(steps), 6)
    assert gait.swing.any() and (~gait.swing).any()  # the legs stepped
    joints = result.panels["joints"]
    assert joints.leg == "R2" and joints.commanded_deg.shape == (len(steps), 3)
    assert joints.measured_deg is not None  # the simulator reports its joint angles
    power = result.panels["power"]
    expected = sum(s.sensors.current_a * 5.0 * DEFAULT_STEP_S for s in steps)
    assert power.energy_j[-1] == pytest.approx(expected)
    mi = result.panels["mi_terrain"].mi
    assert mi is not None and np.nanmax(mi) == pytest.approx(0.19)
    assert result.as_dict()["drawn"] == list(result.files)


@pytest.mark.slow
def test_every_onset_of_the_log_is_marked_with_the_profiles_thresholds(
    damaged_log: Path, tmp_path: Path
) -> None:
    from amosctl.app.plot import PlotRequest, plot
    from amosctl.runtime.log import open_log

    events = [e for e in open_log(damaged_log).events() if e.kind in ("searching_onset", "elevation_onset")]
    assert events, "a limp FTi joint makes its leg search"
    result = plot(PlotRequest(log=str(damaged_log), out=str(tmp_path), size_px=SIZE))
    reflexes = result.panels["reflexes"]
    assert len(reflexes.onsets) == len(events)
    assert [(o.t, o.leg, o.kind + "_onset") for o in reflexes.onsets] == [
        (e.t, e.data["leg"], e.kind) for e in events
    ]
    assert (reflexes.searching_threshold, reflexes.elevation_threshold) == (3.0, 5.0)  # flat's local_leg
    assert reflexes.s.shape[1] == 6 and np.nanmax(reflexes.s) > 0.0
    _assert_drawn(Path(result.files["reflexes"]))


@pytest.mark.slow
def test_the_command_prints_json_and_svg_is_an_option(flat_log: Path, tmp_path: Path, capsys) -> None:
    from amosctl.cli import main

    out = tmp_path / "svg"
    with pytest.raises(SystemExit) as exc:
        main(["plot", str(flat_log), "--out", str(out), "--format", "svg", "--size", "640x480", "--json"])
    assert exc.value.code == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["drawn"]) == {"gait", "mi_terrain", "reflexes", "joints", "power", "path"}
    for file in data["files"].values():
        assert Path(file).read_bytes().lstrip().startswith(b"<?xml")
    with pytest.raises(SystemExit) as again:  # its own files are replaced without --force
        main(["plot", str(flat_log), "--out", str(out), "--format", "svg", "--json"])
    assert again.value.code == 0


# ------------------------------------------------------------------------------ logs without the data


def _write_log(path: Path, names: list[str], *, steps: int = 120, current: bool = True) -> Path:
    from amosctl.runtime.log import LogWriter

    meta = {"profile": "flat", "calibration": "none", "driver": "mboard", "world": "", "seed": "0"}
    with LogWriter(path, meta, names) as w:
        for k in range(steps):
            t = k * DEFAULT_STEP_S
            contact = np.array([1.0 if (k // 8 + i) % 2 else 0.0 for i in range(6)])
            sensors = SensorReading(t=t, foot_contact=contact, current_a=0.8 if current else math.nan)
            w.write_step(k, t, sensors, MotorCommand.neutral(), np.full(len(names), 0.1))
            if k == 30:
                w.write_event(t, "terrain", {"step": k, "from": None, "to": "rough"})
                w.write_event(t, "terrain_label", {"step": k, "class": "rough", "confidence": 0.9})
    return path


def test_a_log_without_snapshots_skips_what_it_cannot_draw(tmp_path: Path) -> None:
    from amosctl.app.plot import PlotRequest, plot

    log = _write_log(tmp_path / "board.mcap", [])
    result = plot(PlotRequest(log=str(log), out=str(tmp_path / "figs"), size_px=(400, 300)))
    assert set(result.files) == {"gait", "mi_terrain", "joints", "power"}
    assert "S.R1" in result.skipped["reflexes"]
    assert "pose" in result.skipped["path"]
    assert any("profile" in n for n in result.notes)  # no profile_json: default thresholds
    assert any("measured joint angles" in n for n in result.notes)
    terrain = result.panels["mi_terrain"]
    assert terrain.mi is None and [s.label for s in terrain.spans] == ["rough"]
    assert len(terrain.classified) == 1
    for file in result.files.values():
        _assert_drawn(Path(file), (400, 300))


def test_a_log_without_contacts_or_current_says_so(tmp_path: Path) -> None:
    from amosctl.app.plot import PlotRequest, plot
    from amosctl.runtime.log import LogWriter

    log = tmp_path / "blind.mcap"
    with LogWriter(log, {"driver": "mboard"}, ["mi"]) as w:
        for k in range(50):
            w.write_step(k, k * DEFAULT_STEP_S, SensorReading(), MotorCommand.neutral(), np.array([0.05]))
    result = plot(PlotRequest(log=str(log), out=str(tmp_path / "figs"), size_px=(400, 300)))
    assert "foot-contact" in result.skipped["gait"]
    assert "current" in result.skipped["power"]
    assert "S.R1" in result.skipped["reflexes"]
    assert set(result.files) == {"mi_terrain", "joints"}


# ------------------------------------------------------------------------------ bad input


def _exit(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    from amosctl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = " ".join(capsys.readouterr().err.split())
    assert "Traceback" not in err
    return int(exc.value.code or 0), err


def test_bad_logs_are_one_clear_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "missing.mcap"
    code, err = _exit(["plot", str(missing)], capsys)
    assert code == 1 and "no such log file" in err
    text = tmp_path / "notes.mcap"
    text.write_text("not a log\n")
    code, err = _exit(["plot", str(text)], capsys)
    assert code == 1 and "not an MCAP file" in err
    whole = _write_log(tmp_path / "whole.mcap", ["mi"], steps=400)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    code, err = _exit(["plot", str(cut), "--out", str(tmp_path / "figs")], capsys)
    assert code == 1 and "cut.mcap" in err and "recover" in err
    assert not (tmp_path / "figs").exists()  # nothing drawn from a log that cannot be read


def test_bad_requests_and_outputs_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = _write_log(tmp_path / "board.mcap", [])
    for option, value, words in (
        ("--leg", "R4", "unknown leg"),
        ("--format", "jpg", "unknown image format"),
        ("--size", "10x10", "out of range"),
        ("--size", "wide", "WIDTHxHEIGHT"),
        ("--skip", "1000", "no step"),
    ):
        code, err = _exit(["plot", str(log), "--out", str(tmp_path / "figs"), option, value], capsys)
        assert code == 2 and words in err, (option, err)
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    code, err = _exit(["plot", str(log), "--out", str(a_file)], capsys)
    assert code == 2 and "give a folder" in err
    figs = tmp_path / "mine"
    figs.mkdir()
    (figs / "power.png").write_bytes(b"\x89PNG\r\n\x1a\nsomeone else's")
    code, err = _exit(["plot", str(log), "--out", str(figs)], capsys)
    assert code == 2 and "not an amosctl plot image" in err and "--force" in err
    assert (figs / "power.png").read_bytes().endswith(b"someone else's")
    code, _ = _exit(["plot", str(log), "--out", str(figs), "--force"], capsys)
    assert code == 0
    _assert_drawn(figs / "power.png", (1600, 900))


# ------------------------------------------------------------------------------ pure drawing


def test_the_envelope_keeps_every_peak_and_the_path_draws_from_plain_arrays() -> None:
    from amosctl.view.plots import BodyPath, envelope, plot_path

    t = np.arange(20_000) * DEFAULT_STEP_S
    y = np.zeros(20_000)
    y[12_345], y[777] = 9.0, -4.0
    td, yd = envelope(t, y, max_points=1000)
    assert len(td) <= 1000 and yd.max() == 9.0 and yd.min() == -4.0
    fig = plot_path(BodyPath(t=t[:100], x=np.linspace(0, 1, 100), y=np.sin(np.linspace(0, 3, 100))))
    assert fig.axes[0].get_xlabel() == "x (m)"


def test_pose_messages_of_the_usual_shapes_are_read() -> None:
    from amosctl.view.series import _xy

    assert _xy({"pose": {"position": {"x": 1.0, "y": 2.0, "z": 0.1}}}) == (1.0, 2.0)
    assert _xy({"position_m": [3, 4, 0]}) == (3.0, 4.0)
    assert _xy({"x": 5.0, "y": 6.0}) == (5.0, 6.0)
    assert _xy({"position": "here"}) is None and _xy([1, 2]) is None
