"""Soak: how much a long real-time run over the serial path survives.

Run: ``python benchmarks/soak.py [--minutes 5] [--seed 0] [--case faults|vanish|both] [--json]``.

Two cases, each a real ``amosctl run --driver mboard --port <pty>`` against ``amosctl mboard-sim`` (the
MuJoCo body behind the virtual board, in its own process), paced in real time:

* ``faults``: ``--minutes`` of walking while the board's seeded dice drop replies, put garbage before
  them, garble a data byte and delay them past the driver's reply timeout (``--drop --garbage --corrupt
  --delay --delay-p``). The run must end by its duration, parked;
* ``vanish``: the board closes its pty (as if unplugged) after ``--vanish-after`` motor frames, mid-run.
  The run must end with the link-lost error, having tried to park, with its log finished (not ``.active``).

For each case: faults injected (the board's summary JSON), faults the run survived (its summary's
``faults``; the longest run of faults in a row from the log, against ``loop.fault_limit``), steps stepped
vs logged (a step whose read failed is a ``fault`` event, not a step record: any other step missing from
the log is lost), ``amosctl replay LOG --check``, the peak resident memory of the run process (``VmHWM``
from ``/proc/<pid>/status``, sampled; and how its ``VmRSS`` grew from the first sample past a minute, or
past 20 % of the run, to the end), the step period from the log's times (median / p95 / p99) and the
loop's overruns and stalls. Ends with the machine's load (``_report``).
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import _report
import numpy as np

from amosctl.profile import load_profile
from amosctl.runtime.log import open_log

AMOSCTL = [sys.executable, "-m", "amosctl"]
INJECTED = ("dropped", "garbage", "corrupted", "delayed")
"""The board's counts of injected faults (its summary JSON)."""


def start_board(args: list[str]) -> tuple[subprocess.Popen[str], str]:
    """``amosctl mboard-sim ARGS`` and the pty it serves."""
    board = subprocess.Popen(
        [*AMOSCTL, "mboard-sim", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert board.stdout is not None
    match = re.search(r"/dev/pts/\d+", board.stdout.readline())
    if not match:
        board.kill()
        raise SystemExit(f"mboard-sim did not start: {board.communicate()[1]}")
    return board, match.group(0)


def proc_status_kb(pid: int) -> dict[str, int]:
    """``VmRSS`` and ``VmHWM`` (kB) of a live process; empty once it is gone."""
    out: dict[str, int] = {}
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            key, _, value = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                out[key] = int(value.split()[0])
    except (OSError, ValueError):
        pass
    return out


def watch(run: subprocess.Popen[str], limit_s: float, every_s: float = 0.5) -> list[tuple[float, dict]]:
    """Sample the run's memory until it exits (killed past ``limit_s``); (seconds since start, status)."""
    t0 = time.monotonic()
    samples: list[tuple[float, dict]] = []
    while run.poll() is None:
        status = proc_status_kb(run.pid)
        if status:
            samples.append((time.monotonic() - t0, status))
        if time.monotonic() - t0 > limit_s:
            run.kill()
            break
        time.sleep(every_s)
    return samples


def fault_runs(fault_steps: list[int]) -> int:
    """The longest run of faults on consecutive steps."""
    best = run = 0
    last: int | None = None
    for step in sorted(set(fault_steps)):
        run = run + 1 if last is not None and step == last + 1 else 1
        best = max(best, run)
        last = step
    return best


def analyse_log(path: Path, summary: dict[str, Any]) -> dict[str, Any]:
    """Steps logged vs stepped, fault and stall events, the step period from the log's times."""
    reader = open_log(path)  # strict: a finished, undamaged log
    info = reader.summary()
    steps = list(reader.steps(snapshot=False))
    events = list(reader.events())
    logged = {s.step for s in steps}
    # a fault the run survived names its call ("where"); the error that ended the run does not
    faults = [e.data for e in events if e.kind == "fault" and "where" in e.data]
    read_faults = {int(f["step"]) for f in faults if f.get("where") == "read"}
    walked = int(summary["steps"])
    park = next((e.data for e in events if e.kind == "park"), None)
    failed = next((e.data for e in events if e.kind == "park_failed" and "step" in e.data), None)
    if park is None:
        park_end = walked
    elif failed is not None:
        park_end = int(failed["step"])
    else:
        park_end = walked + int(park["steps"])
    expected = set(range(park_end))
    lost = sorted(expected - logged - read_faults)
    # the period between two walking steps logged one after the other (a failed read leaves a hole)
    walking = [s for s in steps if s.step < walked]
    pairs = [(a, b) for a, b in zip(walking, walking[1:], strict=False) if b.step == a.step + 1]
    periods_ms = np.array([(b.t - a.t) * 1e3 for a, b in pairs]) if pairs else np.array([np.nan])
    return {
        "log_complete": info.complete,
        "steps_logged": len(logged),
        "walk_steps_logged": len([s for s in logged if s < walked]),
        "park_steps_logged": len([s for s in logged if s >= walked]),
        "read_faults": len(read_faults),
        "write_faults": len([f for f in faults if f.get("where") == "write"]),
        "steps_lost": len(lost),
        "lost_steps": lost[:20],
        "max_faults_in_a_row": fault_runs([int(f["step"]) for f in faults]),
        "stall_events": len([e for e in events if e.kind == "stall"]),
        "ended_events": [e.kind for e in events if e.kind in ("fault", "watchdog", "stall")][-1:],
        "period_ms": _report.percentiles(periods_ms),
    }


def soak(case: str, seconds: float, seed: int, a: argparse.Namespace, work: Path) -> dict[str, Any]:
    """One case: the board, the run, the memory samples, the log, the replay check."""
    board_json = work / f"{case}-board.json"
    board_args = ["--json", "--seed", str(seed), "--summary-json", str(board_json)]
    if case == "faults":
        board_args += ["--drop", str(a.drop), "--garbage", str(a.garbage), "--corrupt", str(a.corrupt)]
        board_args += ["--delay", str(a.delay), "--delay-p", str(a.delay_p)]
    else:
        board_args += ["--close-after", str(a.vanish_after)]
    log = work / f"{case}.mcap"
    run_json = work / f"{case}-run.json"
    board, port = start_board(board_args)
    t0 = time.monotonic()
    try:
        run = subprocess.Popen(
            [*AMOSCTL, "run", "--driver", "mboard", "--port", port, "--duration", f"{seconds:g}",
             "--seed", str(seed), "--log", str(log), "--summary-json", str(run_json), "--json"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        samples = watch(run, limit_s=seconds * 1.5 + 120)
        _, stderr = run.communicate(timeout=60)
    finally:
        if board.poll() is None:
            board.send_signal(signal.SIGINT)
        try:
            board.wait(timeout=30)
        except subprocess.TimeoutExpired:
            board.kill()
    wall_s = time.monotonic() - t0
    board_summary = json.loads(board_json.read_text()) if board_json.exists() else {}
    summary = json.loads(run_json.read_text()) if run_json.exists() else {}
    out: dict[str, Any] = {
        "case": case,
        "seconds_asked": seconds,
        "wall_s": round(wall_s, 1),
        "exit_code": run.returncode,
        "error": " ".join(stderr.split()) if run.returncode else None,
        "ended": summary.get("ended"),
        "parked": summary.get("parked"),
        "steps_stepped": summary.get("steps"),
        "faults": summary.get("faults"),
        "fault_limit": load_profile("flat").profile.loop.fault_limit,
        "loop": summary.get("loop", {}),
        "board": {k: board_summary.get(k) for k in (
            "requests", "replies", "dropped", "garbage", "corrupted", "delayed", "motor_frames",
            "bytes_skipped", "closed_by_fault", "error")},
        "faults_injected": sum(board_summary.get(k) or 0 for k in INJECTED),
        "log_finished": log.exists() and not Path(str(log) + ".active").exists(),
    }  # fmt: skip
    hwm = [s["VmHWM"] for _, s in samples if "VmHWM" in s]
    rss = [(t, s["VmRSS"]) for t, s in samples if "VmRSS" in s]
    out["peak_rss_mb"] = round(max(hwm) / 1024, 1) if hwm else None
    if len(rss) >= 2:
        settle = min(60.0, 0.2 * rss[-1][0])
        t_a, kb_a = next((t, kb) for t, kb in rss if t >= settle)
        t_b, kb_b = rss[-1]
        minutes = max(t_b - t_a, 1e-9) / 60
        out["rss_growth_mb_per_min"] = round((kb_b - kb_a) / 1024 / minutes, 2) if t_b > t_a else None
        picks = [rss[round(q * (len(rss) - 1))] for q in (0.0, 0.25, 0.5, 0.75, 1.0)]
        out["rss_mb_over_time"] = [[round(t, 1), round(kb / 1024, 1)] for t, kb in picks]
    if out["log_finished"] and summary:
        out.update(analyse_log(log, summary))
        check = subprocess.run(
            [*AMOSCTL, "replay", str(log), "--check", "--json"], capture_output=True, text=True, timeout=600
        )
        report = json.loads(check.stdout) if check.stdout.strip() else {}
        out["replay"] = {
            "exit_code": check.returncode,
            "reproduced": check.returncode == 0 and report.get("first_divergent_step") is None,
            "max_abs_diff": report.get("max_abs_diff"),
            "steps": report.get("steps"),
            "first_divergent_step": report.get("first_divergent_step"),
        }
    return out


def table_rows(r: dict[str, Any]) -> list[tuple[str, str]]:
    """One case as (row name, text) pairs."""
    b = r["board"]
    injected = (
        f"{r['faults_injected']}: dropped {b['dropped']}, garbage {b['garbage']}, "
        f"corrupted {b['corrupted']}, delayed {b['delayed']}; port closed {b['closed_by_fault']}"
    )
    survived = (
        f"{r['faults']} (read {r.get('read_faults')}, write {r.get('write_faults')}), "
        f"at most {r.get('max_faults_in_a_row')} in a row, limit {r['fault_limit']}"
    )
    stepped = (
        f"{r['steps_stepped']} walked; {r.get('walk_steps_logged')} logged + {r.get('read_faults')} failed "
        f"reads; {r.get('park_steps_logged')} park steps logged"
    )
    replay = r.get("replay")
    check = "-" if replay is None else f"reproduced {replay['reproduced']} ({replay['steps']} steps)"
    period = _report.percentiles_text(r["period_ms"], "ms", 2) if "period_ms" in r else "-"
    loop = r["loop"]
    return [
        ("wall time", f"{r['wall_s']} s (asked {r['seconds_asked']:g} s of body time)"),
        ("ended / parked / exit", f"{r['ended']} / {r['parked']} / {r['exit_code']}"),
        ("faults injected (board)", injected),
        ("faults survived (run)", survived),
        ("steps stepped / logged", stepped),
        ("steps lost", f"{r.get('steps_lost')} {r.get('lost_steps') or ''}".strip()),
        ("log finished / replay --check", f"{r['log_finished']} / {check}"),
        ("peak RSS (VmHWM)", f"{r['peak_rss_mb']} MB, RSS growth {r.get('rss_growth_mb_per_min')} MB/min"),
        ("step period (log times)", period),
        ("loop", f"overruns {loop.get('overruns')}, stalls {loop.get('stalls')}, "
                 f"max period {loop.get('period_max_ms')} ms"),
        ("error", r["error"] or "-"),
    ]  # fmt: skip


def print_table(results: list[dict[str, Any]], load_before: list[float]) -> None:
    for r in results:
        print(f"soak case {r['case']}")
        rows = table_rows(r)
        width = max(len(name) for name, _ in rows)
        for name, text in rows:
            print(f"  {name:<{width}}  {text}")
    print(_report.load_line(load_before))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=5.0, help="body time of the faults case (min)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the board's fault dice and the run")
    parser.add_argument("--case", choices=("faults", "vanish", "both"), default="both")
    parser.add_argument("--drop", type=float, default=0.01, help="chance a sensor request gets no reply")
    parser.add_argument("--garbage", type=float, default=0.01, help="chance of random bytes before a reply")
    parser.add_argument("--corrupt", type=float, default=0.01, help="chance one data byte is garbled")
    parser.add_argument("--delay", type=float, default=0.03, help="extra wait of a delayed reply (s)")
    parser.add_argument("--delay-p", type=float, default=0.01, help="chance a reply is delayed")
    parser.add_argument("--vanish-after", type=int, default=600, help="motor frames before the port closes")
    parser.add_argument("--vanish-minutes", type=float, default=1.0, help="body time of the vanish case")
    parser.add_argument("--keep", type=Path, default=None, help="keep the logs and summaries here")
    parser.add_argument("--json", action="store_true")
    a = parser.parse_args()
    load_before = _report.load_average()
    cases = ("faults", "vanish") if a.case == "both" else (a.case,)
    with tempfile.TemporaryDirectory() as tmp:
        work = a.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        results = [
            soak(case, 60 * (a.minutes if case == "faults" else a.vanish_minutes), a.seed, a, work)
            for case in cases
        ]
    if a.json:
        report = {"cases": results, "load_avg_at_start": load_before, "load_avg": _report.load_average()}
        print(json.dumps(report, indent=2))
        return
    print_table(results, load_before)


if __name__ == "__main__":
    main()
