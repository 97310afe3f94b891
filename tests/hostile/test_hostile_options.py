"""Hostile command-line numbers: replay rates and tolerances that hang, crash or pass anything, seeds the
bodies cannot take; and a paced wait that a signal must always end (docs/limits.md#command-line-numbers)."""

from __future__ import annotations

import asyncio
import json
import signal
import time
from pathlib import Path

import pytest
from cli_helpers import run_amosctl, start_amosctl

from amosctl.app import ReplayRequest, replay
from amosctl.errors import ConfigError
from amosctl.limits import SEED_MAX
from amosctl.runtime.pacing import MonotonicClock

pytestmark = pytest.mark.slow

SLOW_STEP_PROFILE = 'extends = "flat"\n[loop]\nstep_s = 0.3\n[sim]\nsubsteps = 160\n'
"""A profile whose step is 0.3 s (physics at 1.9 ms): replayed at --rate 0.01, each paced wait is 30 s."""


@pytest.fixture(scope="module")
def slow_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("replay")
    (root / "slow.toml").write_text(SLOW_STEP_PROFILE)
    log = root / "slow.mcap"
    proc = run_amosctl("run", "--profile", str(root / "slow.toml"), "--duration", "3", "--log", str(log),
                       "--calibration", "", cwd=root)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return log


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (("--rate", "1e-300"), "--rate"),
        (("--rate", "inf"), "--rate"),
        (("--rate", "nan"), "--rate"),
        (("--rate", "1000"), "--rate"),
        (("--check", "--tolerance", "nan"), "--tolerance"),
        (("--check", "--tolerance", "-1"), "--tolerance"),
        (("--start-offset", "inf"), "--start-offset"),
    ],
)
def test_replay_numbers_are_config_errors(slow_log: Path, args: tuple[str, ...], option: str) -> None:
    start = time.monotonic()
    proc = run_amosctl("replay", str(slow_log), *args, "--json", flat_stderr=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert option in proc.stderr and "Traceback" not in proc.stderr
    assert "NaN" not in proc.stdout
    assert time.monotonic() - start < 30


def test_nan_tolerance_never_passes_a_check(slow_log: Path) -> None:
    with pytest.raises(ConfigError, match="--tolerance"):
        replay(ReplayRequest(str(slow_log), tolerance=float("nan")))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_a_long_paced_wait(slow_log: Path, sig: signal.Signals) -> None:
    proc = start_amosctl("replay", str(slow_log), "--rate", "0.01", "--json")
    try:
        time.sleep(4.0)  # started, and inside its first 30 s wait
        sent = time.monotonic()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=15)
        assert time.monotonic() - sent < 10, "the paced wait was not interrupted"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert "Traceback" not in err
    assert json.loads(out)["ended"] == "interrupted"


def test_wake_ends_the_current_wait_only() -> None:
    async def scenario() -> tuple[float, float]:
        clock = MonotonicClock(fine_wait_s=0.005)
        loop = asyncio.get_running_loop()
        loop.call_later(0.05, clock.wake)
        t0 = time.monotonic()
        await clock.sleep_until(t0 + 30.0)
        woken = time.monotonic() - t0
        t1 = time.monotonic()
        await clock.sleep_until(t1 + 0.2)  # the next wait is a full one again
        return woken, time.monotonic() - t1

    woken, full = asyncio.run(scenario())
    assert woken < 1.0
    assert full >= 0.19


@pytest.mark.parametrize("seed", ["-1", str(SEED_MAX + 1)])
@pytest.mark.parametrize("command", [("run", "--duration", "0.1"), ("calibrate-forward-models",)])
def test_seed_out_of_range_is_a_config_error(tmp_path: Path, command: tuple[str, ...], seed: str) -> None:
    extra = ("--out", str(tmp_path / "c.toml")) if command[0] == "calibrate-forward-models" else ()
    proc = run_amosctl(*command, *extra, "--seed", seed, cwd=tmp_path, flat_stderr=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "--seed" in proc.stderr and str(SEED_MAX) in proc.stderr
    assert "failed in open()" not in proc.stderr


def test_largest_seed_is_accepted(tmp_path: Path) -> None:
    proc = run_amosctl("run", "--duration", "0.2", "--seed", str(SEED_MAX), "--log", str(tmp_path / "s.mcap"),
                       cwd=tmp_path, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
