"""Computed-force control (paper eqs 18-20): ``F = M(q) [q-ddot_d + Kp e + Kv e-dot] + C(q, q-dot)``, ``e = q_d - q``.

The controller sees only what a real controller would: the desired joint trajectory, the measured joint
positions and velocities, and its own :class:`~vgt7sim.model.dynamics.DynamicsModel`. Never imports MuJoCo.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from vgt7sim.control.base import STANDARD_DIAGNOSTICS, Action, Diagnostic, Observation, Setup, check_gains
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kernels import computed_force as computed_force_kernel


class ComputedForceControl:
    """CFC with fixed gain matrices (eqs 18-20).

    Args:
        model: the controller's dynamics model.
        kp: position gain, scalar, (7,) diagonal or (7, 7) [1/s^2].
        kv: velocity gain, scalar, (7,) diagonal or (7, 7) [1/s].
    """

    name = "cfc"
    diagnostics: ClassVar[dict[str, Diagnostic]] = {k: STANDARD_DIAGNOSTICS[k] for k in ("kp_norm", "kv_norm")}

    def __init__(self, model: DynamicsModel, kp, kv) -> None:
        self.model = model
        self.kp, self.kv = check_gains(kp, kv)
        self._kp_norm = float(np.linalg.norm(self.kp))
        self._kv_norm = float(np.linalg.norm(self.kv))

    @classmethod
    def from_setup(cls, model: DynamicsModel, period: float, setup: Setup) -> ComputedForceControl:
        """The controller of a run: the case's fixed gains (``period`` is not needed by CFC)."""
        return cls(model, setup.kp, setup.kv)

    def reset(self) -> None:
        """Forget any internal state (none for CFC)."""

    def computed_force(self, q, qd, q_d, qd_d, qdd_d, kp: np.ndarray, kv: np.ndarray, terms=None):
        """F of eq 20 and the model terms used; returns ``(force, terms, qdd_ref)``."""
        if terms is None:
            terms = self.model.terms(q, qd, check=False)
        qdd_ref = qdd_d + kp @ (q_d - q) + kv @ (qd_d - qd)
        return terms.mass_matrix @ qdd_ref + terms.bias, terms, qdd_ref

    def law(self, q, qd, q_d, qd_d, qdd_d, kp: np.ndarray, kv: np.ndarray, terms=None) -> tuple[np.ndarray, np.ndarray]:
        """``(F, q-ddot_ref)`` of eq 20: one compiled call for the lumped model (``terms`` unused), else
        :meth:`computed_force` (with ``terms`` if given). The two agree to 1e-12 (tested)."""
        inputs = self.model.kernel_inputs
        if inputs is not None:
            status, force, qdd_ref = computed_force_kernel(q, qd, q_d, qd_d, qdd_d, kp, kv, *inputs)
            if not status:
                return force, qdd_ref
        # another body set, or a state the kernel refused: the numpy route (which names the error)
        force, _, qdd_ref = self.computed_force(q, qd, q_d, qd_d, qdd_d, kp, kv, terms)
        return force, qdd_ref

    def step(self, obs: Observation) -> Action:
        """Forces for one control period (eq 20) with the fixed gains."""
        force, _ = self.law(obs.q, obs.qd, obs.q_des, obs.qd_des, obs.qdd_des, self.kp, self.kv)
        return Action(force=force, diagnostics={"kp_norm": self._kp_norm, "kv_norm": self._kv_norm})
