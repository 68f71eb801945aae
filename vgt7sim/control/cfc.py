"""Computed-force control (paper eqs 18-20): ``F = M(q) [q-ddot_d + Kp e + Kv e-dot] + C(q, q-dot)``, ``e = q_d - q``.

The controller sees only what a real controller would: the desired joint trajectory, the measured joint
positions and velocities, and its own :class:`~vgt7sim.model.dynamics.DynamicsModel`. Never imports MuJoCo.
"""

from __future__ import annotations

import numpy as np

from vgt7sim.control.base import ControlStep, check_gains
from vgt7sim.model.dynamics import DynamicsModel


class ComputedForceControl:
    """CFC with fixed gain matrices (eqs 18-20).

    Args:
        model: the controller's dynamics model.
        kp: position gain, scalar, (7,) diagonal or (7, 7) [1/s^2].
        kv: velocity gain, scalar, (7,) diagonal or (7, 7) [1/s].
    """

    name = "cfc"

    def __init__(self, model: DynamicsModel, kp, kv) -> None:
        self.model = model
        self.kp, self.kv = check_gains(kp, kv)
        self._kp_norm = float(np.linalg.norm(self.kp))
        self._kv_norm = float(np.linalg.norm(self.kv))

    def reset(self) -> None:
        """Forget any internal state (none for CFC)."""

    def computed_force(self, q, qd, q_d, qd_d, qdd_d, kp: np.ndarray, kv: np.ndarray, terms=None):
        """F of eq 20 and the model terms used; returns ``(force, terms, qdd_ref)``."""
        if terms is None:
            terms = self.model.terms(q, qd, check=False)
        qdd_ref = qdd_d + kp @ (q_d - q) + kv @ (qd_d - qd)
        return terms.mass_matrix @ qdd_ref + terms.bias, terms, qdd_ref

    def step(self, q, qd, q_d, qd_d, qdd_d, r_d) -> ControlStep:
        """Forces for one control period.

        Args:
            q, qd: measured actuated positions and velocities (7,).
            q_d, qd_d, qdd_d: desired positions, velocities, accelerations (7,).
            r_d: desired tip position (3,) [m] (used by SCM only).
        """
        force, _, _ = self.computed_force(q, qd, q_d, qd_d, qdd_d, self.kp, self.kv)
        return ControlStep(force=force, kp_norm=self._kp_norm, kv_norm=self._kv_norm)
