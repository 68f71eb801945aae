"""A user's own controller, run on the MuJoCo plant without editing vgt7sim:

    vgt7sim run --case 1 --controller examples/controllers/pd_gravity.py:PDGravity --duration 1

PD on the joint error plus gravity compensation from the controller's own model: ``F = Kp' e + Kv' e-dot + C_grav(q)``
with ``Kp' = M(q_home) Kp`` and ``Kv' = M(q_home) Kv`` (the case's gains scaled by a fixed mass matrix).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from vgt7sim import Action, Diagnostic, DynamicsModel, Observation, Setup


class PDGravity:
    """PD with gravity compensation (no feed-forward of the desired acceleration)."""

    name = "pdgravity"
    diagnostics: ClassVar[dict[str, Diagnostic]] = {"gravity_norm": Diagnostic(unit="N")}

    def __init__(self, model: DynamicsModel, period: float, setup: Setup) -> None:
        self.model = model
        m_home = model.mass_matrix(model.params.q_home)
        self.kp, self.kv = m_home @ setup.kp, m_home @ setup.kv

    def reset(self) -> None:
        """No internal state."""

    def step(self, obs: Observation) -> Action:
        gravity = self.model.terms(obs.q, np.zeros(7), check=False).gravity
        force = self.kp @ (obs.q_des - obs.q) + self.kv @ (obs.qd_des - obs.qd) + gravity
        return Action(force=force, diagnostics={"gravity_norm": float(np.linalg.norm(gravity))})
