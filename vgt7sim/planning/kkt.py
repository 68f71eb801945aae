"""The algebra of eq 12's optimality conditions, shared by the one-point IK and the planner.

Eq 12: minimise ``Phi(q) = 1/n sum_i ((q_i - q_i*) / (q_iM - q_im))^2`` subject to ``P(q) = r`` and the joint
limits, with q_i* the mid-range values (n = 7). KKT conditions: ``grad Phi + J^T lam + mu_up - mu_lo = 0``,
``P(q) = r``, ``mu >= 0`` on the active bounds. Everything is batched over leading dimensions.
"""

from __future__ import annotations

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.params import Params

#: Convergence tolerance on the tip residual [m].
TIP_TOL = 1e-13
#: Convergence tolerance on the stationarity residual of the KKT conditions.
KKT_TOL = 1e-12


def joint_limit_cost(q, params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phi(q) of eq 12 with its gradient and (constant, diagonal) Hessian.

    Args:
        q: actuated coordinates, shape (..., 7) [m, rad].

    Returns:
        ``(phi, grad, hess_diag)`` of shapes (...,), (..., 7), (7,).
    """
    q = np.asarray(q, dtype=float)
    lo, hi = params.lower, params.upper
    rng = hi - lo
    mid = 0.5 * (lo + hi)
    n = q.shape[-1]
    x = (q - mid) / rng
    return np.sum(x * x, axis=-1) / n, 2.0 * x / (n * rng), 2.0 / (n * rng * rng)


def kkt_matrix(w_diag: np.ndarray, hess: np.ndarray, lam: np.ndarray, jac: np.ndarray,
                active: np.ndarray) -> np.ndarray:
    """KKT matrix [[W, J^T], [J, 0]] (..., 7 + m, 7 + m), with active joints frozen (identity rows).

    Args:
        w_diag: Hessian of Phi (7,).
        hess: Hessian of the m task constraints (..., m, 7, 7) (m = 3: the tip; 5: tip and tool axis).
        lam: multipliers (..., m).
        jac: task Jacobian (..., m, 7).
        active: joints held at a limit (..., 7) bool.
    """
    shape = jac.shape[:-2]
    m = jac.shape[-2]
    w = np.einsum("...k,...kij->...ij", lam, hess) + np.diag(w_diag)
    free = ~active
    w = w * free[..., :, None] * free[..., None, :]
    w = w + np.einsum("...i,ij->...ij", active.astype(float), np.eye(7))
    jf = jac * free[..., None, :]
    k = np.zeros(shape + (7 + m, 7 + m))
    k[..., :7, :7] = w
    k[..., :7, 7:] = np.swapaxes(jf, -1, -2)
    k[..., 7:, :7] = jf
    return k


def least_squares_multipliers(jac: np.ndarray, grad: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Multipliers lam (..., m) minimising |grad + J^T lam| over the free joints (a Newton start)."""
    jf = jac * free[..., None, :]
    gf = grad * free
    a = la.matmul(jf, np.swapaxes(jf, -1, -2))
    return -la.solve(a, la.matmul(jf, gf[..., None]))[..., 0]


def stationarity(grad: np.ndarray, jac: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Stationarity residual grad Phi + J^T lam, shape (..., 7)."""
    return grad + np.einsum("...kj,...k->...j", jac, lam)
