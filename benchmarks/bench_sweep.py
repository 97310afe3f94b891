"""Sweep throughput: cells per second serially and on the process pool, and the pool's parallel efficiency.

A cell is one closed-loop walk of ``--seconds`` simulated seconds (``amosctl.experiments.run_cell:walk``,
the flat profile at MI 0.19, its log in a temporary folder), the size of a paper experiment's cell. Each
repeat runs ``--cells`` cells serially (in this process) and then on a pool of ``--workers`` processes
(default: the CPU count), both through :func:`amosctl.experiments.sweep.run_sweep` without a cache, and
times the whole call (the pool's start included). Efficiency = (pool rate / serial rate) / workers; the
target is >= 85 %. The first pool of a process also starts the fork server (it imports the simulator
once); it is reported apart, the headline is the median over the repeats.

    python benchmarks/bench_sweep.py [--seconds 5] [--cells 24] [--repeats 3] [--workers N] [--json]

The machine is shared: the load average is part of the figure (``_report.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import _report

from amosctl.experiments.sweep import Cell, run_sweep

WALK = "amosctl.experiments.run_cell:walk"
TARGET_EFFICIENCY = 0.85


def cells(n: int, seconds: float, world: str, first_seed: int) -> list[Cell]:
    """``n`` walks that differ only by seed (so every one runs: no cache here anyway)."""
    params = {"profile": "flat", "world": world, "mi": 0.19, "duration_s": seconds}
    return [Cell.of("bench-walk", params, seed=first_seed + i) for i in range(n)]


def timed(executor: str, batch: list[Cell], workers: int) -> tuple[float, list[float]]:
    """Wall-clock seconds of one sweep of ``batch``, and the seconds each cell took where it ran."""
    t0 = time.perf_counter()
    out = run_sweep(WALK, batch, executor=executor, workers=workers)  # type: ignore[arg-type]
    wall = time.perf_counter() - t0
    assert out.ran == len(batch)
    return wall, [s for s in out.cell_s if s is not None]


def overhead_share(wall: float, cell_s: list[float], workers: int) -> float:
    """The share of the pool's wall time its workers were not running a cell (start, feeding, shutdown):
    the executor's own cost, apart from cells slowed down by cores that other work took."""
    return max(0.0, 1.0 - sum(cell_s) / (wall * workers))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per walk (cell)")
    parser.add_argument("--cells", type=int, default=24, help="cells per sweep")
    parser.add_argument("--repeats", type=int, default=3, help="serial + pool sweeps to take the median of")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="pool workers")
    parser.add_argument("--world", default="flat", help="the world every cell walks")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    load_before = _report.load_average()
    run_sweep(WALK, cells(1, args.seconds, args.world, 10**6))  # imports and first-call costs, untimed
    serial_rates, pool_rates, efficiencies, overheads = [], [], [], []
    serial_cell_s: list[float] = []
    pool_cell_s: list[float] = []
    for repeat in range(args.repeats + 1):  # repeat 0: the cold fork server, reported apart
        batch = cells(args.cells, args.seconds, args.world, repeat * args.cells)
        serial_wall, serial_cells = timed("serial", batch, 1)
        pool_wall, pool_cells = timed("pool", batch, args.workers)
        serial_rates.append(args.cells / serial_wall)
        pool_rates.append(args.cells / pool_wall)
        efficiencies.append(serial_wall / pool_wall / args.workers)
        overheads.append(overhead_share(pool_wall, pool_cells, args.workers))
        if repeat:
            serial_cell_s += serial_cells
            pool_cell_s += pool_cells
    cold = {
        "serial_cells_s": serial_rates[0],
        "pool_cells_s": pool_rates[0],
        "efficiency": efficiencies[0],
        "pool_overhead_share": overheads[0],
    }
    serial_rates, pool_rates = serial_rates[1:], pool_rates[1:]
    efficiencies, overheads = efficiencies[1:], overheads[1:]
    report = {
        "seconds_per_cell": args.seconds,
        "world": args.world,
        "cells": args.cells,
        "repeats": args.repeats,
        "workers": args.workers,
        "serial_cells_s": _report.percentiles(serial_rates),
        "pool_cells_s": _report.percentiles(pool_rates),
        "efficiency": _report.percentiles(efficiencies),
        "efficiency_median_of_repeats": statistics.median(efficiencies),
        "efficiencies": efficiencies,
        "serial_cell_s": _report.percentiles(serial_cell_s),
        "pool_cell_s": _report.percentiles(pool_cell_s),
        "pool_overhead_share": _report.percentiles(overheads),
        "cold_fork_server": cold,
        "target_efficiency": TARGET_EFFICIENCY,
        "load_avg_at_start": load_before,
        "load_avg": _report.load_average(),
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return
    eff = statistics.median(efficiencies)
    print(
        f"{args.cells} cells of a {args.seconds:g} s walk on {args.world}, {args.repeats} repeats, "
        f"pool of {args.workers} workers (forkserver)"
    )
    print(f"serial: {_report.percentiles_text(serial_rates, 'cells/s', 2)}")
    print(f"pool:   {_report.percentiles_text(pool_rates, 'cells/s', 2)}")
    ratio = _report.ratio_text(statistics.median(pool_rates), statistics.median(serial_rates), "pool/serial")
    print(ratio)
    print(
        f"parallel efficiency (median of repeats): {eff:.0%} "
        f"({', '.join(f'{e:.0%}' for e in efficiencies)}); "
        f"{_report.vs_target(eff, TARGET_EFFICIENCY, higher_is_better=True)}"
    )
    print(f"one cell serially:    {_report.percentiles_text(serial_cell_s, 's', 3)}")
    print(f"one cell in a worker: {_report.percentiles_text(pool_cell_s, 's', 3)}")
    print(
        f"pool overhead (workers not running a cell): median {statistics.median(overheads):.0%} of its "
        f"wall time; the rest of the gap to 100 % is cells slowed by cores other work took"
    )
    print(
        f"first pool of the process (cold fork server): {cold['pool_cells_s']:.2f} cells/s, "
        f"efficiency {cold['efficiency']:.0%}, overhead {cold['pool_overhead_share']:.0%}"
    )
    print(_report.load_line(load_before))


if __name__ == "__main__":
    main()
