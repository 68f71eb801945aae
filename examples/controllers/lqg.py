"""Two controllers near the minimum-variance bound, tried and not shipped (``docs/results/bound.md``), as users'
controllers in one file:

* ``CoupledLqg`` (``--controller examples/controllers/lqg.py:CoupledLqg``): the bound's own LQG of the seven joints
  together at the home configuration, a Kalman filter of the state and a drifting disturbance, the LQR gain of the
  tip's error against the force; ``JointLqg``: dob-hw with an LQG design per joint (``experiments/lqg_attempts.py``
  measures both);
* ``ScheduledLqg``: the LQG that :mod:`vgt7sim.analysis.bound` solves at each instant, redesigned along the path
  (``experiments/bound_pareto.py`` measures it).

**ScheduledLqg.** Tried, measured (``experiments/bound_pareto.py``) and not shipped: its margins are a third of dob-hw's.

Every ``redesign_periods`` periods it designs, at the desired configuration then, what the bound designs at its
instants: the seven joints' sampled plant (:func:`~vgt7sim.lti.sampled_plant`, in the plant's sub-steps)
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
from scipy.linalg import expm

from vgt7sim import Action, Diagnostic, Option, RunSpec
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.hdob import MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, HardwareObserverControl, ObserverGroup
from vgt7sim.lti import continuous_plant, dare, joint_plant, loop_systems, margins, sampled_plant
from vgt7sim.options import within

#: The weight of the joints the tip does not see: a leg's error against the tip's mean, the twist's lever [m].
JOINT_WEIGHT, TWIST_LEVER = 1e-2, 0.1


def period_integral(ac: np.ndarray, bc: np.ndarray, weight: np.ndarray, period: float) -> np.ndarray:
    """Van Loan's integral ``int_0^T [x; u]^T diag(W, 0) [x; u] dt`` of ``x' = Ac x + Bc u`` from ``[x0; u]``, ``u``
    held: the symmetric matrix of that quadratic form (``weight`` W on the first states)."""
    n, m = ac.shape[0], ac.shape[0] + bc.shape[1]
    f = np.zeros((m, m))
    f[:n, :n], f[:n, n:] = ac, bc
    qbig = np.zeros((m, m))
    k = weight.shape[0]
    qbig[:k, :k] = weight
    e = expm(np.block([[-f.T, qbig], [np.zeros((m, m)), f]]) * period)
    w = e[m:, m:].T @ e[:m, m:]
    return 0.5 * (w + w.T)


def period_cost(ac: np.ndarray, bc: np.ndarray, period: float, delay: int, weight: np.ndarray, scale: np.ndarray):
    """``int_0^T q^T W q dt`` over a period as ``z^T Q z + 2 z^T N u + u^T R u`` of the sampled plant's scaled state
    (:func:`period_integral`)."""
    n = ac.shape[0]
    w = period_integral(ac, bc, weight, period)
    size = n + 7 * delay
    q, nn, r = np.zeros((size, size)), np.zeros((size, 7)), np.zeros((7, 7))
    if delay == 0:
        q[:n, :n], nn[:n], r = w[:n, :n], w[:n, n:], w[n:, n:]
    else:
        q[:n + 7, :n + 7] = w  # the command acting now is the oldest on its way
    s = np.diag(scale)
    return s @ q @ s, s @ nn, r


def equilibrium(n: int, lag: np.ndarray, delay: int) -> np.ndarray:
    """``E`` (n, 7) of ``x_eq(d) = E d``: the sampled plant's state (:func:`~vgt7sim.lti.sampled_plant`'s
    layout, n states) that holds still against a disturbance ``d``, the lagged forces and the queued commands at
    ``-d``."""
    e = np.zeros((n, 7))
    lagged = np.flatnonzero(np.asarray(lag) > 0)
    e[14 + np.arange(len(lagged)), lagged] = -1.0
    n0 = 14 + len(lagged)
    for k in range(delay):
        e[n0 + 7 * k:n0 + 7 * k + 7] = -np.eye(7)
    return e


class Design:
    """The coupled LQG (module docstring), in the scaled units of :func:`~vgt7sim.lti.sampled_plant`."""

    def __init__(self, model, period: float, hardware, opts: dict) -> None:
        terms = model.terms(model.params.q_home, np.zeros(7), check=False)
        mass, jac = terms.mass_matrix, terms.tip_jacobian
        viscous = np.array([model.params.friction] * 6 + [0.0])
        if model.drive is not None:
            viscous = viscous + model.drive.viscous
        self.lag = np.asarray(hardware.lag_time_constant, dtype=float)
        self.delay = int(hardware.delay_periods)
        self.plant = (mass, jac, np.diag(viscous))
        substeps = opts["design_substeps"] or None
        sys = sampled_plant(mass, jac, np.diag(viscous), self.lag, period, self.delay, substeps)
        n = self.n = sys.A.shape[0]
        # the filter of [x, d]
        self.Az = np.block([[sys.A, sys.G], [np.zeros((7, n)), np.eye(7)]])
        self.Bz = np.vstack([sys.B, np.zeros((7, 7))])
        self.Cz = np.hstack([sys.C, np.zeros((7, 7))])
        inv = np.linalg.inv(mass)
        w = inv @ jac.T @ jac @ inv * opts["force_noise_N"] ** 2 + opts["acceleration_noise"] ** 2 * np.eye(7)
        proc = np.zeros((n + 7, n + 7))
        proc[:n, :n] = sys.G @ w @ sys.G.T
        proc[n:, n:] = opts["disturbance_drift"] ** 2 * np.eye(7)
        res = np.asarray(hardware.resolution, dtype=float)
        pos = np.maximum(np.sqrt(res**2 / 12.0 + np.asarray(hardware.noise, dtype=float) ** 2), opts["noise_floor"])
        v = np.diag(pos**2) / period**4
        s = dare(self.Az.T, self.Cz.T, proc + 1e-9 * np.trace(proc) * np.eye(n + 7), v, method="schur")
        self.L = s @ self.Cz.T @ np.linalg.inv(self.Cz @ s @ self.Cz.T + v)
        # the gain: the period's tip error against the force, each actuator's by its limit
        ac, bc = continuous_plant(mass, np.diag(viscous), self.lag)
        bc = bc[:, :7]  # the command's columns
        weight = jac.T @ jac
        weight += JOINT_WEIGHT * np.trace(weight[:6, :6]) / 6.0 * np.diag([1.0] * 6 + [0.0])
        weight[6, 6] += TWIST_LEVER**2
        scale = np.ones(n)
        scale[:7], scale[7:14] = period**2, period
        q, cross, ru = period_cost(ac, bc, period, self.delay, weight / period, scale)
        limit = np.asarray(hardware.force_limit, dtype=float)
        lim = np.where(np.isfinite(limit), limit, 200.0)
        r = (opts["force_weight_um"] * 1e-6) ** 2 * mass.T @ np.diag(1.0 / lim**2) @ mass + ru
        p = dare(sys.A, sys.B, q, r, cross, method="schur")
        self.K = np.linalg.solve(sys.B.T @ p @ sys.B + r, sys.B.T @ p @ sys.A + cross.T)
        self.E = equilibrium(n, self.lag, self.delay)

    def command(self, z: np.ndarray) -> np.ndarray:
        x, d = z[:self.n], z[self.n:]
        return -d - self.K @ (x - self.E @ d)

    def radius(self, plant) -> float:
        """The spectral radius of this design's closed loop on ``plant`` (a :class:`~vgt7sim.lti.Sampled`
        of the same layout)."""
        n = self.n
        kz = np.hstack([-self.K, -np.eye(7) + self.K @ self.E])
        big = np.zeros((2 * n + 7, 2 * n + 7))
        big[:n, :n], big[:n, n:] = plant.A, plant.B @ kz
        pre = np.eye(n + 7) - self.L @ self.Cz
        big[n:, n:] = pre @ (self.Az + self.Bz @ kz) + self.L @ plant.C @ plant.B @ kz
        big[n:, :n] = self.L @ plant.C @ plant.A
        return float(np.abs(np.linalg.eigvals(big)).max())


class CoupledLqg(ComputedForceControl):
    """The bound's LQG of the seven joints together (module docstring)."""

    name = "coupled-lqg"
    diagnostics: ClassVar[dict[str, Diagnostic]] = {"disturbance": Diagnostic(shape=(7,), unit="m/s^2, rad/s^2")}
    options: ClassVar[dict[str, Option]] = {
        "force_weight_um": Option(1.0, (float,), "um", "the tip error worth each actuator's limit of force",
                                  check=within(1e-3, 1e4)),
        "force_noise_N": Option(5.0 / np.sqrt(3.0), (float,), "N", "the white force per axis at the tool",
                                check=within(0.0, 1e3)),
        "acceleration_noise": Option(1.0, (float,), "m/s^2", "the least white acceleration of a joint",
                                     check=within(1e-4, 1e4)),
        "disturbance_drift": Option(5.0, (float,), "m/s^2", "the disturbance's change per period",
                                    check=within(1e-4, 1e4)),
        "noise_floor": Option(1e-7, (float,), "m, rad", "the least position noise the filter assumes",
                              check=within(1e-12, 1e-2)),
        "design_substeps": Option(0, (int,), "", "design on the plant as MuJoCo integrates it in this many sub-steps "
                                  "(0: on the exactly sampled plant)", check=within(0, 1000)),
    }

    def __init__(self, model, period: float, setup) -> None:
        super().__init__(model, period, setup)
        self.design = self.make_design(model, setup)
        self.limit = np.asarray(setup.hardware.force_limit, dtype=float)
        self._zero = np.zeros((7, 7))
        self.reset()

    def make_design(self, model, setup) -> Design:
        """The design this controller steps (a subclass may schedule others in its layout)."""
        return Design(model, self.period, setup.hardware, self.opts)

    def reset(self) -> None:
        self._z, self._u, self._a_prev = None, np.zeros(7), None

    def step(self, obs) -> Action:
        dsg = self.design
        e = (np.asarray(obs.q) - np.asarray(obs.q_des)) / self.period**2
        first = self._z is None
        if first:
            self._z = np.zeros(dsg.n + 7)
            self._z[:7] = e
        else:
            z = dsg.Az @ self._z + dsg.Bz @ self._u
            self._z = z + dsg.L @ (e - dsg.Cz @ z)
        u = dsg.command(self._z)
        a_d = np.asarray(obs.qdd_des, dtype=float)
        jerk = np.zeros(7) if self._a_prev is None else (a_d - self._a_prev) / self.period
        self._a_prev = a_d
        h = dsg.delay * self.period
        v_r = obs.qd_des + h * a_d
        force, _ = self.law(obs.q, v_r, obs.q_des, obs.qd_des, a_d + h * jerk + dsg.lag * jerk + u, self._zero,
                            self._zero)
        if (np.abs(force) > self.limit).any():
            clipped = np.clip(force, -self.limit, self.limit)
            u = u + np.linalg.solve(self.model.terms(obs.q, v_r, check=False).mass_matrix, clipped - force)
            force = clipped
        if first:  # the hardware starts primed with the first command
            self._z[:dsg.n] -= dsg.E @ u
        self._u = u
        return Action(force=force, diagnostics={"disturbance": self._z[dsg.n:].copy()})


#: The command weights [s^4] the joint-by-joint design tries, cheapest first.
COMMAND_WEIGHTS = tuple(10.0 ** -x for x in np.arange(6.0, 13.01, 0.25)[::-1])


def period_gain(tau: float, period: float, weight: float) -> np.ndarray:
    """One joint's LQR gain (its design model, :func:`~vgt7sim.lti.joint_plant`) for the cost
    ``int_0^T q(t)^2 dt + weight a^2 T`` per period (:func:`period_integral`)."""
    lag = tau > 0
    n = 3 if lag else 2
    ac, bc = np.zeros((n, n)), np.zeros((n, 1))
    ac[0, 1] = 1.0
    if lag:
        ac[1, 2], ac[2, 2], bc[2, 0] = 1.0, -1.0 / tau, 1.0 / tau
    else:
        bc[1, 0] = 1.0
    w = period_integral(ac, bc, np.eye(1), period)
    a, b = joint_plant(tau, period)
    r = w[n:, n:] + weight * period
    p = dare(a, b, w[:n, :n], r, s=w[:n, n:], method="schur")
    return np.linalg.solve(b.T @ p @ b + r, b.T @ p @ a + w[:n, n:].T)[0]


class JointLqg(HardwareObserverControl):
    """dob-hw with an LQG design per joint: its filter's white acceleration from the task's white force
    (``diag(M^-1 J^T J M^-1) F^2``, F eq 16's RMS per axis, at least 1 m/s^2), a disturbance drifting by 5 m/s^2
    per period, and the LQR gain of the joint's error integrated over each period, at the cheapest of
    :data:`COMMAND_WEIGHTS` that keeps dob-hw's margins."""

    name = "joint-lqg"
    options: ClassVar[dict[str, Option]] = {
        **HardwareObserverControl.options,
        "command_weight": Option(None, (float,), "s^4", "this command weight instead of the cheapest that keeps "
                                 "dob-hw's margins", nullable=True, check=within(1e-16, 1.0)),
    }

    def __init__(self, model, period: float, setup) -> None:
        super().__init__(model, period, setup)
        terms = model.terms(model.params.q_home, np.zeros(7), check=False)
        inv = np.linalg.inv(terms.mass_matrix)
        white = np.sqrt(np.diag(inv @ terms.tip_jacobian.T @ terms.tip_jacobian @ inv)) * 5.0 / np.sqrt(3.0)
        hw = setup.hardware
        groups, self.margins = [], []
        for g in self.groups:
            noise = {"acceleration": max(float(np.sqrt(np.mean(white[g.joints] ** 2))), 1.0), "drift": 5.0,
                     "position": max(float(np.sqrt(np.asarray(hw.resolution)[g.joints[0]] ** 2 / 12.0)),
                                     self.opts["noise_floor"]),
                     "rate": self.opts["noise_floor"] / self.period, "velocity": hw.velocity == "true"}
            new = ObserverGroup(g.joints, g.tau, self.period, self.delay, 20.0, noise)
            fixed = self.opts["command_weight"]
            for weight in COMMAND_WEIGHTS if fixed is None else (fixed,):
                new.K = period_gain(g.tau, self.period, weight)
                _, open_loop = loop_systems(new.linear(), hw, int(g.joints[0]), self.period)
                gm, pm, _ = margins(open_loop, self.period, points=600)
                if gm >= MIN_GAIN_MARGIN_DB and pm >= MIN_PHASE_MARGIN_DEG:
                    break
            groups.append(new)
            self.margins.append((gm, pm))
        self.groups = groups
        self.reset()


#: The plant's sub-steps per period (the default settings'): the sub-stepped design integrates as MuJoCo does.
SUBSTEPS = RunSpec().settings.substeps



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
        "force_weight": Option(1e4, (float,), "", "the force weight, in units of the bound's", check=within(1e-3, 1e12)),
        "recovery": Option(100.0, (float,), "", "the fictitious command noise of the filter, relative to the white "
                           "force's", check=within(0.0, 1e9)),
        "hold": Option(1e-4, (float,), "", "the weight of the joints the tip does not see", check=within(1e-14, 1.0)),
        # the coupled LQG's filter options, the drift and the sub-steps at this design's defaults
        **{k: CoupledLqg.options[k] for k in ("acceleration_noise", "noise_floor")},
        "disturbance_drift": dataclasses.replace(CoupledLqg.options["disturbance_drift"], default=1.0),
        "design_substeps": dataclasses.replace(CoupledLqg.options["design_substeps"], default=10),
        "redesign_periods": Option(50, (int,), "", "periods between redesigns", check=within(1, 100000)),
        "cutting_damping": Option(True, (bool,), "", "the cutting force's damping in the design"),
        "cutting_feedforward": Option(False, (bool,), "", "compensate the nominal cutting force"),
        "held_damping": Option(True, (bool,), "", "the cutting damping held over each period, as the plant applies "
                               "it (else continuous, as the bound has it)"),
        "slow_drift": Option(3.0, (float,), "m/s^2", "the disturbance's change per period where the planned speed is "
                             "below damping_speed", check=within(1e-4, 1e4)),
        "damping_cap_speed": Option(0.03, (float,), "m/s", "below this planned speed the design's cutting damping is "
                                    "held at its value here", check=within(0.0, 10.0)),
        "damping_speed": Option(0.003, (float,), "m/s", "the least planned speed the design models the cutting "
                                "damping at", check=within(1e-6, 10.0)),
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
