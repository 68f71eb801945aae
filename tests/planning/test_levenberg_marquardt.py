"""The force plan's least-squares solver against known optima and against scipy's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from vgt7sim.planning.levenberg_marquardt import levenberg_marquardt


def _rosenbrock(x):
    return np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]])


def _rosenbrock_jac(x):
    return np.array([[-20.0 * x[0], 10.0], [-1.0, 0.0]])


def test_rosenbrock_reaches_its_known_minimum() -> None:
    res = levenberg_marquardt(_rosenbrock, _rosenbrock_jac, np.array([-1.2, 1.0]), max_nfev=200)
    assert res.status > 0
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-9)
    assert res.cost < 1e-20


def test_a_linear_problem_reaches_the_least_squares_solution() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal((40, 5)), rng.standard_normal(40)
    res = levenberg_marquardt(lambda x: a @ x - b, lambda x: a, np.zeros(5), max_nfev=100)
    expected = np.linalg.lstsq(a, b, rcond=None)[0]
    np.testing.assert_allclose(res.x, expected, rtol=1e-8, atol=1e-10)
    assert res.cost == pytest.approx(0.5 * float(np.sum((a @ expected - b) ** 2)), rel=1e-12)


def test_a_noisy_exponential_fit_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 3.0, 60)
    y = 2.5 * np.exp(-1.3 * t) + 0.4 + 0.01 * rng.standard_normal(t.size)

    def fun(p):
        return p[0] * np.exp(-p[1] * t) + p[2] - y

    def jac(p):
        e = np.exp(-p[1] * t)
        return np.stack([e, -p[0] * t * e, np.ones_like(t)], axis=1)

    ours = levenberg_marquardt(fun, jac, np.array([1.0, 0.5, 0.0]), max_nfev=200)
    ref = least_squares(fun, [1.0, 0.5, 0.0], jac=jac, method="trf", ftol=1e-12, xtol=1e-12, gtol=1e-12)
    assert ours.status > 0
    np.testing.assert_allclose(ours.x, ref.x, rtol=1e-7)
    assert ours.cost == pytest.approx(ref.cost, rel=1e-10)


def test_max_nfev_is_respected_and_reported() -> None:
    res = levenberg_marquardt(_rosenbrock, _rosenbrock_jac, np.array([-1.2, 1.0]), max_nfev=5)
    assert res.status == 0 and res.nfev == 5
    assert res.cost < 0.5 * float(np.sum(_rosenbrock(np.array([-1.2, 1.0])) ** 2))  # it never goes uphill


def test_a_rejected_region_is_stepped_around() -> None:
    """Residuals that jump to a huge constant outside a region (the force plan's unassemblable steps) are rejected,
    not accepted."""
    def fun(x):
        return np.full(2, 1e3) if x[0] > 0.9 else _rosenbrock(x)

    res = levenberg_marquardt(fun, _rosenbrock_jac, np.array([-1.2, 1.0]), max_nfev=300)
    assert res.x[0] <= 0.9 and res.cost < 0.5 * float(np.sum(_rosenbrock(np.array([-1.2, 1.0])) ** 2))
