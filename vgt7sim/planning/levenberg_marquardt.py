"""Nonlinear least squares by Levenberg-Marquardt, with linear algebra whose order of operations is ours
(:mod:`vgt7sim.linalg`): the force-optimal plan comes out the same, bit for bit, on every CPU.

``scipy.optimize.least_squares`` solves its trust-region steps with LAPACK's SVD, whose last bits depend on the BLAS
kernel the CPU selects; over tens of steps that moves the optimum by the optimiser's tolerance, not by a rounding.
This is the classical method instead: the step ``(J^T J + mu I) h = -J^T f`` (a spherical trust region, as
scipy's with ``x_scale=1``), the damping ``mu`` adapted by the gain ratio (Nielsen's rule: Madsen, Nielsen and
Tingleff, *Methods for non-linear least squares problems*, 2004, sec. 3.2). On the force-optimal plan's objective
it reaches scipy's optimum (``tests/planning/test_levenberg_marquardt.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import vgt7sim.linalg as la


@dataclass(frozen=True)
class LeastSquaresResult:
    """What :func:`levenberg_marquardt` found: the point ``x``, its ``cost`` (half the sum of squared residuals),
    the residual evaluations ``nfev``, and ``status``: 1 the gradient below ``gtol``, 2 the step below ``xtol``,
    3 the cost's decrease below ``ftol``, 0 ``max_nfev`` reached."""

    x: np.ndarray
    cost: float
    nfev: int
    status: int


def levenberg_marquardt(fun: Callable[[np.ndarray], np.ndarray], jac: Callable[[np.ndarray], np.ndarray],
                        x0: np.ndarray, *, max_nfev: int = 100, ftol: float = 1e-10, xtol: float = 1e-10,
                        gtol: float = 1e-10, damping: float = 1e-3) -> LeastSquaresResult:
    """Minimise ``0.5 |fun(x)|^2`` from ``x0``.

    Args:
        fun: the residuals (m,) at x (n,).
        jac: their Jacobian (m, n) at x.
        max_nfev: the most residual evaluations (the start's included).
        ftol, xtol, gtol: stop when an accepted step lowers the cost by less than ``ftol`` of it, when a step is
            shorter than ``xtol (xtol + |x|)``, or when the gradient's largest entry is below ``gtol`` times the
            cost's scale (``1 + cost``).
        damping: the first ``mu``, relative to the largest diagonal entry of ``J^T J``.
    """
    x = np.array(x0, dtype=float)
    f = np.asarray(fun(x), dtype=float)
    cost, nfev = 0.5 * la.dot(f, f), 1
    jt_j, grad = _normal(jac(x), f)
    mu, nu = damping * max(float(np.max(np.diag(jt_j))), 1e-300), 2.0
    while True:
        if float(np.max(np.abs(grad))) <= gtol * (1.0 + cost):
            return LeastSquaresResult(x, cost, nfev, 1)
        if nfev >= max_nfev:
            return LeastSquaresResult(x, cost, nfev, 0)
        try:
            h = la.solve(jt_j + mu * np.eye(len(x)), -grad)
        except np.linalg.LinAlgError:
            mu, nu = mu * nu, 2.0 * nu
            continue
        if la.norm(h) <= xtol * (xtol + la.norm(x)):
            return LeastSquaresResult(x, cost, nfev, 2)
        x_new = x + h
        f_new = np.asarray(fun(x_new), dtype=float)
        nfev += 1
        cost_new = 0.5 * la.dot(f_new, f_new)
        predicted = 0.5 * la.dot(h, mu * h - grad)
        ratio = (cost - cost_new) / predicted if predicted > 0 else -1.0
        if ratio > 0 and np.isfinite(cost_new):
            decrease = cost - cost_new
            x, f, cost = x_new, f_new, cost_new
            if decrease <= ftol * cost:
                return LeastSquaresResult(x, cost, nfev, 3)
            jt_j, grad = _normal(jac(x), f)
            mu, nu = mu * max(1.0 / 3.0, 1.0 - (2.0 * ratio - 1.0) ** 3), 2.0
        else:
            mu, nu = mu * nu, 2.0 * nu


def _normal(j: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(J^T J, J^T f)``."""
    j = np.asarray(j, dtype=float)
    jt = np.ascontiguousarray(j.T)
    return la.matmul(jt, j), la.matmul(jt, f)
