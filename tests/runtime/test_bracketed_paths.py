"""Paths with square brackets (``x[/b]``, ``y[bold]``) are shown literally in the run and replay tables,
not taken as rich markup (which eats ``[bold]`` and crashes on an unmatched ``[/b]``)."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest
from cli_helpers import run_amosctl

_amosctl = functools.partial(run_amosctl, columns=250)


@pytest.mark.slow
def test_run_and_replay_tables_show_a_bracketed_log_path_verbatim(tmp_path: Path) -> None:
    (tmp_path / "x[").mkdir()
    for log in ("x[/b].mcap", "y[bold].mcap"):
        run = _amosctl("run", "--duration", "0.3", "--log", log, cwd=tmp_path)
        assert run.returncode == 0, run.stderr
        assert "Traceback" not in run.stderr
        assert (tmp_path / log).is_file()
        assert log in run.stdout
        replay = _amosctl("replay", log, "--check", cwd=tmp_path)
        assert replay.returncode == 0, replay.stderr
        assert log in replay.stdout
