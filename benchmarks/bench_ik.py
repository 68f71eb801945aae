"""Time to plan Case 1 at 1 kHz (6,284 points), next to scipy SLSQP with numerical gradients.

    python benchmarks/bench_ik.py [--sample 60]

Goal (issue 3): at most 2 s for the whole path on one core.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import machine, table
from scipy.optimize import minimize

from vgt7sim import Params
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.planning.kkt import joint_limit_cost
from vgt7sim.planning.planner import plan
from vgt7sim.tasks.cases import case_study


def slsqp_reference(r: np.ndarray, params: Params, q0: np.ndarray) -> np.ndarray:
    res = minimize(lambda x: joint_limit_cost(x, params)[0], q0, method="SLSQP",
                   bounds=list(zip(params.lower, params.upper, strict=True)),
                   constraints=[{"type": "eq", "fun": lambda x: tip_jets(x, np.zeros(7), params, check=False).pos - r}],
                   options={"ftol": 1e-15, "maxiter": 500, "eps": 1e-8})
    return res.x


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sample", type=int, default=60, help="points solved by the reference")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    params = Params.nominal()
    traj = case_study(1).path
    walls = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        jt = plan(traj, params)
        walls.append(time.perf_counter() - t0)
    ours = float(np.median(walls))
    idx = np.linspace(0, len(jt) - 1, args.sample).astype(int)
    t0 = time.perf_counter()
    worst = 0.0
    for i in idx:  # cold start from home, as fmincon would be used point by point
        x = slsqp_reference(jt.r[i], params, params.q_home)
        worst = max(worst, float(np.abs(x - jt.q[i]).max()))
    per_point = (time.perf_counter() - t0) / len(idx)
    print(f"machine: {machine()}")
    print(table(["solver", "points", "time per point [ms]", "whole path (6,284 pts) [s]", "max |q - q_ref|"], [
        ["vgt7sim.plan (exact KKT Newton, batched)", len(jt), f"{ours / len(jt) * 1e3:.3f}", f"{ours:.2f}", "-"],
        ["scipy SLSQP, FD gradients (sample)", len(idx), f"{per_point * 1e3:.2f}", f"{per_point * len(jt):.1f} (est.)",
         f"{worst:.1e}"],
    ]))
    print(f"speed-up: {per_point * len(jt) / ours:.0f}x; goal <= 2 s: {'met' if ours <= 2.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
