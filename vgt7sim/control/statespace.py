"""Discrete-time state spaces: the type every linear model of the loop is written in, and how to read one off a
linear step function. The lowest of the control side's linear modules: the hardware parts' descriptions
(:mod:`vgt7sim.control.hardware_info`) and the loop's composition (:mod:`vgt7sim.control.linear`) both use it."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import vgt7sim.linalg as la


@dataclass(frozen=True)
class LinearJoint:
    """A discrete-time state space ``x_k+1 = A x_k + B y_k``, ``u_k = C x_k + D y_k`` (one joint).

    For a controller the input ``y`` is the measured ``[q, q-dot]`` of the joint and the output ``u`` its
    commanded acceleration, the desired motion set to zero (the loop's stability does not depend on it).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def states(self) -> int:
        return self.A.shape[0]


def linear_map(step: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]], n_state: int, n_in: int,
               ) -> LinearJoint:
    """The state space of a linear ``step(x, y) -> (x_next, u)``, read off its response to unit vectors."""
    cols_x = [step(e, np.zeros(n_in)) for e in np.eye(n_state)] if n_state else []
    cols_y = [step(np.zeros(n_state), e) for e in np.eye(n_in)]
    n_out = np.atleast_1d(cols_y[0][1]).size
    A = np.array([c[0] for c in cols_x]).T.reshape(n_state, n_state)
    C = np.array([np.atleast_1d(c[1]) for c in cols_x]).T.reshape(n_out, n_state)
    B = np.array([c[0] for c in cols_y]).T.reshape(n_state, n_in)
    D = np.array([np.atleast_1d(c[1]) for c in cols_y]).T.reshape(n_out, n_in)
    return LinearJoint(A, B, C, D)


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
