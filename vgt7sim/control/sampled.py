"""The seven joints' sampled linear plant, coupled: what the minimum-variance bound (:mod:`vgt7sim.analysis.bound`)
is computed on, and the coupled LQG of ``experiments/lqg_attempts.py`` designed on.

Each joint ``q'' = f - M^-1 C_f q' + d`` (acceleration units), the drive's force ``f`` behind the command through
its first-order lag (none where the lag is 0), the command D whole periods late (its queue part of the state), the
disturbance ``d`` an acceleration held over the period; sampled exactly under the zero-order hold of one period
(``expm`` of the augmented matrix). The states are scaled (q in units of T^2, v of T) so that the Riccati
equations stay well conditioned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, solve_discrete_are

import vgt7sim.linalg as la

__all__ = ["Sampled", "continuous_plant", "dare", "filter_covariance", "sampled_plant"]


@dataclass(frozen=True)
class Sampled:
    """The sampled linear plant at one instant, in scaled units (q in T^2, v in T: the Riccati equations stay well
    conditioned): ``x+ = A x + B a + G d``, measured ``C x`` (the joints in T^2), tip error ``Cz x`` [m]; ``mass``
    the plant's M there."""

    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    C: np.ndarray
    Cz: np.ndarray
    mass: np.ndarray
    delay: int = 0


def sampled_plant(mass: np.ndarray, jac: np.ndarray, friction: np.ndarray, lag: np.ndarray, period: float,
                  delay: int, substeps: int | None = None) -> Sampled:
    """The plant of the module docstring at one instant: M (7, 7), the tip's J (3, 7), ``C_f`` (7, 7) [N s/m],
    the lag time constants (7,) [s] (0: none), the control period [s] and the delay [periods]. ``substeps``: the
    period integrated as MuJoCo integrates it instead (:func:`_euler`); None: exactly."""
    lag = np.asarray(lag, dtype=float)
    lagged = np.flatnonzero(lag > 0)
    n = 14 + len(lagged)
    if substeps is None:
        ac, bc = continuous_plant(mass, friction, lag)
        big = np.zeros((n + 14, n + 14))
        big[:n, :n], big[:n, n:] = ac, bc
        e = expm(big * period)
        a, b, g = e[:n, :n], e[:n, n:n + 7], e[:n, n + 7:]
    else:
        a, b, g = _euler(np.linalg.solve(mass, friction), lag, lagged, period, substeps)
    size = n + 7 * delay
    aa, ba, ga = np.zeros((size, size)), np.zeros((size, 7)), np.zeros((size, 7))
    aa[:n, :n], ga[:n] = a, g
    if delay == 0:
        ba[:n] = b
    else:
        aa[:n, n:n + 7] = b  # the oldest command on its way acts now
        for i in range(delay - 1):
            aa[n + 7 * i:n + 7 * i + 7, n + 7 * i + 7:n + 7 * i + 14] = np.eye(7)
        ba[size - 7:] = np.eye(7)
    scale = np.ones(size)
    scale[:7], scale[7:14] = period**2, period
    c = np.zeros((7, size))
    c[:, :7] = np.eye(7)
    cz = np.zeros((3, size))
    cz[:, :7] = jac
    s, si = np.diag(scale), np.diag(1.0 / scale)
    return Sampled(si @ aa @ s, si @ ba, si @ ga, c @ s / period**2, cz @ s, mass, delay)


def continuous_plant(mass: np.ndarray, friction: np.ndarray, lag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Ac, Bc)`` of the continuous plant on ``[q, v, f]`` (``f``: the lagged joints' forces only), inputs the
    command and the disturbance (7 + 7), as :func:`sampled_plant` samples it."""
    lag = np.asarray(lag, dtype=float)
    lagged = np.flatnonzero(lag > 0)
    n = 14 + len(lagged)
    ac, bc = np.zeros((n, n)), np.zeros((n, 14))
    ac[:7, 7:14] = np.eye(7)
    ac[7:14, 7:14] = -np.linalg.solve(mass, friction)
    bc[7:14, 7:14] = np.eye(7)
    for i, j in enumerate(lagged):
        ac[7 + j, 14 + i] = 1.0
        ac[14 + i, 14 + i] = -1.0 / lag[j]
        bc[14 + i, j] = 1.0 / lag[j]
    for j in np.flatnonzero(lag <= 0):
        bc[7 + j, j] = 1.0
    return ac, bc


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


def _euler(fric: np.ndarray, lag: np.ndarray, lagged: np.ndarray, period: float, substeps: int):
    """One period of ``substeps`` semi-implicit Euler steps, as the plant runs: in each, the force is the lag's at
    the sub-step's start (MuJoCo's ``filterexact``), ``v+ = (I + h F)^-1 (v + h (f + d))`` (the friction
    ``F = M^-1 C_f`` implicit), ``q+ = q + h v+``, then the lag ``f+ = r f + (1 - r) a``. Returns ``(A, B, G)`` on
    ``[q, v, f]``."""
    h = period / substeps
    nl = len(lagged)
    n = 14 + nl
    imp = np.linalg.inv(np.eye(7) + h * fric)
    sel = np.zeros((7, nl))
    sel[lagged, np.arange(nl)] = 1.0
    direct = np.diag((lag <= 0).astype(float))
    r = np.exp(-h / lag[lagged]) if nl else np.zeros(0)
    phi, ga, gd = np.zeros((n, n)), np.zeros((n, 7)), np.zeros((n, 7))
    phi[7:14, 7:14] = imp
    phi[7:14, 14:] = h * imp @ sel
    ga[7:14] = h * imp @ direct
    gd[7:14] = h * imp
    phi[:7, :7] = np.eye(7)
    phi[:7] += h * phi[7:14]
    ga[:7], gd[:7] = h * ga[7:14], h * gd[7:14]
    phi[14:, 14:] = np.diag(r)
    ga[14:, lagged] = np.diag(1.0 - r)
    a, b, g = np.eye(n), np.zeros((n, 7)), np.zeros((n, 7))
    for _ in range(substeps):
        a, b, g = phi @ a, phi @ b + ga, phi @ g + gd
    return a, b, g

