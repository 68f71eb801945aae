"""A linear model run in time: a part's response to a sequence of inputs, from the steady state of the first
(:func:`response_in_time`), and a chain of stages run as the plant runs them (:func:`chain_output`: the period
stages at the control rate, the sub-step stages in every sub-step). What the identification takes the actuator's
effect on the force to be (:func:`vgt7sim.calibration.drive_fit.applied_force`)."""

from __future__ import annotations

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.lti.compose import HardwareModel
from vgt7sim.lti.statespace import LinearJoint

__all__ = ["chain_output", "response_in_time", "steady_state"]


def steady_state(sys: LinearJoint) -> np.ndarray:
    """The state (n,) a single-input system settles in under a unit input held: ``(I - A)^-1 B`` (a state that
    does not settle, an integrator's, is refused)."""
    n = sys.states
    if n == 0:
        return np.zeros(0)
    return la.solve(np.eye(n) - sys.A, sys.B[:, 0])


def response_in_time(sys: LinearJoint, u: np.ndarray) -> np.ndarray:
    """The output (N,) of a single-input single-output system for the inputs ``u`` (N,), started in the steady
    state of ``u[0]`` (a run starts as if its first command had been held)."""
    u = np.asarray(u, dtype=float)
    if sys.states == 0:
        return la.matmul(sys.D, u[None, :])[0]
    return la.lsim(sys.A, sys.B, sys.C, sys.D, u, steady_state(sys) * u[0])


def chain_output(hw: HardwareModel, command: np.ndarray, substeps: int) -> np.ndarray:
    """The actuator stages of ``hw`` run on the commands (N, 7) held over each period, as the plant runs them: the
    period stages once a period, then the sub-step stages in each of the ``substeps`` sub-steps; the output (N *
    substeps, 7), sub-step by sub-step."""
    u = np.array(command, dtype=float)
    for stage in hw.period_stages:
        u = np.stack([response_in_time(stage[j], u[:, j]) for j in range(7)], axis=1)
    fine = np.repeat(u, substeps, axis=0)
    for stage in hw.substep_stages:
        fine = np.stack([response_in_time(stage[j], fine[:, j]) for j in range(7)], axis=1)
    return fine
