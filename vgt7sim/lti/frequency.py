"""Frequency response and stability margins of a discrete single-input single-output system."""

from __future__ import annotations

import math

import numpy as np

import vgt7sim.libm as libm
import vgt7sim.linalg as la
from vgt7sim.lti.statespace import LinearJoint

__all__ = ["CONVENTION_MS", "convention_margins", "margins", "peak_sensitivity", "response"]

#: The motion-control convention for a loop's robustness: a peak sensitivity of at most 2 (Astrom and Murray,
#: Feedback Systems, 2nd ed., 10.3), which guarantees a gain margin of 2 (6.0 dB) and a phase margin of 29 deg.
CONVENTION_MS = 2.0


def convention_margins(ms: float = CONVENTION_MS) -> tuple[float, float]:
    """The gain [dB] and phase [deg] margins a peak sensitivity ``ms`` guarantees: ``ms / (ms - 1)`` and
    ``2 asin(1 / (2 ms))``."""
    return 20.0 * math.log10(ms / (ms - 1.0)), math.degrees(2.0 * math.asin(1.0 / (2.0 * ms)))


def response(sys: LinearJoint, z: np.ndarray) -> np.ndarray:
    """The frequency response of a single-input single-output system at the points ``z``: ``C (zI - A)^-1 B + D``
    (one batched complex solve, as the real system ``[[Re, -Im], [Im, Re]]`` of :func:`vgt7sim.linalg.solve`)."""
    z = np.asarray(z, dtype=complex)
    n = sys.states
    eye = np.eye(n)
    a = np.empty((len(z), 2 * n, 2 * n))
    a[:, :n, :n] = a[:, n:, n:] = z.real[:, None, None] * eye - sys.A
    a[:, :n, n:] = -z.imag[:, None, None] * eye
    a[:, n:, :n] = z.imag[:, None, None] * eye
    rhs = np.zeros((len(z), 2 * n))
    rhs[:, :n] = sys.B[:, 0]
    x = la.solve(a, rhs[..., None])[..., 0]
    c = sys.C[0]
    return (la.matmul(x[:, :n], c) + 1j * la.matmul(x[:, n:], c)) + sys.D[0, 0]


def margins(open_loop: LinearJoint, period: float, points: int = 4000) -> tuple[float, float, float]:
    """Gain margin [dB], phase margin [deg] and gain crossover [Hz] of ``L = -G`` (``G``: the open loop, whose
    output closes onto its input), on a log grid from 0.01 Hz to half the control rate."""
    nyq = 0.5 / period
    f = np.geomspace(1e-2, nyq * (1 - 1e-9), points)
    big_l = -response(open_loop, np.exp(2j * np.pi * f * period))
    mag = np.abs(big_l)
    phase = np.unwrap(np.angle(big_l))
    gm, pm, fc = math.inf, math.inf, math.nan
    above = mag > 1.0
    for i in np.flatnonzero(above[:-1] != above[1:]):  # gain crossovers
        t = (0.0 - libm.log(mag[i])) / (libm.log(mag[i + 1]) - libm.log(mag[i]))
        ph = phase[i] + t * (phase[i + 1] - phase[i])
        margin = ((math.degrees(ph) + 360.0) % 360.0) - 180.0  # 180 deg + the phase, wrapped to (-180, 180]
        if abs(margin) < abs(pm) or math.isinf(pm):
            pm, fc = margin, float(f[i] + t * (f[i + 1] - f[i]))
    wrapped = (phase + np.pi) / (2 * np.pi)  # integer crossings: phase = -180 deg (mod 360)
    cross = np.floor(wrapped)
    for i in np.flatnonzero(cross[:-1] != cross[1:]):  # phase crossovers
        t = (cross[i + 1] if cross[i + 1] > cross[i] else cross[i]) - wrapped[i]
        t = t / (wrapped[i + 1] - wrapped[i])
        m = mag[i] * (mag[i + 1] / mag[i]) ** t
        if m < 1.0:  # how far the gain may grow (a crossover above 1: how far it may shrink, not reported)
            gm = min(gm, -20.0 * math.log10(m))
    return gm, pm, fc


def peak_sensitivity(open_loop: LinearJoint, period: float, points: int = 4000) -> float:
    """The peak of the sensitivity ``|1 / (1 + L)|`` over the same grid as :func:`margins` (``L = -G``): the inverse
    of the least distance of the Nyquist curve from -1 (inf where it passes through it)."""
    nyq = 0.5 / period
    f = np.geomspace(1e-2, nyq * (1 - 1e-9), points)
    big_l = -response(open_loop, np.exp(2j * np.pi * f * period))
    distance = float(np.abs(1.0 + big_l).min())
    return math.inf if distance == 0.0 else 1.0 / distance
