"""A real ``kill -STOP`` / ``kill -CONT`` of a running ``amosctl run``: the stall is in the log (read back),
in the summary, and the policy did what it says: carry on in the simulator's ``--realtime`` (its default),
park and fail when ``safety.on_stall = "park"``, and park by default on the robot's serial driver (against
``amosctl mboard-sim``)."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from cli_helpers import start_amosctl, virtual_device

from amosctl.runtime.log import open_log

pytestmark = pytest.mark.slow

STOP_S = 1.5


def _stop_while_walking(proc: subprocess.Popen[str], log: Path) -> tuple[dict, str]:
    """Wait until the run walks, stop the process for STOP_S, let it go on; its summary and stderr."""
    active = Path(str(log) + ".active")
    deadline = time.monotonic() + 60
    while not active.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(1.5)  # walking by now
    proc.send_signal(signal.SIGSTOP)
    time.sleep(STOP_S)
    proc.send_signal(signal.SIGCONT)
    stdout, stderr = proc.communicate(timeout=90)
    assert "Traceback" not in stderr
    return json.loads(stdout), stderr


def _stalls(log: Path) -> tuple[list[dict], list[str]]:
    reader = open_log(log)  # strict: the log is complete
    events = list(reader.events())
    return [e.data for e in events if e.kind == "stall"], [e.kind for e in events]


def _the_stop(stalls: list[dict]) -> dict:
    """The stall of the SIGSTOP (a loaded machine may add short ones of its own)."""
    long = [s for s in stalls if s["length_s"] >= STOP_S - 0.2]
    assert len(long) == 1, stalls
    assert long[0]["cause"] == "paused" and long[0]["length_s"] < STOP_S + 1.0
    return long[0]


def test_sigstop_in_a_realtime_simulator_run_is_a_stall_and_the_run_goes_on(tmp_path: Path) -> None:
    log = tmp_path / "stop.mcap"
    proc = start_amosctl("run", "--realtime", "--duration", "8", "--log", str(log), "--json", cwd=tmp_path)
    summary, stderr = _stop_while_walking(proc, log)
    assert proc.returncode == 0, stderr
    assert summary["ended"] == "duration" and summary["parked"] == "completed"
    assert summary["loop"]["stalls"] >= 1 and summary["loop"]["stall_max_ms"] >= (STOP_S - 0.2) * 1e3
    stalls, kinds = _stalls(log)
    assert _the_stop(stalls)["policy"] == "continue"
    assert "watchdog" not in kinds and "fault" not in kinds


def test_sigstop_with_on_stall_park_parks_and_fails_the_run(tmp_path: Path) -> None:
    profile = tmp_path / "park-on-stall.toml"
    profile.write_text('extends = "flat"\n[safety]\non_stall = "park"\n', encoding="utf-8")
    log = tmp_path / "park.mcap"
    proc = start_amosctl(
        "run", "--profile", str(profile), "--realtime", "--duration", "8", "--log", str(log), "--json",
        cwd=tmp_path,
    )  # fmt: skip
    summary, stderr = _stop_while_walking(proc, log)
    assert proc.returncode == 1, stderr
    assert "stall:" in stderr and "safety.on_stall = park" in " ".join(stderr.split())
    assert summary["ended"] == "stall" and summary["parked"] == "completed"
    assert summary["duration_s"] < 8 - 1  # it stopped walking at the stall
    stalls, kinds = _stalls(log)
    stop = _the_stop(stalls)
    assert stop["policy"] == "park" and stop["step"] == summary["steps"]
    assert kinds.index("stall") < kinds.index("park") and "watchdog" not in kinds
    park = next(e.data for e in open_log(log).events() if e.kind == "park")
    assert park["step"] == summary["steps"]


def test_sigstop_on_the_serial_driver_parks_by_default(tmp_path: Path) -> None:
    with virtual_device("mboard-sim", cwd=tmp_path) as (port, _):
        log = tmp_path / "serial.mcap"
        proc = start_amosctl(
            "run", "--driver", "mboard", "--port", port, "--duration", "8", "--log", str(log),
            "--json", cwd=tmp_path,
        )  # fmt: skip
        summary, stderr = _stop_while_walking(proc, log)
    assert proc.returncode == 1, stderr
    assert summary["ended"] == "stall" and summary["parked"] == "completed"
    stalls, kinds = _stalls(log)
    assert _the_stop(stalls)["policy"] == "park"
    assert "watchdog" not in kinds
    # a loaded machine may miss the board's 20 ms reply deadline now and then (as in
    # tests/bus/test_cli_bus.py); a link the stop broke would miss every step after it
    faults = [e.data for e in open_log(log).events() if e.kind == "fault"]
    assert len(faults) == summary["faults"] <= 2, faults
