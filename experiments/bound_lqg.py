"""The bound's own controller in the plant: the LQG that :mod:`vgt7sim.analysis.bound` solves at each instant, run
in MuJoCo as a user's controller (``--controller experiments/bound_lqg.py:ScheduledLqg``), redesigned along the path.
Tried, measured (``experiments/bound_pareto.py``) and not shipped: its margins are a third of dob-hw's.

Every ``redesign_periods`` periods it designs, at the desired configuration then, what the bound designs at its
instants: the seven joints' sampled plant (:func:`~vgt7sim.control.sampled.sampled_plant`, in the plant's sub-steps)
with the legs' and drives' friction; the LQR gain of the tip's error at the samples against the force
(``force_weight`` times the bound's, each actuator by its limit); a Kalman filter (current form) of the state and a
drifting disturbance from the counts, with the task's white force and a fictitious noise at the command (loop
transfer recovery, ``recovery``). The command ``u = -d_hat - K (x_hat - x_eq(d_hat))`` regulates the deviation from
the plan, the force ``M a + C(q, v_r)`` (the friction on the deviation left to the plant, as the bound's model has it).

Eq 16's cutting force, which the task declares, enters three ways, each what the runs preferred:

* its damping across the path, ``J^T (F0 / |V|) (I - u u^T) J`` at the planned velocity, as the plant applies it:
  evaluated at each period's start and held over it (``held_damping``; the bound has it continuous), from a planned
  speed of ``damping_speed`` up, and no larger than at ``damping_cap_speed`` (uncapped, the designs switch by
  thousands of N s/m near stops, and 2 of 5 seeds ran away);
* below ``damping_speed`` the disturbance may drift faster (``slow_drift``): the force reverses there;
* its nominal part ``-F0 V_des / |V_des|`` is left to the disturbance estimate (``cutting_feedforward`` adds it to
  the force instead: worse near stops, where the planned and the true velocity point apart).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np
from lqg_attempts import CoupledLqg, equilibrium  # experiments/, on the path while a controller file loads

from vgt7sim import Option
from vgt7sim.control.hdob import _within
from vgt7sim.lti import dare, sampled_plant

#: Eq 16's cutting force [N] and white force's variance per axis [N^2] in Case 2, as its task declares them
#: (``statistics()``; a controller is not given its task).
F0, WHITE = 20.0, 25.0 / 3.0
#: The bound's force weight under ``industrial`` (``dual_bound``'s lambda) [m^2].
BOUND_LAMBDA = 9.7e-14
#: The largest nominal force of a leg along Case 2 [N], the bound's ``F_n`` (its force budget is ``L + F_n``).
NOMINAL = 60.0


class BoundDesign:
    """The bound's LQG at one configuration (module docstring), in the layout :class:`CoupledLqg` steps."""

    def __init__(self, model, q, qd, period: float, hardware, opts: dict, budget: np.ndarray) -> None:
        terms = model.terms(q, np.zeros(7), check=False)
        mass, jac = terms.mass_matrix, terms.tip_jacobian
        viscous = np.array([model.params.friction] * 6 + [0.0])
        if model.drive is not None:
            viscous = viscous + model.drive.viscous
        friction = np.diag(viscous)
        vel = jac @ qd
        speed = float(np.linalg.norm(vel))
        cutting = np.zeros((7, 7))
        if opts["cutting_damping"] and speed >= opts["damping_speed"]:
            u = vel / speed
            cutting = jac.T @ (F0 / max(speed, opts["damping_cap_speed"]) * (np.eye(3) - np.outer(u, u))) @ jac
        self.lag = np.asarray(hardware.lag_time_constant, dtype=float)
        self.delay = int(hardware.delay_periods)
        held = opts["held_damping"]
        sys = sampled_plant(mass, jac, friction if held else friction + cutting, self.lag, period, self.delay,
                            opts["design_substeps"] or None)
        if held:  # eq 16 evaluated at the period's start and held over it: a feedback of v through the held input
            sel = np.zeros((7, sys.A.shape[0]))
            sel[:, 7:14] = period * np.eye(7)  # the scaled state's v (in units of T)
            sys = dataclasses.replace(sys, A=sys.A - sys.G @ np.linalg.solve(mass, cutting) @ sel)
        n = self.n = sys.A.shape[0]
        inv = np.linalg.inv(mass)
        w = inv @ jac.T @ jac @ inv * WHITE
        w = w + opts["acceleration_noise"] ** 2 * np.eye(7)
        q_ = sys.Cz.T @ sys.Cz
        q_[:7, :7] += opts["hold"] * np.trace(q_) * np.eye(7)
        r = opts["force_weight"] * BOUND_LAMBDA * mass.T @ np.diag(1.0 / budget) @ mass
        p = dare(sys.A, sys.B, q_, r, method="schur")
        self.K = np.linalg.solve(sys.B.T @ p @ sys.B + r, sys.B.T @ p @ sys.A)
        self.Az = np.block([[sys.A, sys.G], [np.zeros((7, n)), np.eye(7)]])
        self.Bz = np.vstack([sys.B, np.zeros((7, 7))])
        self.Cz = np.hstack([sys.C, np.zeros((7, 7))])
        proc = np.zeros((n + 7, n + 7))
        gwg = sys.G @ w @ sys.G.T
        bb = sys.B @ sys.B.T
        proc[:n, :n] = gwg + opts["recovery"] * np.mean(np.diag(gwg)[:7]) / np.mean(np.diag(bb)) * bb
        drift = opts["disturbance_drift"] if speed >= opts["damping_speed"] else opts["slow_drift"]
        proc[n:, n:] = drift**2 * np.eye(7)
        res = np.asarray(hardware.resolution, dtype=float)
        pos = np.maximum(np.sqrt(res**2 / 12.0 + np.asarray(hardware.noise, dtype=float) ** 2), opts["noise_floor"])
        v = np.diag(pos**2) / period**4
        s = dare(self.Az.T, self.Cz.T, proc + 1e-9 * np.trace(proc) * np.eye(n + 7), v, method="schur")
        self.L = s @ self.Cz.T @ np.linalg.inv(self.Cz @ s @ self.Cz.T + v)
        self.E = equilibrium(n, self.lag, self.delay)
        self.jac = jac

    def command(self, z: np.ndarray) -> np.ndarray:
        x, d = z[:self.n], z[self.n:]
        return -d - self.K @ (x - self.E @ d)


class ScheduledLqg(CoupledLqg):
    """The bound's LQG, redesigned along the path (module docstring)."""

    name = "bound-lqg"
    options: ClassVar[dict[str, Option]] = {
        "force_weight": Option(1e4, (float,), "", "the force weight, in units of the bound's", check=_within(1e-3, 1e12)),
        "recovery": Option(100.0, (float,), "", "the fictitious command noise of the filter, relative to the white "
                           "force's", check=_within(0.0, 1e9)),
        "hold": Option(1e-4, (float,), "", "the weight of the joints the tip does not see", check=_within(1e-14, 1.0)),
        # the coupled LQG's filter options, the drift and the sub-steps at this design's defaults
        **{k: CoupledLqg.options[k] for k in ("acceleration_noise", "noise_floor")},
        "disturbance_drift": dataclasses.replace(CoupledLqg.options["disturbance_drift"], default=1.0),
        "design_substeps": dataclasses.replace(CoupledLqg.options["design_substeps"], default=10),
        "redesign_periods": Option(50, (int,), "", "periods between redesigns", check=_within(1, 100000)),
        "cutting_damping": Option(True, (bool,), "", "the cutting force's damping in the design"),
        "cutting_feedforward": Option(False, (bool,), "", "compensate the nominal cutting force"),
        "held_damping": Option(True, (bool,), "", "the cutting damping held over each period, as the plant applies "
                               "it (else continuous, as the bound has it)"),
        "slow_drift": Option(3.0, (float,), "m/s^2", "the disturbance's change per period where the planned speed is "
                             "below damping_speed", check=_within(1e-4, 1e4)),
        "damping_cap_speed": Option(0.03, (float,), "m/s", "below this planned speed the design's cutting damping is "
                                    "held at its value here", check=_within(0.0, 10.0)),
        "damping_speed": Option(0.003, (float,), "m/s", "the least planned speed the design models the cutting "
                                "damping at", check=_within(1e-6, 10.0)),
    }

    def make_design(self, model, setup) -> BoundDesign:
        limit = np.asarray(setup.hardware.force_limit, dtype=float)
        self.hardware = setup.hardware
        self.budget = np.where(np.isfinite(limit), (np.where(np.isfinite(limit), limit, 0.0) + NOMINAL) ** 2, 1e300)
        return BoundDesign(model, model.params.q_home, np.zeros(7), self.period, setup.hardware, self.opts, self.budget)

    def reset(self) -> None:
        super().reset()
        self._count = 0

    def step(self, obs):
        if self._count % self.opts["redesign_periods"] == 0:  # the design at the desired state now
            self.design = BoundDesign(self.model, obs.q_des, obs.qd_des, self.period, self.hardware, self.opts,
                                      self.budget)
        self._count += 1
        action = super().step(obs)
        if self.opts["cutting_feedforward"]:
            v = self.design.jac @ obs.qd_des
            speed = float(np.linalg.norm(v))
            if speed > 1e-4:
                action = type(action)(force=action.force + self.design.jac.T @ (F0 * v / speed),
                                      diagnostics=action.diagnostics)
        return action
