"""Median time of one M(q) and C(q, q-dot) evaluation, next to the MuJoCo-based computation.

    python benchmarks/bench_dynamics.py

Goal (issue 4): at most 50 microseconds for the lumped model on one core.
"""

from __future__ import annotations

import numpy as np
from _common import machine, median_time, table

from vgt7sim import Params
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.validation.crosscheck import crosscheck_plant, mujoco_mass_and_bias


def main() -> None:
    params = Params.nominal()
    rng = np.random.default_rng(0)
    q = params.q_home + rng.uniform(-0.01, 0.01, 7)
    qd = rng.uniform(-0.2, 0.2, 7)
    plant = crosscheck_plant(params)
    rows = []
    times = {}
    lumped, full = DynamicsModel(params, "lumped"), DynamicsModel(params, "full")
    for label, fn in (
        ("lumped, fast path (controller)", lambda: lumped.terms(q, qd)),
        ("lumped, fast path, no limit check", lambda: lumped.terms(q, qd, check=False)),
        ("lumped, vectorised reference", lambda: lumped.terms_reference(q, qd)),
        ("full (27 bodies), vectorised", lambda: full.terms(q, qd)),
        ("MuJoCo: G^T M G and G^T tau (mj_fullM, mj_inverse)", lambda: mujoco_mass_and_bias(plant, q, qd)),
    ):
        t = median_time(fn, repeat=9, number=300)
        times[label] = t
        rows.append([label, f"{t * 1e6:.1f}"])
    print(f"machine: {machine()}")
    print(table(["computation of M and C at one state", "median time [us]"], rows))
    fast = times["lumped, fast path (controller)"]
    print(f"lumped fast path vs MuJoCo-based: {times['MuJoCo: G^T M G and G^T tau (mj_fullM, mj_inverse)'] / fast:.1f}x "
          f"faster; goal <= 50 us: {'met' if fast <= 50e-6 else 'not met'}")


if __name__ == "__main__":
    main()
