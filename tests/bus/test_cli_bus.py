"""End to end with real processes over a real pty: ``amosctl bus-sim`` (the simulated body behind the real
Dynamixel / Feetech bytes) and ``amosctl run --driver dynamixel|feetech --port <pty>``, which walks it;
``bus-scan`` finds the servos."""

from __future__ import annotations

import json
import subprocess
from contextlib import AbstractContextManager
from pathlib import Path

import pytest
from bus_helpers import PROTOCOLS, leg_spec
from cli_helpers import device_summary, run_amosctl, virtual_device

from amosctl.app.bus import bus_section
from amosctl.body import resolve_body

pytestmark = pytest.mark.slow

DRIVER = {"dynamixel1": "dynamixel", "dynamixel2": "dynamixel", "feetech": "feetech"}


def body_file(tmp_path: Path, protocol: str) -> Path:
    """AMOS II with 18 servos of ``protocol`` on a bus (ids 1..18 in motor order)."""
    path = tmp_path / f"amos2-{protocol}.toml"
    path.write_text(resolve_body("amos2").read_text().rstrip() + "\n\n" + bus_section(leg_spec(protocol)))
    return path


def virtual_bus(*args: str) -> AbstractContextManager[tuple[str, subprocess.Popen[str]]]:
    return virtual_device("bus-sim", *args)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_run_walks_the_simulated_body_over_real_bytes(tmp_path: Path, protocol: str) -> None:
    body = body_file(tmp_path, protocol)
    with virtual_bus("--body", str(body)) as (pty, proc):
        run = run_amosctl("run", "--driver", DRIVER[protocol], "--body", str(body), "--port", pty,
                          "--duration", "5", "--log", str(tmp_path / "run.mcap"), "--json")  # fmt: skip
        assert run.returncode == 0, run.stderr
        result = json.loads(run.stdout)
        summary = device_summary(proc)
    assert result["ended"] == "duration" and result["parked"] == "completed"
    assert result["faults"] <= 2, result  # a loaded machine may miss a deadline; a broken link misses all
    assert summary["error"] is None
    assert summary["sync_writes"] >= result["steps"]  # one sync write per step, then the park's
    assert summary["torque_on"] == []  # the finish: torque off on every servo
    assert summary["forward_m"] > 0.05, summary  # it walked (the tripod gait, about 0.1 m/s)
    assert not summary["fell"]


def test_the_second_body_walks_over_a_dynamixel_bus(tmp_path: Path) -> None:
    """The shipped PhantomX-class body (AX-12A servos on Protocol 1.0, foot contact from the leg's loads);
    bus-scan shows the factory's compliance slope before the run and the body's 128 after it."""

    def slopes(pty: str) -> set[tuple[int, ...]]:
        scan = run_amosctl("bus-scan", "--port", pty, "--protocol", "dynamixel1", "--ids", "1-18", "--json")
        assert scan.returncode == 0, scan.stderr
        found = json.loads(scan.stdout)
        assert len(found) == 18
        return {tuple(s["compliance_slope"]) for s in found}

    with virtual_bus("--body", "phantomx") as (pty, proc):
        assert slopes(pty) == {(32, 32)}
        run = run_amosctl("run", "--driver", "dynamixel", "--body", "phantomx", "--port", pty, "--mi", "0.15",
                          "--duration", "5", "--log", str(tmp_path / "run.mcap"), "--json")  # fmt: skip
        assert run.returncode == 0, run.stderr
        result = json.loads(run.stdout)
        assert slopes(pty) == {(128, 128)}
        summary = device_summary(proc)
    assert result["faults"] <= 2 and result["parked"] == "completed"
    assert summary["forward_m"] > 0.1, summary
    assert summary["torque_on"] == [] and not summary["fell"]


def test_bus_scan_finds_the_servos(tmp_path: Path) -> None:
    body = body_file(tmp_path, "dynamixel2")
    with virtual_bus("--body", str(body)) as (pty, _):
        scan = run_amosctl("bus-scan", "--port", pty, "--protocol", "dynamixel2", "--ids", "0-25", "--json")
    assert scan.returncode == 0, scan.stderr
    found = json.loads(scan.stdout)
    assert [s["id"] for s in found] == list(range(1, 19))
    assert {s["model"] for s in found} == {"XL430-W250"}
    assert {s["voltage_v"] for s in found} == {5.0}  # AMOS II's servo supply
    assert all(s["firmware"] is not None for s in found)


def test_bus_sim_speaks_another_protocol_than_the_body_file(tmp_path: Path) -> None:
    body = body_file(tmp_path, "dynamixel1")
    with virtual_bus("--body", str(body), "--protocol", "feetech") as (pty, _):
        scan = run_amosctl("bus-scan", "--port", pty, "--protocol", "feetech", "--ids", "1-3", "--json")
    assert scan.returncode == 0, scan.stderr
    assert [s["model"] for s in json.loads(scan.stdout)] == ["STS3215"] * 3


def test_a_body_without_a_bus_is_a_config_error(tmp_path: Path) -> None:
    run = run_amosctl(
        "run", "--driver", "dynamixel", "--port", "/dev/null", "--duration", "1", flat_stderr=True
    )
    assert run.returncode == 2
    assert "no [bus] section" in run.stderr
