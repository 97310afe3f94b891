"""A replay is compared with its recording only where that means something: from the log's first step, on
its first pass. One started mid-log says it is not comparable (and why) instead of reporting a divergence
that only measures the controller state it could not rebuild."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest
from cli_helpers import run_amosctl, start_amosctl

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def short_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """A 3 s walk on rough ground (the gait and MI change the controller's state quickly)."""
    tmp = tmp_path_factory.mktemp("replay")
    out = run_amosctl(
        "run", "--profile", "rough", "--duration", "3", "--log", "r.mcap", "--summary-json", "s.json", cwd=tmp
    )
    assert out.returncode == 0, out.stderr
    return tmp / "r.mcap", json.loads((tmp / "s.json").read_text())


def test_replay_from_mid_log_is_not_comparable(short_log: tuple[Path, dict]) -> None:
    log, summary = short_log
    out = run_amosctl("replay", str(log), "--start-offset", "1", "--fast", "--json", cwd=log.parent)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["comparable"] is False
    assert "started mid-log" in report["comparison_note"]
    assert report["max_abs_diff"] is None and report["first_divergent_step"] is None
    assert report["compared_steps"] == 0 and 0 < report["steps"] < summary["steps"]
    table = run_amosctl("replay", str(log), "--start-offset", "1", "--fast", cwd=log.parent, columns=200)
    assert table.returncode == 0, table.stderr
    assert "not comparable: started mid-log" in table.stdout


def test_replay_from_the_start_is_comparable(short_log: tuple[Path, dict]) -> None:
    log, summary = short_log
    out = run_amosctl("replay", str(log), "--fast", "--json", cwd=log.parent)
    report = json.loads(out.stdout)
    assert report["comparable"] is True and report["comparison_note"] is None
    assert report["compared_steps"] == report["steps"] == summary["steps"]
    assert report["max_abs_diff"] == 0.0


def test_looping_replay_compares_its_first_pass_only(short_log: tuple[Path, dict]) -> None:
    """Without the fix the second pass, which starts from the first pass's end state, diverged."""
    log, summary = short_log
    proc = start_amosctl("replay", str(log), "--loop", "--fast", "--json", cwd=log.parent)
    time.sleep(4.0)  # several passes of a 3 s log at full speed
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    report = json.loads(stdout)
    assert report["steps"] > summary["steps"], "the loop did not come round in time"
    assert report["comparable"] is True and "first pass only" in report["comparison_note"]
    assert report["compared_steps"] == summary["steps"]
    assert report["max_abs_diff"] == 0.0 and report["first_divergent_step"] is None
