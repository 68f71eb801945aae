"""Time to plan Case 1 at 1 kHz with ``redundancy="forces"`` (and Case 2 with its cutting force), next to the
eq-12 plan it starts from.

    python benchmarks/bench_force_plan.py [--repeat 1]

Goal (issue 13): at most 30 s for Case 1 at 1 kHz on 2 cores.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import machine, table

from vgt7sim import Params, RunSpec, plan_run
from vgt7sim.kernels import warm_up
from vgt7sim.planning.planner import plan
from vgt7sim.tasks.cases import case_study


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    warm_up()
    params = Params.nominal()
    rows, case1 = [], 0.0
    for case, forces in ((1, False), (2, True)):
        eq12, force = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            plan(case_study(case).path, params)
            eq12.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            jt = plan_run(RunSpec(case=case, controller="cfc", forces=forces, redundancy="forces"))
            force.append(time.perf_counter() - t0)
        a, b = float(np.median(eq12)), float(np.median(force))
        case1 = b if case == 1 else case1
        st = jt.stats
        rows.append([f"Case {case}" + (", forces" if forces else ""), len(jt), f"{a:.2f}", f"{b:.1f}", f"{b / a:.1f}",
                     f"{st['evaluations']}", f"{st['rms_force_eq12_N']:.1f} -> {st['rms_force_N']:.1f}"])
    print(f"machine: {machine()}")
    print(table(["path", "samples", "eq-12 plan [s]", "force-optimal plan [s]", "ratio", "objective evaluations",
                 "model RMS leg force [N]"], rows))
    print(f"goal: Case 1 at 1 kHz <= 30 s: {'met' if case1 <= 30.0 else 'NOT met'} ({case1:.1f} s)")


if __name__ == "__main__":
    main()
