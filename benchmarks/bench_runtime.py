"""Benchmark: the runtime loop.

1. Replay throughput: a simulator log of ``--log-seconds`` is replayed as fast as possible with the
   controller in the loop (``amosctl replay LOG --fast`` / ``--check``: read + controller + compare).
   Target >= 10,000 steps/s. Reported: steps/s of the loop (reader and controller included, log opening
   and indexing excluded) and of the whole call (everything), median of ``--repeats``.
2. Loop period at 27 Hz in real time on the simulator (``amosctl run --realtime``): median and p99 of the
   period between step starts, and p99 of |period - 37.2 ms|. Target: p99 deviation <= 1 ms.

    python benchmarks/bench_runtime.py [--log-seconds 40] [--realtime-seconds 20] [--repeats 3] [--json]

The machine has 2 cores shared with other work: report the load (printed) with the figures.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import _report

from amosctl.app import ReplayRequest, RunRequest, replay, run


def bench_replay(log_seconds: float, repeats: int, tmp: Path) -> dict:
    log = tmp / "bench.mcap"
    run(RunRequest(profile="flat", duration_s=log_seconds, log=str(log)))
    loop_rates, total_rates = [], []
    steps = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        report = replay(ReplayRequest(str(log), fast=True))
        total = time.perf_counter() - t0
        steps = report.steps
        assert report.max_abs_diff == 0.0, report
        loop_rates.append(steps / report.wall_s)
        total_rates.append(steps / total)
    return {
        "steps": steps,
        "loop_steps_per_s": round(statistics.median(loop_rates)),
        "total_steps_per_s": round(statistics.median(total_rates)),
        "target_steps_per_s": 10_000,
    }


def bench_realtime(seconds: float, tmp: Path) -> dict:
    request = RunRequest(profile="flat", duration_s=seconds, realtime=True, log=str(tmp / "rt.mcap"))
    summary = run(request).summary
    loop = summary.loop
    return {
        "steps": summary.steps,
        "nominal_ms": loop["nominal_ms"],
        "period_median_ms": loop["period_median_ms"],
        "period_p99_ms": loop["period_p99_ms"],
        "period_max_ms": loop["period_max_ms"],
        "deviation_p99_ms": loop["deviation_p99_ms"],
        "overruns": loop["overruns"],
        "target_deviation_p99_ms": 1.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log-seconds", type=float, default=40.0)  # flat is 6 m x 3 m: stay on it
    parser.add_argument("--realtime-seconds", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        load_before = _report.load_average()
        result = {
            "load_avg_at_start": load_before,
            "replay": bench_replay(args.log_seconds, args.repeats, tmp),
            "realtime_27hz": bench_realtime(args.realtime_seconds, tmp),
            "load_avg": _report.load_average(),
        }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    r, rt = result["replay"], result["realtime_27hz"]
    print(_report.load_line(load_before))
    replay_target = _report.vs_target(
        r["loop_steps_per_s"], r["target_steps_per_s"], "steps/s", higher_is_better=True
    )
    print(
        f"replay --fast, controller included (median of {args.repeats}): {r['loop_steps_per_s']} steps/s "
        f"in the loop, {r['total_steps_per_s']} steps/s overall ({r['steps']} steps); {replay_target}"
    )
    print(
        f"27 Hz real time on the simulator: period median {rt['period_median_ms']} ms, p99 "
        f"{rt['period_p99_ms']} ms, max {rt['period_max_ms']} ms; p99 |period - nominal| "
        f"{rt['deviation_p99_ms']} ms, {_report.vs_target(rt['deviation_p99_ms'], 1.0, 'ms')}; "
        f"overruns {rt['overruns']} of {rt['steps']} steps"
    )


if __name__ == "__main__":
    main()
