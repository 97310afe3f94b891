"""Benchmark: time per full ``Controller.step`` (all modules on, six forward models learning).

Run: ``python benchmarks/bench_controller.py [--steps N]``. Prints the load, median, p95 and p99 in
microseconds against the 30 us target, and the cost of ``snapshot_values()`` (what logging adds per
step). Every module is switched on (obstacle MRC, phototaxis, N1, backbone, IR elevation, reflexes without
the trained-model gate). The sensors come from a tiny synthetic body, built fresh each step outside the
timed region as a driver would: each foot reads contact when its own CTr command (3 steps ago) is low,
with a little deterministic jitter; ultrasonic, IR, light and current vary. The stop criterion is disabled,
so all six models learn on every timed step.
"""

from __future__ import annotations

import argparse
import time

import _report
import numpy as np

from amosctl.robot import CTR, N_LEGS, SensorReading
from amosctl.runtime.controller.config import ControllerConfig
from amosctl.runtime.controller.controller import Controller

TARGET_US = 30.0
"""Median time of one step the controller must stay within (us)."""


def build() -> Controller:
    """A controller with every module switched on and learning that cannot converge."""
    config = ControllerConfig.model_validate(
        {
            "cpg": {"mi": 0.06},
            "forward_model": {"start_step": 0, "stop_steps": 100_000},
            "local_leg": {"require_trained_model": False, "ir_elevation": True},
            "obstacle": {"enabled": True},
            "phototaxis": {"enabled": True},
            "power": {"enabled": True},
            "backbone": {"enabled": True, "start_step": 0},
        }
    )
    return Controller(config)


def reading(k: int, contact: np.ndarray, rng: np.random.Generator) -> SensorReading:
    """Step ``k``'s reading, built fresh as a driver would (not timed)."""
    return SensorReading(
        t=k * 0.0372,
        foot_contact=contact,
        ultrasonic=np.array([0.3 + 0.3 * np.sin(k / 50), 0.2]),
        ir=rng.uniform(0.0, 0.5, N_LEGS),
        current_a=2.0 + 0.1 * np.sin(k / 7),
        inclinometer_deg=np.zeros(2),
        light=np.array([0.2, 0.5, 0.4 + 0.1 * np.sin(k / 30)]),
        joint_angles=np.zeros(19),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="timed steps (default 20000)")
    parser.add_argument("--warmup", type=int, default=1_000, help="untimed steps first (default 1000)")
    args = parser.parse_args()
    ctl = build()
    total = args.warmup + args.steps
    rng = np.random.default_rng(1)
    history = [np.full(N_LEGS, -1.0)] * 3
    times = np.empty(args.steps)
    snap_times = np.empty(args.steps)
    clock = time.perf_counter_ns
    for k in range(total):
        jitter = 0.02 * ((k * 7919) % 13) / 13.0
        r = reading(k, np.where(history[-3] < 0.7, 1.0 - jitter, jitter), rng)
        t0 = clock()
        cmd = ctl.step(r)
        t1 = clock()
        ctl.snapshot_values()
        t2 = clock()
        history.append(cmd.values[CTR])
        history.pop(0)
        if k >= args.warmup:
            times[k - args.warmup] = t1 - t0
            snap_times[k - args.warmup] = t2 - t1
    learning = sum(s.learning for s in ctl.forward_model_status())
    step = _report.percentiles(times / 1e3)
    snap = _report.percentiles(snap_times / 1e3)
    print(_report.load_line())
    print(
        f"Controller.step: {_report.percentiles_text(step, 'us')} over {args.steps} steps "
        f"({learning}/6 forward models learning); {_report.vs_target(step['median'], TARGET_US, 'us')}"
    )
    print(
        f"snapshot_values(): {_report.percentiles_text(snap, 'us')} ({len(ctl.snapshot_names())} values); "
        + _report.ratio_text(snap["median"], step["median"], "median snapshot / median step")
    )


if __name__ == "__main__":
    main()
