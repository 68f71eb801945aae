"""The blocks a loop is built from, each formula once: the zero-order hold of a continuous system (:func:`zoh`), a
static gain, a first-order lag per plant sub-step as MuJoCo's ``filterexact`` steps it (:func:`lag_step`), a delay
of whole periods (:func:`delay_line`), one joint under computed-force control (:func:`joint_plant`), and the
conversions between a lag's bandwidth and its time constant."""

from __future__ import annotations

import math

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.lti.statespace import LinearJoint

__all__ = ["delay_line", "difference_blend", "joint_plant", "lag_bandwidth_hz", "lag_retention", "lag_step",
           "lag_time_constant", "static", "zoh"]


def zoh(a: np.ndarray, b: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact discretisation of ``x' = a x + b u`` with ``u`` held over ``period``."""
    n, m = a.shape[0], b.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    e = la.expm(big * period)
    return e[:n, :n], e[:n, n:]


def static(gain: float, n_in: int = 1) -> LinearJoint:
    """A system without states: ``u = gain y`` (``n_in`` inputs and outputs)."""
    return LinearJoint(np.zeros((0, 0)), np.zeros((0, n_in)), np.zeros((n_in, 0)), gain * np.eye(n_in))


def lag_time_constant(bandwidth_hz: float) -> float:
    """The time constant [s] of a first-order lag of bandwidth ``bandwidth_hz`` [Hz], ``1 / (2 pi f)`` (inf: 0, no
    lag)."""
    return 0.0 if math.isinf(bandwidth_hz) else 1.0 / (2.0 * math.pi * bandwidth_hz)


def lag_bandwidth_hz(time_constant: float) -> float:
    """The bandwidth [Hz] of a first-order lag of time constant ``time_constant`` [s] (0: inf, no lag)."""
    return math.inf if time_constant == 0 else 1.0 / (2.0 * math.pi * time_constant)


def difference_blend(cutoff_hz: float, period: float) -> float:
    """``beta`` of a filtered difference: the exact discretisation of a first-order low pass at ``period``."""
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * period)


def joint_plant(tau: float, period: float, *, disturbance: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One joint under computed-force control, discretised at the control period.

    States ``[q, v]`` (``tau = 0``) or ``[q, v, f]`` (a drive lag of time constant ``tau`` [s]), plus a constant
    disturbance acceleration ``d`` last if ``disturbance``; the input is the commanded acceleration held over the
    period. Returns ``(A, B)`` with ``B`` of shape (n, 1).
    """
    lag = tau > 0
    n = (3 if lag else 2) + (1 if disturbance else 0)
    a = np.zeros((n, n))
    b = np.zeros((n, 1))
    a[0, 1] = 1.0
    if lag:
        a[1, 2] = 1.0
        a[2, 2] = -1.0 / tau
        b[2, 0] = 1.0 / tau
    else:
        b[1, 0] = 1.0
    if disturbance:
        a[1, n - 1] = 1.0
    return zoh(a, b, period)


def lag_retention(h: float, tau: float) -> float:
    """What a first-order lag of time constant ``tau`` [s] keeps of its state over a step ``h`` [s]: ``exp(-h /
    tau)`` (MuJoCo's ``filterexact``)."""
    return math.exp(-h / tau)


def lag_step(tau: float, h: float) -> LinearJoint:
    """A first-order lag of time constant ``tau`` [s] over one plant sub-step ``h`` [s]: ``f+ = r f + (1 - r) a``,
    ``r`` its :func:`lag_retention`, the output the force at the sub-step's start (MuJoCo's ``filterexact``); the
    identity where ``tau`` is 0 (no lag)."""
    if tau > 0:
        r = lag_retention(h, tau)
        return LinearJoint(np.array([[r]]), np.array([[1.0 - r]]), np.ones((1, 1)), np.zeros((1, 1)))
    return static(1.0)


def delay_line(periods: int) -> LinearJoint:
    """A delay of ``periods`` whole steps, a shift register of that many states: the output is the input of
    ``periods`` steps before (the oldest state; the newest input enters the last)."""
    a, b, c = np.eye(periods, k=1), np.zeros((periods, 1)), np.zeros((1, periods))
    b[-1, 0], c[0, 0] = 1.0, 1.0
    return LinearJoint(a, b, c, np.zeros((1, 1)))

