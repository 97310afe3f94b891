"""`amosctl recover` on a real truncated log: JSON report, a complete output, clean errors."""

from __future__ import annotations

import json
from pathlib import Path

from cli_helpers import run_amosctl
from mcap.reader import make_reader

from amosctl.runtime.log import open_log


def test_recover_json_report_and_output(small_log: Path, tmp_path: Path, logdata) -> None:
    raw = small_log.read_bytes()
    broken = tmp_path / "run.mcap.active"
    cut = int(len(raw) * 0.6)
    broken.write_bytes(raw[:cut])
    fixed = tmp_path / "fixed.mcap"
    proc = run_amosctl("recover", str(broken), "-o", str(fixed), "--json")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["input_complete"] is False
    assert report["bytes_total"] == cut
    assert report["bytes_dropped"] == cut - report["bytes_kept"] > 0
    # independent count: how many complete steps the mcap library finds in the output
    with open(fixed, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        controller = [m for _s, c, m in reader.iter_messages() if c.topic == "/amos/controller"]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert report["steps"] == len(controller) > 100
    start_ns = int(meta["amosctl.run"]["log_start_ns"])  # format 2 log times are the wall clock
    assert report["last_good_t"] >= (controller[-1].log_time - start_ns) / 1e9
    assert meta["amosctl.recover"]["bytes_dropped"] == str(report["bytes_dropped"])
    steps = list(open_log(fixed).steps())
    assert len(steps) == report["steps"]
    assert logdata.same_bits(steps[-1].command.values, logdata.make_step(len(steps) - 1)[1].values)


def test_recover_table_and_default_output(small_log: Path, tmp_path: Path) -> None:
    broken = tmp_path / "run.mcap.active"
    broken.write_bytes(small_log.read_bytes()[:-100])
    proc = run_amosctl("recover", str(broken))
    assert proc.returncode == 0, proc.stderr
    assert "steps" in proc.stdout and "bytes_dropped" in proc.stdout
    assert (tmp_path / "run.recovered.mcap").exists()


def test_recover_of_a_non_log_is_a_clean_error(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"definitely not mcap" * 100)
    proc = run_amosctl("recover", str(junk), "-o", str(tmp_path / "out.mcap"))
    assert proc.returncode == 1
    assert "not an MCAP file" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "out.mcap").exists()
    assert not list(tmp_path.glob("*.recovering"))
