"""`amosctl recover` on a finished log with a corrupt chunk: the table says why the input is incomplete
(the damage), not that the footer is missing (the footer is intact)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def test_corrupt_middle_of_a_finished_log_is_reported_as_damage_not_missing_footer(
    small_log: Path, tmp_path: Path
) -> None:
    raw = bytearray(small_log.read_bytes())
    assert raw[-8:] == raw[:8]  # a finished log: the closing magic (after the footer) is there
    middle = len(raw) // 2
    for i in range(middle, middle + 60, 3):
        raw[i] ^= 0xFF
    broken = tmp_path / "flipped.mcap"
    broken.write_bytes(bytes(raw))
    proc = subprocess.run(
        [sys.executable, "-m", "amosctl", "recover", str(broken), "-o", str(tmp_path / "fixed.mcap")],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        env={**os.environ, "COLUMNS": "200"},
    )
    assert proc.returncode == 0, proc.stderr
    row = next(line for line in proc.stdout.splitlines() if "input_complete" in line)
    assert "no" in row and "no valid footer" not in row
    assert "damage" in row


def test_recover_table_shows_bracketed_paths_verbatim(small_log: Path, tmp_path: Path) -> None:
    folder = tmp_path / "x["
    folder.mkdir()
    broken = folder / "b].mcap.active"  # the path contains "[/b]": rich markup would raise on it
    broken.write_bytes(small_log.read_bytes()[:-100])
    out = tmp_path / "y[bold].mcap"
    proc = subprocess.run(
        [sys.executable, "-m", "amosctl", "recover", str(broken), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        env={**os.environ, "COLUMNS": "400"},
    )
    assert proc.returncode == 0, proc.stderr
    assert str(broken) in proc.stdout and str(out) in proc.stdout
    assert out.is_file()
