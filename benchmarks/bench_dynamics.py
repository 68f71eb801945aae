"""Median time of one M(q) and C(q, q-dot) evaluation, next to the MuJoCo-based computation.

    python benchmarks/bench_dynamics.py

Goals: issue 4, at most 50 microseconds for the lumped model on one core; issue 12 (compiled kernels), at most
10 microseconds, against 1,039 us for the MuJoCo-based route on the machine that set it (a ratio of 1/104).
"""

from __future__ import annotations

import numpy as np
from _common import machine, median_time, table

from vgt7sim import Params
from vgt7sim.kernels import warm_up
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
        ("lumped, compiled fast path (controller)", lambda: lumped.terms(q, qd)),
        ("lumped, compiled fast path, no limit check", lambda: lumped.terms(q, qd, check=False)),
        ("lumped, vectorised reference", lambda: lumped.terms_reference(q, qd)),
        ("full (27 bodies), vectorised", lambda: full.terms(q, qd)),
        ("MuJoCo: G^T M G and G^T tau (mj_fullM, mj_inverse)", lambda: mujoco_mass_and_bias(plant, q, qd)),
    ):
        t = median_time(fn, repeat=9, number=300)
        times[label] = t
        rows.append([label, f"{t * 1e6:.1f}"])
    print(f"machine: {machine()}")
    print(f"numba kernels ready in {warm_up():.1f} s (a compile on the first run, a cache load afterwards)")
    print(table(["computation of M and C at one state", "median time [us]"], rows))
    fast = times["lumped, compiled fast path (controller)"]
    ratio = times["MuJoCo: G^T M G and G^T tau (mj_fullM, mj_inverse)"] / fast
    print(f"lumped compiled path vs MuJoCo-based: {ratio:.0f}x faster (goal's ratio: 104x); "
          f"vs the vectorised reference: {times['lumped, vectorised reference'] / fast:.0f}x; "
          f"goal <= 10 us: {'met' if fast <= 10e-6 else 'not met'} here ({fast * 1e6:.1f} us)")


if __name__ == "__main__":
    main()
