"""`amosctl run --summary-json PATH` where PATH cannot be written: a message naming the path (no
traceback), and the run's summary and finished log are still there."""

from __future__ import annotations

import json
from pathlib import Path

from cli_helpers import run_amosctl


def test_unwritable_summary_path_is_a_message_and_the_run_is_kept(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    target = blocker / "out.json"  # its parent is a regular file: cannot be created
    proc = run_amosctl(
        "run", "--duration", "0.5", "--json", "--summary-json", str(target), cwd=tmp_path, timeout=120
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 1
    assert str(target) in proc.stderr.replace("\n", "")
    summary = json.loads(proc.stdout)
    assert summary["steps"] >= 13  # 0.5 s of 0.0372 s steps
    assert (tmp_path / summary["log"]).is_file()
    assert not target.exists()
