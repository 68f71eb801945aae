"""Pole placement for one input: the pole pattern dob-hw's observers are designed to (:func:`continuous_poles`) and
Ackermann's formula (:func:`place_siso`), in linear algebra whose order of operations is ours."""

from __future__ import annotations

import numpy as np

import vgt7sim.linalg as la

__all__ = ["continuous_poles", "place_siso"]


def continuous_poles(natural_frequency_hz: float, n: int, *, damping: float = 0.8,
                     extra_hz: float | None = None) -> np.ndarray:
    """A pattern of ``n`` distinct continuous poles [rad/s] at about ``natural_frequency_hz``: a pair of damping
    ``damping``, then real poles (the first at ``extra_hz`` if given), each 15 % faster than the last."""
    w = 2.0 * np.pi * natural_frequency_hz
    poles = [complex(-damping * w, w * np.sqrt(1 - damping**2)), complex(-damping * w, -w * np.sqrt(1 - damping**2))]
    speed = 2.0 * np.pi * extra_hz if extra_hz is not None else 1.3 * w
    while len(poles) < n:
        poles.append(complex(-speed, 0.0))
        speed *= 1.15
    return np.array(poles[:n])


def place_siso(a: np.ndarray, b: np.ndarray, poles) -> np.ndarray:
    """The state feedback ``K`` (n,) that puts the eigenvalues of ``a - b K`` at ``poles`` (n, complex ones in
    conjugate pairs), for one input ``b`` (n, 1): Ackermann's formula ``K = e_n^T W^-1 p(a)``, ``W`` the
    controllability matrix and ``p`` the polynomial with those roots (unique for one input, so scipy's
    ``place_poles`` gives the same ``K`` to rounding; this one sums in an order that is the same on every CPU).

    Raises:
        np.linalg.LinAlgError: ``(a, b)`` is not controllable.
    """
    n = a.shape[0]
    coef = [1.0 + 0j]
    for p in poles:  # the monic polynomial's coefficients, highest power first
        coef = [c - p * prev for c, prev in zip([*coef, 0j], [0j, *coef], strict=True)]
    if np.abs(np.imag(coef)).max() > 1e-9 * np.abs(coef).max():
        raise ValueError(f"place_siso: the poles {poles!r} are not closed under conjugation")
    ctrb = np.empty((n, n))
    col = np.asarray(b, dtype=float)[:, 0]
    for i in range(n):
        ctrb[:, i] = col
        col = la.matmul(a, col)
    p_of_a = np.zeros((n, n))
    for c in coef:  # Horner: p(a) = ((a + c1) a + c2) a ...
        p_of_a = la.matmul(p_of_a, a) + float(np.real(c)) * np.eye(n)
    last = la.solve(ctrb.T, np.eye(n)[-1])  # e_n^T W^-1 as a column
    return la.matmul(last, p_of_a)
