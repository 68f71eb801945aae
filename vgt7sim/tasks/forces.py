"""External-force models: what the task applies to the plant at the tool (never seen by the controllers)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.tasks.base import ForceStatistics, TipState, ToolForce


@dataclass(frozen=True)
class ExternalForces:
    """The cutting and disturbance force of paper eq 16, applied to the plant at the tip.

    The force on the tool is ``-F0 V/|V| + f_d``: a cutting force of magnitude ``F0`` opposite
    to the tip velocity V (zero while ``|V| < v_min``) plus a disturbance drawn uniformly in
    ``[-eta, eta]`` on each axis, redrawn every control step from a seeded generator.

    Attributes:
        f0: nominal cutting force [N] (paper: 20 N).
        eta: disturbance bound per axis [N] (paper: 5 N).
        v_min: tip speed below which there is no cutting force [m/s] *(assumed)*.
    """

    f0: float = 20.0
    eta: float = 5.0
    v_min: float = 1.0e-4


def expected_cutting_force(forces: ExternalForces):
    """The force a task expects at the tool, for planning: the nominal cutting force ``-F0 V/|V|`` against the
    planned tip velocity V (0 while ``|V| < v_min``), without the random disturbance.

    Returns:
        ``f(t (N,), rd (N, 3)) -> (N, 3)`` [N].
    """

    def f(_t: np.ndarray, rd: np.ndarray) -> np.ndarray:
        speed = np.linalg.norm(rd, axis=1, keepdims=True)
        return np.where(speed >= forces.v_min, -forces.f0 * rd / np.maximum(speed, 1e-300), 0.0)

    return f


def external_force(forces: ExternalForces, tip_velocity: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Force on the tool (3,) [N]: ``-F0 V/|V|`` (0 while |V| < v_min) plus a uniform disturbance."""
    speed = la.norm(tip_velocity)
    cut = -forces.f0 * tip_velocity / speed if speed >= forces.v_min else np.zeros(3)
    return cut + rng.uniform(-forces.eta, forces.eta, 3)


class CuttingForce:
    """Eq 16 as a task's :class:`~vgt7sim.tasks.base.ForceModel`: the cutting force against the tip's velocity and
    the uniform disturbance, drawn once per control period (:func:`external_force`)."""

    series: ClassVar[dict] = {}

    def __init__(self, forces: ExternalForces) -> None:
        self.forces = forces

    def __call__(self, t: float, tip: TipState, rng: np.random.Generator) -> ToolForce:
        return ToolForce(external_force(self.forces, tip.velocity, rng))

    def compiled_form(self) -> tuple[float, float, float] | None:
        """``(F0, eta, v_min)`` for the compiled period (:mod:`vgt7sim.sim.rollout`, which repeats
        :func:`external_force`'s operations), or None for a subclass, whose ``__call__`` may differ."""
        if type(self) is not CuttingForce:
            return None
        f = self.forces
        return float(f.f0), float(f.eta), float(f.v_min)

    def expected(self, t: np.ndarray, rd: np.ndarray) -> np.ndarray:
        """The nominal cutting force against the planned velocity (:func:`expected_cutting_force`) (N, 3) [N]."""
        return expected_cutting_force(self.forces)(t, rd)

    def statistics(self) -> ForceStatistics:
        """The uniform draw's variance ``eta^2 / 3`` per axis; the cutting force's damping while cruising; its
        reversal at a stop (``2 F0``), seen one period late: a controller that does not model the law hedges
        between reversal and none (``F0``), one that knows it tells them apart from its velocity estimate except in
        the dead zone, where it hedges between the force and none (``F0 / 2``)."""
        f = self.forces
        return ForceStatistics(white_variance=(f.eta**2 / 3.0,) * 3, cutting_force=f.f0, step=f.f0,
                               step_known=0.5 * f.f0, step_name="the cutting force reversing at a stop")
