"""A run killed with SIGKILL mid-write leaves a .active file from which recover salvages all but ~1 s."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from amosctl.runtime.log import LogConfig, LogError, active_path, open_log, recover

CHILD = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, sys.argv[2])
    from pathlib import Path
    from conftest import SNAPSHOT_NAMES, STEP_S, make_step
    from amosctl.runtime.log import LogWriter

    w = LogWriter(Path(sys.argv[1]), {"profile": "flat", "seed": "7"}, SNAPSHOT_NAMES)
    data = [make_step(k) for k in range(64)]   # precomputed: the loop runs at full writer speed
    k = 0
    while True:
        s, c, snap = data[k % 64]
        w.write_step(k, k * STEP_S, s, c, snap)
        print(k, flush=True)
        k += 1
    """
)

FLUSH_S = LogConfig().flush_interval_s


@pytest.mark.slow
@pytest.mark.parametrize("kill_after", [700, 1500, 2600])
def test_sigkill_loses_at_most_one_second(tmp_path: Path, logdata, kill_after: int) -> None:
    path = tmp_path / "run.mcap"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), logdata.conftest_dir],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None
    deadline = time.monotonic() + 30
    for line in child.stdout:
        if int(line) >= kill_after or time.monotonic() > deadline:
            break
    os.kill(child.pid, signal.SIGKILL)
    rest = child.stdout.read().split()
    child.wait()
    assert child.returncode == -signal.SIGKILL
    # the child printed k after write_step(k) returned, so at least last+1 steps were handed to the writer,
    # and at most one more (killed between the write and the print)
    last_reported = int(rest[-1]) if rest else int(line)
    written_max = last_reported + 2
    assert last_reported >= kill_after
    assert not path.exists() and active_path(path).exists()

    with pytest.raises(LogError, match="without a footer|truncated"):
        open_log(active_path(path))

    fixed = tmp_path / "fixed.mcap"
    report = recover(active_path(path), fixed)
    assert not report.input_complete
    lost_steps = written_max - report.steps
    assert 0 <= lost_steps <= round(FLUSH_S / logdata.step_s) + 2
    assert report.last_good_t >= (written_max - 1) * logdata.step_s - FLUSH_S - 2 * logdata.step_s
    assert report.bytes_dropped == report.bytes_total - report.bytes_kept

    # the salvaged log is complete, CRC-valid for the mcap library, and its steps are exact
    with open(fixed, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        counts = reader.get_summary().statistics.channel_message_counts
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["amosctl.run"]["seed"] == "7"
    assert json.loads(meta["amosctl.run"]["snapshot_names"]) == logdata.names
    assert sum(counts.values()) == report.messages
    steps = list(open_log(fixed).steps())
    assert [s.step for s in steps] == list(range(report.steps))
    for rec in steps[:: max(1, len(steps) // 20)]:
        _s, command, snap = logdata.make_step(rec.step % 64)
        assert logdata.same_bits(rec.command.values, command.values)
        assert logdata.same_bits(list(rec.snapshot.values()), snap)
