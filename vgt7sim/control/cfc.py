"""Computed-force control (paper eqs 18-20): ``F = M(q) [q-ddot_d + Kp e + Kv e-dot] + C(q, q-dot)``, ``e = q_d - q``.

The controller sees only what a real controller would: the desired joint trajectory, the measured joint
positions and velocities, and its own :class:`~vgt7sim.model.dynamics.DynamicsModel`. Never imports MuJoCo.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control.base import STANDARD_DIAGNOSTICS, Action, Diagnostic, Observation, Setup, check_period
from vgt7sim.lti import LinearJoint, linear_map
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kernels import computed_force as computed_force_kernel
from vgt7sim.options import Option, resolve_options


class ComputedForceControl:
    """CFC with fixed gain matrices (eqs 18-20): the setup's gains ``setup.kp``, ``setup.kv``.

    Args:
        model: the controller's dynamics model.
        period: control period T [s].
        setup: the run's setup (the fixed gains; CFC declares no options).

    Every shipped controller is built like this, ``cls(model, period, setup)``, as a user's is. A subclass declares
    its :class:`~vgt7sim.control.base.Option` s in ``options``; :attr:`opts` holds their values.
    """

    name = "cfc"
    diagnostics: ClassVar[dict[str, Diagnostic]] = {k: STANDARD_DIAGNOSTICS[k] for k in ("kp_norm", "kv_norm")}
    options: ClassVar[dict[str, Option]] = {}

    def __init__(self, model: DynamicsModel, period: float, setup: Setup) -> None:
        self.model = model
        self.period = check_period(period)
        self.setup = setup
        self.opts = resolve_options(f"controller {self.name}", type(self).options, setup.options)
        self.set_gains(setup.kp, setup.kv)

    def set_gains(self, kp: np.ndarray, kv: np.ndarray) -> None:
        """The fixed gains (7, 7) [1/s^2], [1/s] (checked by :class:`~vgt7sim.control.base.Setup`)."""
        self.kp, self.kv = np.asarray(kp, dtype=float), np.asarray(kv, dtype=float)
        self._kp_norm = la.norm(self.kp)
        self._kv_norm = la.norm(self.kv)

    def reset(self) -> None:
        """Forget any internal state (none for CFC)."""

    def computed_force(self, q, qd, q_d, qd_d, qdd_d, kp: np.ndarray, kv: np.ndarray, terms=None):
        """F of eq 20 and the model terms used; returns ``(force, terms, qdd_ref)``."""
        if terms is None:
            terms = self.model.terms(q, qd, check=False)
        qdd_ref = qdd_d + la.matmul(kp, q_d - q) + la.matmul(kv, qd_d - qd)
        return la.matmul(terms.mass_matrix, qdd_ref) + terms.bias, terms, qdd_ref

    def law(self, q, qd, q_d, qd_d, qdd_d, kp: np.ndarray, kv: np.ndarray, terms=None) -> tuple[np.ndarray, np.ndarray]:
        """``(F, q-ddot_ref)`` of eq 20: one compiled call for the lumped model (``terms`` unused), else
        :meth:`computed_force` (with ``terms`` if given). The two agree to 1e-12 (tested)."""
        inputs = self.model.kernel_inputs
        if inputs is not None:
            state = (la.kernel_array(a) for a in (q, qd, q_d, qd_d, qdd_d, kp, kv))
            status, force, qdd_ref = computed_force_kernel(*state, *inputs)
            if not status:
                drive = self.model.drive
                if drive is not None:  # the drive the model believes: its inertia on M's diagonal, its friction in C
                    force = force + drive.inertia * qdd_ref + drive.friction(qd)
                return force, qdd_ref
        # another body set, or a state the kernel refused: the numpy route (which names the error)
        force, _, qdd_ref = self.computed_force(q, qd, q_d, qd_d, qdd_d, kp, kv, terms)
        return force, qdd_ref

    def step(self, obs: Observation) -> Action:
        """Forces for one control period (eq 20) with the fixed gains."""
        force, _ = self.law(obs.q, obs.qd, obs.q_des, obs.qd_des, obs.qdd_des, self.kp, self.kv)
        return Action(force=force, diagnostics={"kp_norm": self._kp_norm, "kv_norm": self._kv_norm})

    def linear_joint(self, joint: int) -> LinearJoint:
        """One joint's law as a linear state space (input the measured ``[q, q-dot]``, output the commanded
        acceleration, the desired motion zero): ``u = -Kp_jj q - Kv_jj q-dot`` (the diagonal of the gains; see
        :mod:`vgt7sim.analysis`)."""
        kp, kv = float(self.kp[joint, joint]), float(self.kv[joint, joint])
        return linear_map(lambda x, y: (x, np.array([-kp * y[0] - kv * y[1]])), 0, 2)

    def linear_variants(self) -> dict[str, object]:
        """The linear models the analysis checks, by name: one, at the fixed gains."""
        return {"": self.linear_joint}
