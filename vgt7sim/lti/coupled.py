"""The seven joints' sampled linear plant, coupled: what the minimum-variance bound (:mod:`vgt7sim.analysis.bound`)
is computed on, and the coupled LQG of ``experiments/lqg_attempts.py`` designed on.

Each joint ``q'' = f - M^-1 C_f q' + d`` (acceleration units), the command passing the hardware's actuator stages
(their linear models, :func:`~vgt7sim.lti.compose.open_plant`: a delay's queue, a drive's lag in every sub-step,
a user's stage), the disturbance ``d`` an acceleration held over the period; the period integrated as MuJoCo
integrates it (:func:`composed_plant`), or the joints and a first-order lag sampled exactly under the zero-order
hold (:func:`sampled_plant` without sub-steps). The states are scaled (q in units of T^2, v of T) so that the
Riccati equations stay well conditioned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.lti.blocks import delay_line, lag_step, zoh
from vgt7sim.lti.compose import HardwareModel, open_plant

__all__ = ["Sampled", "composed_plant", "continuous_plant", "sampled_plant"]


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
    """The plant of the module docstring at one instant, behind a first-order lag and a delay: M (7, 7), the tip's
    J (3, 7), ``C_f`` (7, 7) [N s/m], the lag time constants (7,) [s] (0: none), the control period [s] and the
    delay [periods]. ``substeps``: the period integrated as MuJoCo integrates it, the lag in each sub-step
    (:func:`composed_plant` with the lag's and the delay's blocks); None: the joints and the lag exactly (ZOH)."""
    lag = np.asarray(lag, dtype=float)
    queue = ((delay_line(delay),) * 7,) if delay else ()
    if substeps is None:
        hw = HardwareModel(None, queue, ())
        ac, bc = continuous_plant(mass, friction, lag)
        a, bg = zoh(ac, bc, period)
        return composed_plant(mass, jac, friction, hw, period, None, delay, plant=(a, bg[:, :7], bg[:, 7:]))
    hw = HardwareModel(None, queue, (tuple(lag_step(float(t), period / substeps) for t in lag),))
    return composed_plant(mass, jac, friction, hw, period, substeps, delay)


def composed_plant(mass: np.ndarray, jac: np.ndarray, friction: np.ndarray, hw: HardwareModel, period: float,
                   substeps: int | None, delay: int = 0, *, plant=None) -> Sampled:
    """The plant at one instant behind the actuator stages of ``hw`` (the parts' linear models,
    :func:`~vgt7sim.lti.compose.hardware_model`), in ``substeps`` plant sub-steps per period
    (:func:`~vgt7sim.lti.compose.open_plant`), scaled. ``delay``: the whole periods between a command and its first
    effect (the bound's unreachable terms); ``plant``: a discrete plant at the control rate instead of the
    sub-steps."""
    a, b, g = open_plant(hw, period, substeps, la.solve(mass, friction), plant=plant)
    size = a.shape[0]
    scale = np.ones(size)
    scale[:7], scale[7:14] = period**2, period
    c = np.zeros((7, size))
    c[:, :7] = np.eye(7)
    cz = np.zeros((3, size))
    cz[:, :7] = jac
    s, si = np.diag(scale), np.diag(1.0 / scale)
    return Sampled(la.matmul(la.matmul(si, a), s), la.matmul(si, b), la.matmul(si, g), la.matmul(c, s) / period**2,
                   la.matmul(cz, s), mass, delay)


def continuous_plant(mass: np.ndarray, friction: np.ndarray, lag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Ac, Bc)`` of the continuous plant on ``[q, v, f]`` (``f``: the lagged joints' forces only), inputs the
    command and the disturbance (7 + 7), as :func:`sampled_plant` samples it."""
    lag = np.asarray(lag, dtype=float)
    lagged = np.flatnonzero(lag > 0)
    n = 14 + len(lagged)
    ac, bc = np.zeros((n, n)), np.zeros((n, 14))
    ac[:7, 7:14] = np.eye(7)
    ac[7:14, 7:14] = -la.solve(mass, friction)
    bc[7:14, 7:14] = np.eye(7)
    for i, j in enumerate(lagged):
        ac[7 + j, 14 + i] = 1.0
        ac[14 + i, 14 + i] = -1.0 / lag[j]
        bc[14 + i, j] = 1.0 / lag[j]
    for j in np.flatnonzero(lag <= 0):
        bc[7 + j, j] = 1.0
    return ac, bc
