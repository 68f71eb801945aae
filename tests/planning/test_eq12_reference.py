"""Eq 12 itself, written out here from the paper and solved with the tool tip of MuJoCo's model: the
project's IK must find the same optimum. Nothing of vgt7sim's cost or kinematics is used for the reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from vgt7sim import Params, ik_solve
from vgt7sim.errors import AssemblyError
from vgt7sim.sim.plant import Plant
from vgt7sim.tasks.cases import case_study


def phi_paper(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray) -> float:
    """Eq 12: Phi = 1/n sum_i ((q_i - q_i*) / (q_iM - q_im))^2, q_i* the middle of the range, n = 7."""
    q_star = (q_min + q_max) / 2.0
    return float(np.sum(((q - q_star) / (q_max - q_min)) ** 2) / 7.0)


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(Params.nominal())


def mujoco_tip(plant: Plant, q: np.ndarray) -> np.ndarray:
    """The tool tip of the MJCF (the ``tip`` site) with the mechanism assembled at q."""
    try:
        plant.reset(np.clip(q, plant.params.lower, plant.params.upper))
    except AssemblyError:
        return np.full(3, 10.0)
    return plant.tip.copy()


@pytest.mark.parametrize(("case", "t"), [(1, 0.0), (1, 2.1), (2, 1.3), (2, 3.4)])
def test_ik_is_the_optimum_of_eq_12(plant: Plant, case: int, t: float) -> None:
    p = Params.nominal()
    lo, hi = np.asarray(p.q_min, float), np.asarray(p.q_max, float)
    r = case_study(case).path.sample(np.array([t])).r[0]
    ours = ik_solve(r, p).q
    ref = minimize(lambda q: phi_paper(q, lo, hi), p.q_home, method="SLSQP", bounds=list(zip(lo, hi, strict=True)),
                   constraints=[{"type": "eq", "fun": lambda q: (mujoco_tip(plant, q) - r) * 1e3}],
                   options={"ftol": 1e-12, "maxiter": 1000, "eps": 1e-7})
    assert np.linalg.norm(mujoco_tip(plant, ref.x) - r) < 1e-8, ref.message  # the reference is on the path
    assert np.linalg.norm(mujoco_tip(plant, ours) - r) < 1e-9  # our optimum lies on the path, in MuJoCo's eyes
    assert phi_paper(ours, lo, hi) <= phi_paper(ref.x, lo, hi) + 1e-10  # and is no worse than the reference
    np.testing.assert_allclose(ours, ref.x, atol=2e-5)
