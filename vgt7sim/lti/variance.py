"""The least variance of one sampled joint under a white acceleration, in closed form (no Riccati equation): the
reference the minimum-variance bound (:mod:`vgt7sim.analysis.bound`) is held to."""

from __future__ import annotations

import math

import numpy as np

from vgt7sim.errors import ParameterError
from vgt7sim.lti.blocks import zoh

__all__ = ["single_joint_bound"]


def single_joint_bound(period: float, delay: int, tau: float, friction: float = 0.0) -> float:
    """The least variance of one joint's position at the samples, per unit variance of a white acceleration redrawn
    every period [m^2 per (m/s^2)^2], whatever the command, in closed form (no Riccati equation).

    The joint ``q'' = f - b q' + d``, ``tau f' = a - f`` (``b``: ``friction`` [1/s]; no lag: ``tau = 0``), the
    command D periods late. Its response to the period's ``d`` is ``eta_i = c A^i g`` (the exact sampled plant),
    and the command first moves q ``D + 1`` periods after it is computed. With no sampling zero outside the unit
    circle the least variance is the first ``D + 1`` terms, ``sum eta_i^2`` (the minimum-variance controller). A lag
    brings a zero ``z_1`` outside (about -2.5): the stable loop cannot cancel it, and the least variance is that of
    ``phi^-1 H`` over the terms a command cannot reach, ``phi`` the all-pass ``(z^-1 - a) / (1 - a z^-1)``, ``a = 1 /
    z_1``: with ``phi^-1 = -a + (1 - a^2) sum_p a^(p-1) z^p``, ``x_m = sum_p c_p eta_(m+p)`` and the variance is
    ``sum_(m <= D) x_m^2``. :func:`vgt7sim.analysis.bound.dual_bound` with no force limit computes the same number
    from the Riccati equation (held to it to 1e-6 in the tests)."""
    lag = tau > 0
    n = 3 if lag else 2
    ac, bc = np.zeros((n, n)), np.zeros((n, 2))
    ac[0, 1], ac[1, 1] = 1.0, -friction
    bc[1, 1] = 1.0  # d
    if lag:
        ac[1, 2], ac[2, 2], bc[2, 0] = 1.0, -1.0 / tau, 1.0 / tau
    else:
        bc[1, 0] = 1.0
    a, bg = zoh(ac, bc, period)
    b, g = bg[:, 0], bg[:, 1]
    c = np.eye(n)[0]
    # the zeros of c (zI - A)^-1 b: det(zI - A + b c) - det(zI - A)
    num = np.poly(a - np.outer(b, c)) - np.poly(a)
    num = num[np.argmax(np.abs(num) > 1e-12 * np.abs(num).max()):]
    outside = [z for z in np.roots(num) if abs(z) > 1.0 + 1e-9]
    if any(abs(z.imag) > 1e-9 for z in outside):
        raise ParameterError("single_joint_bound: a complex sampling zero outside the unit circle is not handled")
    series = np.array([1.0])
    for z in outside:
        al = 1.0 / float(z.real)
        k = max(8, int(math.ceil(40.0 / -math.log(abs(al)))))
        phi_inv = np.concatenate([[-al], (1.0 - al * al) * al ** np.arange(k)])
        series = np.convolve(series, phi_inv)
    length = len(series)
    eta, x = [], g.copy()
    for _ in range(length + delay + 2):
        eta.append(float(c @ x))
        x = a @ x
    eta = np.array(eta)
    total = 0.0
    for m in range(-(length - 1), delay + 1):
        p = np.arange(max(0, -m), length)
        total += float(series[p] @ eta[m + p]) ** 2
    return total
