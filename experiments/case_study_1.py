"""Case Study 1 of the paper: the closed spatial curve, CFC and SCM (cf. paper Figs 4-6).

    python experiments/case_study_1.py [--out results/case1] [--seed 0] [--thresholds 0.2,0.1,0.05]

Runs CFC and SCM at the paper's threshold (0.2 mm), then SCM at the extra thresholds given
(our CFC stays under 0.2 mm here, so at the paper's threshold SCM never switches on; lower
thresholds show what the switching does to the start-up transient). Writes one directory
per run, ``results.md`` and the comparison figures.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from vgt7sim import RunSpec
from vgt7sim.studies.case_runs import run_all


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/case1")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--thresholds", default="", help="extra SCM thresholds [mm], comma-separated")
    args = ap.parse_args()
    specs = [RunSpec(case=1, controller="cfc", seed=args.seed), RunSpec(case=1, controller="scm", seed=args.seed)]
    out = Path(args.out)
    run_all(specs, out, progress=lambda m: print(m, file=sys.stderr, flush=True))
    extra = [float(x) for x in args.thresholds.split(",") if x.strip()]
    if extra:
        sweep = [replace(specs[1], controller_options={"threshold": thr * 1e-3}) for thr in extra]
        for thr, spec in zip(extra, sweep, strict=True):
            run_all([spec], out / f"threshold_{thr:g}mm", progress=lambda m: print(m, file=sys.stderr, flush=True))
    print((out / "results.md").read_text())


if __name__ == "__main__":
    main()
