"""The paper's experiments, now the suite of ``amosctl experiment`` (docs/experiments.md).

This script used to walk its own copy of the energy table (paper Figure 8) with its own terrain and gait
lists; that measurement is the ``energy`` experiment of :mod:`amosctl.experiments.definitions`, which
walks each ground with the profile made for it, caches every cell and judges the result against the
paper. Kept as a thin entry point so existing commands keep working:

    python benchmarks/paper_experiments.py [--quick] [--out experiments] [--json] [NAME ...]

runs the named experiments (default: energy) and prints their verdicts, as ``amosctl experiment`` does.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from amosctl.app.experiment import ExperimentRequest, run_experiment


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", default=["energy"], help="experiments (default: energy)")
    parser.add_argument("--quick", action="store_true", help="the few-minute version")
    parser.add_argument("--out", type=Path, default=Path("experiments"), help="output folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    results = [run_experiment(ExperimentRequest(name=n, out=args.out, quick=args.quick)) for n in args.names]
    if args.json:
        print(json.dumps([r.as_dict() for r in results], indent=2))
        return
    for r in results:
        print(f"{r.name} ({r.figure}): {r.verdict.status}; paper: {r.verdict.paper}; "
              f"ours: {r.verdict.measured}")  # fmt: skip


if __name__ == "__main__":
    main()
