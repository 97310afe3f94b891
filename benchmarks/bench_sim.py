"""Real-time factor (simulated s per wall s) of the simulated AMOS II: physics + every sensor per step.

Walks the fixed open-loop tripod on each ground (rigid flat; the yielding loose, rough, vegetated and the
terrain course, docs/terramechanics.md), without the camera (``--camera``: also with it, at its configured
size and rate), several repetitions each, and reports the median and range of the wall-clock RTF, the median
CPU-time RTF (less sensitive to other processes) and the machine's load average.

    python benchmarks/bench_sim.py [--seconds 10] [--repeats 5] [--camera] [--numpy-ground] [--json]

Targets (one core, no camera; see docs/simulator.md#speed): >= 50x on flat, >= 20x on the yielding grounds.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import _report

from amosctl.drivers.sim import SimDriver, TripodPattern
from amosctl.drivers.sim.ground import Ground, build_field
from amosctl.robot import MotorCommand

TARGET_RTF = {"flat": 50.0, "loose": 20.0, "rough": 20.0, "vegetated": 20.0, "terrain-course": 20.0}
"""Median wall-clock RTF each world must reach without the camera."""


def rtf(world: str, seconds: float, camera: bool, numpy_ground: bool = False) -> tuple[float, float]:
    """One timed walk (read all sensors, write one command per step): (wall RTF, CPU-time RTF);
    ``numpy_ground``: the yielding ground's numpy reference path instead of its compiled kernels."""
    pattern = TripodPattern()
    with SimDriver(world, camera=camera) as sim:
        sim.open()
        if numpy_ground and sim.ground is not None:
            sim.ground = Ground(sim.m, sim.config, build_field(sim.world, sim.seed), compiled=False)
        sim.start()
        if camera:
            sim.capture_frame()  # create the GL context outside the timed part
        steps = int(round(seconds / sim.step_s))
        stand = sim.config.stand
        t0, c0 = time.perf_counter(), time.process_time()
        for k in range(steps):
            sim.read()
            sim.write(MotorCommand(pattern.command(k * sim.step_s, stand)))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return steps * sim.step_s / wall, steps * sim.step_s / cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=5, help="runs per case")
    parser.add_argument(
        "--worlds", nargs="+", default=["flat", "loose", "rough", "vegetated", "terrain-course"]
    )
    parser.add_argument("--camera", action="store_true", help="also time each world with the camera")
    parser.add_argument(
        "--numpy-ground",
        action="store_true",
        help="yielding grounds on their numpy reference path (the speed before the compiled kernels)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    load_before = _report.load_average()
    rows = []
    for world in args.worlds:
        for camera in (False, True) if args.camera else (False,):
            pairs = [rtf(world, args.seconds, camera, args.numpy_ground) for _ in range(args.repeats)]
            runs = [w for w, _ in pairs]
            rows.append(
                {
                    "world": world,
                    "camera": camera,
                    "median_rtf": statistics.median(runs),
                    "min_rtf": min(runs),
                    "max_rtf": max(runs),
                    "median_cpu_rtf": statistics.median(c for _, c in pairs),
                    "runs": len(runs),
                }
            )
    result = {
        "seconds_per_run": args.seconds,
        "load_avg_at_start": load_before,
        "load_avg": _report.load_average(),
        "cpus": os.cpu_count(),
        "ground": "numpy" if args.numpy_ground else "compiled",
        "results": rows,
    }
    if args.json:
        print(json.dumps(result))
        return
    ground = "numpy reference" if args.numpy_ground else "compiled"
    print(f"{_report.load_line(load_before)}; {args.repeats} x {args.seconds:g} s per case; {ground} ground")
    print(f"{'world':<15} {'camera':<7} {'median':>8} {'min':>8} {'max':>8} {'cpu-time':>9}")
    for row in rows:
        print(f"{row['world']:<15} {'yes' if row['camera'] else 'no':<7} {row['median_rtf']:>7.1f}x "
              f"{row['min_rtf']:>7.1f}x {row['max_rtf']:>7.1f}x {row['median_cpu_rtf']:>8.1f}x")  # fmt: skip
    by_case = {(row["world"], row["camera"]): row["median_rtf"] for row in rows}
    for world in args.worlds:
        plain = by_case[(world, False)]
        parts = []
        if (world, True) in by_case:
            camera = by_case[(world, True)]
            parts.append(_report.ratio_text(plain, camera, "median RTF without / with the camera"))
        if world in TARGET_RTF:
            target = _report.vs_target(plain, TARGET_RTF[world], higher_is_better=True)
            parts.insert(0, f"without the camera {target}")
        print(f"{world}: " + "; ".join(parts))


if __name__ == "__main__":
    main()
