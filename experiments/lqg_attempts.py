"""A controller near the minimum-variance bound, tried and not shipped: the bound's own LQG of the seven joints
together, as a user's controller (``--controller experiments/lqg_attempts.py:CoupledLqg``).

The design is the bound's (:mod:`vgt7sim.analysis.bound`) on the controller's own model at its home configuration:
the exactly sampled plant of the seven joints coupled through the legs' friction (:mod:`vgt7sim.control.sampled`),
its lag and delay (the queue in the state: a Smith predictor), a Kalman filter (current form) of the state and a
drifting disturbance ``d`` from the counts, with the task's white force through ``M^-1 J^T``, and the LQR gain of the
tip's error integrated over each period (Van Loan) against the force, each actuator's by its limit. It regulates
the deviation from the plan: ``u = -d_hat - K (x_hat - x_eq(d_hat))``, the feedforward ``a_r + tau j_r`` at the
time the command acts, the force ``M a + C(q, v_r)`` (the friction on the deviation left to the plant, which damps
it).

What this script measures, for Case 2 with forces (seed 0) under each profile and two noise floors of the filter:
the spectral radius of the design's closed loop on its own plant and on the plant as MuJoCo integrates it (semi-
implicit Euler in the run's sub-steps), and the run; then the run of a second attempt, ``JointLqg``: dob-hw with an
LQG design per joint, beside dob-hw::

    python experiments/lqg_attempts.py [--hardware ideal,industrial,budget]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.linalg import expm

from vgt7sim import Action, Diagnostic, Option, RunSpec, run, summarize
from vgt7sim.analysis.bound import bound
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.hdob import MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, HardwareObserverControl, _Group, _within
from vgt7sim.errors import DivergenceError
from vgt7sim.lti import continuous_plant, dare, joint_plant, loop_systems, margins, sampled_plant
from vgt7sim.sim.spec import controller_model, make_controller
from vgt7sim.tasks.case_task import CaseTask
from vgt7sim.tasks.cases import case_study
from vgt7sim.tasks.forces import CuttingForce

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
    """``E`` (n, 7) of ``x_eq(d) = E d``: the sampled plant's state (:func:`~vgt7sim.control.sampled.sampled_plant`'s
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
    """The coupled LQG (module docstring), in the scaled units of :func:`~vgt7sim.control.sampled.sampled_plant`."""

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
        """The spectral radius of this design's closed loop on ``plant`` (a :class:`~vgt7sim.control.sampled.Sampled`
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
                                  check=_within(1e-3, 1e4)),
        "force_noise_N": Option(5.0 / np.sqrt(3.0), (float,), "N", "the white force per axis at the tool",
                                check=_within(0.0, 1e3)),
        "acceleration_noise": Option(1.0, (float,), "m/s^2", "the least white acceleration of a joint",
                                     check=_within(1e-4, 1e4)),
        "disturbance_drift": Option(5.0, (float,), "m/s^2", "the disturbance's change per period",
                                    check=_within(1e-4, 1e4)),
        "noise_floor": Option(1e-7, (float,), "m, rad", "the least position noise the filter assumes",
                              check=_within(1e-12, 1e-2)),
        "design_substeps": Option(0, (int,), "", "design on the plant as MuJoCo integrates it in this many sub-steps "
                                  "(0: on the exactly sampled plant)", check=_within(0, 1000)),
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
    """One joint's LQR gain (its design model, :func:`~vgt7sim.control.linear.joint_plant`) for the cost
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
                                 "dob-hw's margins", nullable=True, check=_within(1e-16, 1.0)),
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
            new = _Group(g.joints, g.tau, self.period, self.delay, 20.0, noise)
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


@dataclass(frozen=True)
class PartOfEq16(CaseTask):
    """A case with one part of eq 16's force: ``cutting`` (``-F0 V/|V|`` alone), ``white`` (the uniform draw alone)
    or ``both`` (the case's own)."""

    part: str = "both"

    def force_model(self) -> CuttingForce:
        f = case_study(self.number).forces
        return CuttingForce({"cutting": dataclasses.replace(f, eta=0.0), "white": dataclasses.replace(f, f0=0.0),
                             "both": f}[self.part])


def _outcome(spec: RunSpec) -> str:
    try:
        s = summarize(run(spec))
    except DivergenceError as exc:
        return f"diverged at {exc.time:.3f} s"
    return f"{s['rms_error_mm'] * 1e3:.2f} / {s['max_error_mm'] * 1e3:.1f}"


def coupled_table(hardware: list[str]) -> None:
    """The coupled LQG, designed on the exact and on the sub-stepped plant, under each profile."""
    print("| hardware | designed on | noise floor [m] | radius, exact plant | radius, MuJoCo's sub-steps | run: RMS / max "
          "[um] |")
    print("|---|---|---:|---:|---:|---|")
    for hw, design_on, floor in itertools.product(hardware, ("exact", "sub-steps"), (1e-7, 1e-6)):
        substeps = SUBSTEPS if design_on == "sub-steps" else 0
        spec = RunSpec(case=2, controller=CoupledLqg, hardware=hw, forces=True, seed=0,
                       controller_options={"noise_floor": floor, "design_substeps": substeps})
        model = controller_model(spec)
        design = make_controller(spec, model, np.random.default_rng(0)).design
        mass, jac, fric = design.plant
        info = spec.resolved.hardware.info()
        lag, delay, period = np.asarray(info.lag_time_constant), info.delay_periods, spec.settings.control_period
        exact = design.radius(sampled_plant(mass, jac, fric, lag, period, delay))
        euler = design.radius(sampled_plant(mass, jac, fric, lag, period, delay, spec.settings.substeps))
        print(f"| {hw} | {design_on} | {floor:g} | {exact:.4f} | {euler:.4f} | {_outcome(spec)} |", flush=True)


def parts_table(hardware: list[str]) -> None:
    """Each part of eq 16 alone, beside its bound: the sub-stepped coupled LQG and dob-hw."""
    print("\n| hardware | eq 16's part | its bound [um] | coupled-lqg (sub-steps, 1 um): RMS / max [um] | dob-hw: RMS / "
          "max [um] |\n|---|---|---:|---|---|")
    for hw, part in itertools.product(hardware, ("cutting", "white", "both")):
        task = PartOfEq16(2, part)
        cells = [_outcome(RunSpec(controller=ctl, hardware=hw, forces=True, seed=0, task=task, controller_options=opts))
                 for ctl, opts in ((CoupledLqg, {"noise_floor": 1e-6, "design_substeps": SUBSTEPS}), ("dob-hw", {}))]
        floor = "" if part == "cutting" else f"{bound(RunSpec(hardware=hw, forces=True, task=task)).rms_um:.2f}"
        print(f"| {hw} | {part} | {floor} | {cells[0]} | {cells[1]} |", flush=True)


def joint_tables(hardware: list[str]) -> None:
    """joint-lqg over its command weight, with its least margins; then at the margin rule's weight beside dob-hw."""
    print("\n| hardware | joint-lqg's command weight [s^4] | least gain margin [dB] | least phase margin [deg] | run: "
          "RMS / max [um] |\n|---|---:|---:|---:|---|")
    for hw, weight in itertools.product(hardware, (1e-8, 1e-9, 1e-10, 1e-11, 1e-12)):
        spec = RunSpec(case=2, controller=JointLqg, hardware=hw, forces=True, seed=0,
                       controller_options={"command_weight": weight})
        ctl = make_controller(spec, controller_model(spec), np.random.default_rng(0))
        gm, pm = min(m[0] for m in ctl.margins), min(m[1] for m in ctl.margins)
        print(f"| {hw} | {weight:.0e} | {gm:.2f} | {pm:.1f} | {_outcome(spec)} |", flush=True)
    print("\n| hardware | joint-lqg: RMS / max [um] | dob-hw: RMS / max [um] |\n|---|---|---|")
    for hw in hardware:
        cells = [_outcome(RunSpec(case=2, controller=ctl, hardware=hw, forces=True, seed=0)) for ctl in (JointLqg, "dob-hw")]
        print(f"| {hw} | {cells[0]} | {cells[1]} |", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hardware", default="ideal,industrial,budget")
    ap.add_argument("--only", choices=("coupled", "parts", "joint"), default=None, help="one of the tables")
    args = ap.parse_args()
    hardware = args.hardware.split(",")
    for name, table in (("coupled", coupled_table), ("parts", parts_table), ("joint", joint_tables)):
        if args.only in (None, name):
            table(hardware)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
