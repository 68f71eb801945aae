"""Case Study 2 of the paper: two straight segments with cubic time scaling, CFC and SCM,
without and with the cutting and disturbance forces (cf. paper Figs 7-9).

    python experiments/case_study_2.py [--out results/case2] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vgt7sim.studies.case_runs import default_runs, run_all


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/case2")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out = Path(args.out)
    run_all(default_runs(cases=(2,), seed=args.seed), out, progress=lambda m: print(m, file=sys.stderr, flush=True))
    print((out / "results.md").read_text())


if __name__ == "__main__":
    main()
