"""Benchmark: the cost of logging one full step, the file size it makes, and how fast logs read back.

What ``LogWriter.write_step`` does per step: encode sensors + motors + a ~150-float controller snapshot
to JSON and add three messages to the MCAP writer (zstd chunks, flushed once per second of log time).
Target: <= 100 us median per step. Reported: median / p95 / p99 / max per step (us), bytes per step, MB per
hour at 27 Hz, and read-back throughput of the hardened reader (steps/s, with and without the snapshot).
Reported apart: the cost of a simulator run's body topics (``LogWriter.write_body``: trunk pose, feet,
joints every step, the 26 link transforms every ``TF_EVERY_STEPS``), from body states of a real MuJoCo
model, and the bytes they add.

    python benchmarks/bench_log.py [--steps 20000] [--snapshot 150] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import _report
import numpy as np

from amosctl.drivers.base import BodyState
from amosctl.robot import DEFAULT_STEP_S, MotorCommand, SensorReading
from amosctl.runtime.log import LogWriter, open_log

TARGET_US = 100.0
"""Median cost of logging one step (us)."""


def _steps(
    n_distinct: int, n_snapshot: int, nan_every: int
) -> list[tuple[SensorReading, MotorCommand, np.ndarray]]:
    """Realistic-looking step data: smooth oscillations plus noise, NaN in one value every ``nan_every``."""
    rng = np.random.default_rng(1)
    out = []
    for k in range(n_distinct):
        phase = 2 * np.pi * 0.19 * k / 2
        s = SensorReading(
            t=k * DEFAULT_STEP_S,
            foot_contact=np.clip(np.sin(phase + np.arange(6)) + rng.normal(0, 0.05, 6), 0, 1),
            ultrasonic=rng.random(2) * 0.1,
            ir=rng.random(6) * 0.05,
            current_a=1.2 + rng.normal(0, 0.1),
            inclinometer_deg=rng.normal(0, 2, 2),
            light=rng.random(3),
            joint_angles=np.sin(phase + np.arange(19) * 0.3) * 0.8,
        )
        snap = np.sin(phase + np.arange(n_snapshot) * 0.1) + rng.normal(0, 1e-3, n_snapshot)
        if nan_every and k % nan_every == 0:
            snap[k % n_snapshot] = np.nan
        out.append((s, MotorCommand(np.sin(phase + np.arange(19)) * 0.9), snap))
    return out


def _body_states(n: int) -> list[BodyState]:
    """Body states of the simulator moving its legs (the shapes and numbers write_body logs in a run)."""
    from amosctl.drivers.sim import SimDriver

    sim = SimDriver("flat")
    sim.open()
    sim.start()
    out = []
    for k in range(n):
        sim.read()
        sim.write(MotorCommand(0.5 * np.sin(2 * np.pi * k * DEFAULT_STEP_S + np.arange(19))))
        out.append(sim.body_state())
    sim.close()
    return out


def run(n_steps: int, n_snapshot: int, nan_every: int) -> dict[str, float]:
    names = [f"signal_{i}" for i in range(n_snapshot)]
    data = _steps(256, n_snapshot, nan_every)
    bodies = _body_states(64)
    body_us = np.empty(n_steps)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        per_step = np.empty(n_steps)
        clock = time.perf_counter_ns
        with LogWriter(path, {"profile": "bench"}, names) as w:
            for k in range(n_steps):
                s, c, snap = data[k % len(data)]
                t0 = clock()
                w.write_step(k, k * DEFAULT_STEP_S, s, c, snap)
                per_step[k] = clock() - t0
        size = path.stat().st_size
        body_path = Path(tmp) / "bench-body.mcap"
        with LogWriter(body_path, {"profile": "bench"}, names) as w:
            for k in range(n_steps):
                s, c, snap = data[k % len(data)]
                w.write_step(k, k * DEFAULT_STEP_S, s, c, snap)
                t0 = clock()
                w.write_body(k, k * DEFAULT_STEP_S, bodies[k % len(bodies)])
                body_us[k] = clock() - t0
        body_bytes = body_path.stat().st_size - size
        t0 = time.perf_counter()
        n_read = sum(1 for _ in open_log(path).steps())
        read_full = n_read / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        n_read2 = sum(1 for _ in open_log(path).steps(snapshot=False))
        read_nosnap = n_read2 / (time.perf_counter() - t0)
    us = per_step / 1e3
    write = _report.percentiles(us)
    steps_per_hour = 3600 / DEFAULT_STEP_S
    return {
        "steps": n_steps,
        "snapshot_floats": n_snapshot,
        "write_median_us": write["median"],
        "write_p95_us": write["p95"],
        "write_p99_us": write["p99"],
        "write_max_us": float(us.max()),
        "bytes_per_step": size / n_steps,
        "mb_per_hour_27hz": size / n_steps * steps_per_hour / 1e6,
        "body_median_us": float(np.median(body_us / 1e3)),
        "body_p99_us": float(np.percentile(body_us / 1e3, 99)),
        "body_bytes_per_step": body_bytes / n_steps,
        "read_steps_per_s": read_full,
        "read_steps_per_s_no_snapshot": read_nosnap,
        "load_avg": _report.load_average(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="steps to write (default 20000)")
    parser.add_argument("--snapshot", type=int, default=150, help="snapshot floats per step (default 150)")
    parser.add_argument(
        "--nan-every", type=int, default=50, help="a NaN in the snapshot every N steps (0: none)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    result = run(args.steps, args.snapshot, args.nan_every)
    if args.json:
        print(json.dumps(result))
        return
    print(f"log write, {result['steps']} steps, {result['snapshot_floats']}-float snapshot, zstd, 1 s flush")
    write = {key: result[f"write_{key}_us"] for key in _report.PERCENTILES}
    print(
        f"  write_step   {_report.percentiles_text(write, 'us')}, max {result['write_max_us']:.0f} us; "
        + _report.vs_target(write["median"], TARGET_US, "us")
    )
    print(
        f"  size         {result['bytes_per_step']:.0f} B/step   "
        f"{result['mb_per_hour_27hz']:.1f} MB/hour at 27 Hz"
    )
    print(
        f"  write_body   median {result['body_median_us']:.0f} us, p99 {result['body_p99_us']:.0f} us "
        f"(simulator body topics, apart from the target), +{result['body_bytes_per_step']:.0f} B/step"
    )
    print(
        f"  read back    {result['read_steps_per_s']:.0f} steps/s   "
        f"{result['read_steps_per_s_no_snapshot']:.0f} steps/s without snapshot"
    )
    print(f"  {_report.load_line()}")


if __name__ == "__main__":
    main()
