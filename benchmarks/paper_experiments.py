"""The paper's first experiment in the simulator: energy per metre of each gait on each terrain group.

Manoonpong et al. (2013), section 3 and Figure 8: AMOS II walked each terrain group (hard, loose, rough,
vegetated) with the gaits slow wave (MI 0.02) ... fast tripod (0.19), local leg control on, and the energy
E = I V t of walking 1 m was measured; the most efficient gait was fast wave on loose, tetrapod on rough and
fast tripod on hard and vegetated ground. Here each (terrain, gait) pair is walked closed loop (the
profile's controller with its calibrated forward models, reflexes on) for ``--seconds`` on the terrain's
world, enlarged so that no gait walks off it, repeated with different heightfield/noise seeds; the table
gives distance (planar displacement of the trunk), speed, electrical energy per metre (servo supply incl.
the idle draw, as the current sensor sees it) and the most efficient gait per terrain next to the paper's.

    python benchmarks/paper_experiments.py [--seconds 30] [--repeats 2] [--profile flat] [--json]

Deterministic for a given command line; the runs are spread over two worker processes.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import _report

from amosctl.runtime.energy import energy_per_metre

TERRAINS: dict[str, str] = {"hard": "flat", "loose": "loose", "rough": "rough", "vegetated": "vegetated"}
"""Terrain group -> simulator world."""
GAITS: dict[str, float] = {
    "slow_wave": 0.02,
    "fast_wave": 0.04,
    "tetrapod": 0.06,
    "caterpillar": 0.09,
    "intermixed": 0.12,
    "fast_tripod": 0.19,
}
"""The six gaits of the paper's Figure 4 and their MI."""
PAPER_BEST: dict[str, str] = {
    "hard": "fast_tripod",
    "loose": "fast_wave",
    "rough": "tetrapod",
    "vegetated": "fast_tripod",
}
"""Most energy-efficient gait per terrain group (paper Figure 8)."""
FIELD_M = 30.0
"""Each world's ground patches are extended to at least this size around the start (m)."""


def walk(profile: str, terrain: str, mi: float, seconds: float, seed: int) -> dict[str, float | bool]:
    """One closed-loop walk; returns distance (m), duration (s), energy (J), fell."""
    import numpy as np

    from amosctl.app.compose import enlarged_world, make_controller, resolve_calibration
    from amosctl.drivers.sim import SimDriver
    from amosctl.profile import load_profile

    prof = load_profile(profile).profile
    calibration, _ = resolve_calibration(prof, None)
    ctl = make_controller(prof, calibration)
    ctl.set_mi(mi)
    world = enlarged_world(TERRAINS[terrain], FIELD_M)
    with SimDriver(world, config=prof.sim, step_s=prof.loop.step_s, seed=seed) as sim:
        sim.open()
        sim.start()
        start = sim.ground_truth().position_m.copy()
        steps = int(round(seconds / sim.step_s))
        for _ in range(steps):
            sim.write(ctl.step(sim.read()))
        gt = sim.ground_truth()
        distance = float(np.linalg.norm(gt.position_m[:2] - start[:2]))
        return {
            "distance_m": distance,
            "seconds": steps * sim.step_s,
            "energy_j": sim.energy_j,
            "fell": gt.fell,
        }


def _job(args: tuple[str, str, str, float, float, int]) -> tuple[str, str, int, dict[str, float | bool]]:
    profile, terrain, gait, mi, seconds, seed = args
    return terrain, gait, seed, walk(profile, terrain, mi, seconds, seed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per walk")
    parser.add_argument("--repeats", type=int, default=2, help="walks per (terrain, gait), seeds 0..n-1")
    parser.add_argument("--profile", default="flat", help="profile whose controller and calibration walk")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    jobs = [
        (args.profile, terrain, gait, mi, args.seconds, seed)
        for terrain in TERRAINS
        for gait, mi in GAITS.items()
        for seed in range(args.repeats)
    ]
    load_before = _report.load_average()
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        results = list(pool.map(_job, jobs))
    wall = time.perf_counter() - t0
    rows = []
    for terrain in TERRAINS:
        for gait, mi in GAITS.items():
            runs = [r for t, g, _, r in results if t == terrain and g == gait]
            dist = statistics.median(float(r["distance_m"]) for r in runs)
            energy = statistics.median(float(r["energy_j"]) for r in runs)
            seconds = float(runs[0]["seconds"])
            per_m = [
                e
                for r in runs
                if (e := energy_per_metre(float(r["energy_j"]), float(r["distance_m"]))) is not None
            ]
            rows.append(
                {
                    "terrain": terrain,
                    "world": TERRAINS[terrain],
                    "gait": gait,
                    "mi": mi,
                    "distance_m": dist,
                    "speed_m_s": dist / seconds,
                    "energy_j": energy,
                    "energy_per_m_j": statistics.median(per_m) if per_m else None,
                    "fell": any(bool(r["fell"]) for r in runs),
                }
            )
    best = {}
    for terrain in TERRAINS:
        valid = [
            r for r in rows if r["terrain"] == terrain and r["energy_per_m_j"] is not None and not r["fell"]
        ]
        best[terrain] = min(valid, key=lambda r: r["energy_per_m_j"])["gait"] if valid else None
    report = {
        "profile": args.profile,
        "seconds": args.seconds,
        "repeats": args.repeats,
        "rows": rows,
        "best": best,
        "paper_best": PAPER_BEST,
        "wall_s": wall,
        "load_avg_at_start": load_before,
        "load_avg": _report.load_average(),
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"profile {args.profile}, {args.seconds:g} s per walk, median of {args.repeats} seeds")
    print(f"{'terrain':10} {'gait':12} {'MI':>5} {'dist m':>7} {'speed m/s':>9} {'E J':>7} {'E/m J/m':>8}")
    for r in rows:
        per_m = "-" if r["energy_per_m_j"] is None else f"{r['energy_per_m_j']:.0f}"
        mark = " *" if best[r["terrain"]] == r["gait"] else ""
        fell = " (fell)" if r["fell"] else ""
        print(
            f"{r['terrain']:10} {r['gait']:12} {r['mi']:5.2f} {r['distance_m']:7.2f} {r['speed_m_s']:9.3f} "
            f"{r['energy_j']:7.0f} {per_m:>8}{mark}{fell}"
        )
    print("most efficient (* above) vs paper:")
    for terrain in TERRAINS:
        agree = "agrees" if best[terrain] == PAPER_BEST[terrain] else "differs"
        print(f"  {terrain:10} sim {best[terrain]!s:12} paper {PAPER_BEST[terrain]:12} {agree}")
    print(f"wall {wall:.1f} s; {_report.load_line(load_before)}")


if __name__ == "__main__":
    main()
