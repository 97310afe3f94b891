"""`amosctl recover` on a finished log with a corrupt chunk: the table says why the input is incomplete
(the damage), not that the footer is missing (the footer is intact)."""

from __future__ import annotations

from pathlib import Path

from cli_helpers import run_amosctl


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
    proc = run_amosctl("recover", str(broken), "-o", str(tmp_path / "fixed.mcap"), timeout=60, columns=200)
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
    proc = run_amosctl("recover", str(broken), "-o", str(out), timeout=60, columns=400)
    assert proc.returncode == 0, proc.stderr
    assert str(broken) in proc.stdout and str(out) in proc.stdout
    assert out.is_file()
