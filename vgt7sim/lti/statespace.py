"""Discrete-time state spaces: the type every linear model of the loop is written in (:class:`LinearJoint`), and
how to read one off a linear step function (:func:`linear_map`). The lowest module of :mod:`vgt7sim.lti`: the
hardware parts' models (:mod:`vgt7sim.hardware`) and the loop's composition (:mod:`vgt7sim.lti.compose`) both use
it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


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
