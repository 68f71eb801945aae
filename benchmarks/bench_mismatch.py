"""Mismatch-study throughput (trials per minute) with 1 and 2 local workers, and the ratio.

    python benchmarks/bench_mismatch.py [--trials 8] [--duration 1.0]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from _common import machine, table

from vgt7sim.studies.runner import run_study
from vgt7sim.studies.spec import Study


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--duration", type=float, default=1.0, help="simulated seconds per trial (Case 1, CFC)")
    args = ap.parse_args()
    levels = tuple(float(x) for x in range(-20, -20 + 5 * args.trials, 5))
    rows, rates = [], {}
    for workers in (1, 2):
        study = Study(kind="sweep", case=1, controllers=("cfc",), factor="friction", levels=levels,
                      duration=args.duration, name=f"bench{workers}")
        out = Path(tempfile.mkdtemp())
        start = time.perf_counter()
        run_study(study, out, workers=workers)
        wall = time.perf_counter() - start
        rates[workers] = args.trials / wall * 60
        rows.append([workers, args.trials, f"{wall:.1f}", f"{rates[workers]:.1f}"])
    print(f"machine: {machine()}")
    print(table(["workers", "trials", "wall [s]", "trials per minute"], rows))
    print(f"2 workers vs 1: {rates[2] / rates[1]:.2f}x")


if __name__ == "__main__":
    main()
