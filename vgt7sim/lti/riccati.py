"""The discrete algebraic Riccati equation (:func:`dare`: the doubling algorithm in our own linear algebra, scipy's
Schur method where it fails) and the steady-state Kalman filter of the coupled plant (:func:`filter_covariance`)."""

from __future__ import annotations

import math

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.lti.coupled import Sampled

__all__ = ["dare", "filter_covariance"]


def dare(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray | None = None,
         tol: float = 1e-8, *, method: str = "doubling") -> np.ndarray:
    """The stabilising solution ``X`` of the discrete algebraic Riccati equation ``X = A^T X A - (A^T X B + S)
    (R + B^T X B)^-1 (B^T X A + S^T) + Q``, by one of two solvers, the other where the first does not solve it
    (each result checked by the equation's residual and the closed loop's stability):

    - ``"doubling"``: the structure-preserving doubling algorithm (:func:`_doubling`) in linear algebra whose order
      of operations is ours (:mod:`vgt7sim.linalg`): the same bits on every CPU, so a controller designed with it
      runs the same everywhere (dob-hw's observer, where it is also the more accurate: a residual near 1e-16 where
      scipy's is near 1e-13);
    - ``"schur"``: scipy's generalised Schur vectors (LAPACK: its last bits, and whether its reordering succeeds at
      all, depend on the CPU), for equations near the edge of detectability that the doubling's stopping rule ends
      too early on (the bound's, whose tip weight leaves joints held by 1e-12 of it).

    Raises:
        np.linalg.LinAlgError: neither solves it to ``tol`` (relative to ``|X| + |Q|``).
        ValueError: an unknown method.
    """
    from scipy.linalg import solve_discrete_are  # imported here: the package's import stays numpy's alone

    solvers = {"doubling": lambda: _doubling(a, b, q, r, s), "schur": lambda: solve_discrete_are(a, b, q, r, s=s)}
    if method not in solvers:
        raise ValueError(f"dare: unknown method {method!r}; valid: {', '.join(solvers)}")
    residual = math.inf
    for name in (method, *(m for m in solvers if m != method)):
        try:
            x = solvers[name]()
        except (ValueError, np.linalg.LinAlgError):
            continue
        residual = min(residual, _residual(a, b, q, r, s, x))
        if _residual(a, b, q, r, s, x) <= tol and _stabilising(a, b, r, s, x):
            return x
    if not math.isfinite(residual):
        raise np.linalg.LinAlgError("the Riccati equation has no stabilising solution: the doubling diverges")
    raise np.linalg.LinAlgError(f"the Riccati equation is not solved: residual {residual:.3g} of its solution")


def _stabilising(a, b, r, s, x) -> bool:
    """Whether ``x`` is the stabilising solution: ``A - B K`` inside the unit circle, ``K = (R + B^T X B)^-1
    (B^T X A + S^T)`` (a DARE whose (A, Q) is not detectable has other solutions, with as small a residual). The
    eigenvalues come from LAPACK: this yes or no depends on the CPU only for an eigenvalue within rounding of the
    circle."""
    bx = la.matmul(b.T, x)
    cross = la.matmul(bx, a) if s is None else la.matmul(bx, a) + s.T
    closed = a - la.matmul(b, la.solve(r + la.matmul(bx, b), cross))
    return bool(np.max(np.abs(np.linalg.eigvals(closed))) < 1.0)


def _residual(a, b, q, r, s, x) -> float:
    """The Riccati equation's residual at ``x``, relative to ``|X| + |Q|`` (inf for a non-finite ``x``)."""
    if not np.isfinite(x).all():
        return math.inf
    bx = la.matmul(b.T, x)
    cross = la.matmul(bx, a) if s is None else la.matmul(bx, a) + s.T
    res = la.matmul(la.matmul(a.T, x), a) - x - la.matmul(cross.T, la.solve(r + la.matmul(bx, b), cross)) + q
    scale = la.norm(x) + la.norm(q)
    return la.norm(res) / scale if np.isfinite(res).all() else math.inf


def _doubling(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray | None,
              steps: int = 200) -> np.ndarray:
    """The structure-preserving doubling algorithm for :func:`dare` (quadratic convergence: ``H_k`` is the Riccati
    recursion after ``2^k`` steps): ``A+ = A W^-1 A``, ``G+ = G + A W^-1 G A^T``, ``H+ = H + A^T H W^-1 A``,
    ``W = I + G H``, from ``A``, ``G = B R^-1 B^T`` and ``H = Q`` (a cross term ``S`` folded into ``A`` and ``Q``)."""
    a, b, q, r = (np.asarray(m, dtype=float) for m in (a, b, q, r))
    if s is not None:
        rs = la.solve(r, np.asarray(s, dtype=float).T)
        a, q = a - la.matmul(b, rs), q - la.matmul(s, rs)
    eye = np.eye(a.shape[0])
    g = la.matmul(b, la.solve(r, b.T))
    g, h = 0.5 * (g + g.T), 0.5 * (q + q.T)
    for _ in range(steps):
        if not np.abs(h).max() <= 1e150:  # diverging: no stabilising solution (:func:`dare` says so)
            return np.full_like(h, np.inf)
        w = eye + la.matmul(g, h)
        try:
            wa, wg = la.solve(w, a), la.solve(w, g)
        except np.linalg.LinAlgError:
            return np.full_like(h, np.inf)
        new = h + la.matmul(la.matmul(a.T, h), wa)
        g, a = g + la.matmul(la.matmul(a, wg), a.T), la.matmul(a, wa)
        new, g = 0.5 * (new + new.T), 0.5 * (g + g.T)
        done = la.norm(new - h) <= 1e-15 * la.norm(new)
        h = new
        if done:
            break
    return h


def filter_covariance(sys: Sampled, w: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The steady-state Kalman filter (current form) of the measured joints, ``v`` their noise's covariance in the
    scaled units (:class:`Sampled`): ``(Sigma_f, L, Omega)``, the filtered error's covariance, the gain and the
    innovation's covariance (all zero with exact joints: then the state is known, d being recovered from each new
    q). The joints the force does not reach (the twist, the legs' self-motion) get 1e-6 of its mean variance, and
    every state 1e-9 (the equation is ill conditioned without: it raises the bound by about as much)."""
    n = sys.A.shape[0]
    if not np.any(v):
        return np.zeros((n, n)), np.zeros((n, 7)), np.zeros((7, 7))
    w = w + 1e-6 * np.mean(np.diag(w)) * np.eye(7)
    proc = sys.G @ w @ sys.G.T
    s = dare(sys.A.T, sys.C.T, proc + 1e-9 * np.trace(proc) * np.eye(n), v, method="schur")
    omega = sys.C @ s @ sys.C.T + v
    gain = s @ sys.C.T @ np.linalg.inv(omega)
    return s - gain @ sys.C @ s, gain, omega
