"""The loop composed from the hardware parts' linear models: what the stability analysis (:mod:`vgt7sim.analysis`)
closes, what the bound's coupled plant is built of (:func:`open_plant`), and one joint's loop as a controller designs
it (:func:`loop_systems`).

Each part's linear model (its description's ``linearize(period, substeps)``: the sensor's at the control rate, each
actuator stage's at the control rate or in every sub-step, seven per-joint :class:`LinearJoint`) is placed around
the joints integrated as MuJoCo integrates them (semi-implicit Euler in the run's sub-steps, the legs' viscous
friction implicitly). The parts are read by their role, ``acts``, ``kind`` and ``linearize``: any object with
those is a part here (:class:`vgt7sim.hardware.contract.PartInfo` is the contract).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.errors import ParameterError
from vgt7sim.lti.blocks import joint_plant
from vgt7sim.lti.statespace import LinearJoint

__all__ = ["HardwareModel", "compose_loop", "hardware_model", "loop_systems", "open_plant"]


@dataclass(frozen=True)
class HardwareModel:
    """The linear models of a hardware's parts (:meth:`~vgt7sim.hardware.contract.PartInfo.linearize`), each a
    tuple of seven per-joint systems: what :func:`compose_loop` closes the loop with.

    Attributes:
        sensor: the sensor's (input the true ``[q, q-dot]``, output the measured ones); None: the exact joints.
        period_stages: the actuator stages that act once per control period, in the order they act.
        substep_stages: the stages that act in every plant sub-step, in order (none when the plant's own model
            already holds them: :func:`hardware_model` with ``substeps=None``).
        missing: the kinds of the parts without a linear model (left out: the analysis says so).
    """

    sensor: tuple[LinearJoint, ...] | None
    period_stages: tuple[tuple[LinearJoint, ...], ...]
    substep_stages: tuple[tuple[LinearJoint, ...], ...]
    missing: tuple[str, ...] = ()


def hardware_model(info, period: float, substeps: int | None) -> HardwareModel:
    """The linear models of the parts of ``info`` at the control ``period`` [s] and ``substeps`` plant sub-steps per
    period (None: the stages that act in the sub-steps are left to the plant's model, :func:`joint_plant`)."""
    sensor, per_period, per_substep, missing = None, [], [], []
    for part in info.parts:
        if part.role == "transmission":  # in the plant's joints: the analyses take it into the plant's model
            continue
        if part.role == "actuator" and part.acts == "substep" and substeps is None:
            continue
        lin = part.linearize(period, substeps if substeps is not None else 1)
        if lin is None:
            missing.append(part.kind)
            continue
        lin = tuple(lin)
        if len(lin) != 7 or not all(isinstance(x, LinearJoint) for x in lin):
            raise ParameterError(f"hardware part {part.kind}: linearize() must return 7 LinearJoint (one a joint), "
                                 f"got {lin!r:.120}")
        if part.role == "sensor":
            sensor = lin
        elif part.acts == "period":
            per_period.append(lin)
        else:
            per_substep.append(lin)
    return HardwareModel(sensor, tuple(per_period), tuple(per_substep), tuple(missing))


class _Layout:
    """Where each block's states sit in the loop's state vector."""

    def __init__(self) -> None:
        self.size = 0

    def take(self, n: int) -> slice:
        out = slice(self.size, self.size + n)
        self.size += n
        return out


def compose_loop(controllers: list[LinearJoint], hw: HardwareModel, joints: list[int], period: float,
                 substeps: int | None = None, *, plant: list[tuple[np.ndarray, np.ndarray]] | None = None,
                 friction: np.ndarray | None = None, compensation: np.ndarray | None = None,
                 velocity_used: list[tuple[np.ndarray, np.ndarray]] | None = None, gain: np.ndarray | None = None,
                 ) -> tuple[np.ndarray, LinearJoint | None]:
    """The loop of the ``joints`` (one or all seven) closed through their hardware: its state matrix, and (one
    joint) the open loop broken at the controller's output (input: the command that enters the hardware; output:
    the controller's command).

    Each period: the sensor measures the joint (its model at the control rate), the controller computes its
    commanded acceleration (``controllers[i]``: input the measured ``[q, q-dot]``, output the command) plus, if
    given, the friction compensation ``compensation @ v_used`` at the velocity it uses (``velocity_used[i] = (Cv,
    Dv)``: ``v_used = Cv x + Dv y``), the period stages pass it on in order, and the plant integrates the period:
    ``plant[i] = (A, B)`` at the control rate, or ``substeps`` semi-implicit Euler steps (``v += h f``, then ``q +=
    h v``: MuJoCo's Euler) with each sub-step stage's output applied, the legs' viscous friction ``friction``
    (acceleration units, ``M^-1 C_f``, n x n) implicitly, as MuJoCo does. ``gain`` (n x n): the plant's acceleration
    per commanded acceleration, ``M_plant^-1 M_model`` (None: the identity; a model that believes the wrong drive
    inertia makes it another).
    """
    n = len(joints)
    lay = _Layout()
    if plant is None:
        s_q, s_v = lay.take(n), lay.take(n)
    else:
        s_p = [lay.take(a.shape[0]) for a, _ in plant]
    s_sub = [[lay.take(st[j].states) for j in joints] for st in hw.substep_stages] if plant is None else []
    s_per = [[lay.take(st[j].states) for j in joints] for st in hw.period_stages]
    s_sen = [lay.take(hw.sensor[j].states) for j in joints] if hw.sensor is not None else []
    s_ctl = [lay.take(c.states) for c in controllers]
    big_n = lay.size
    h = period / substeps if substeps else period
    k_imp = None if friction is None else la.inv(np.eye(n) + h * np.asarray(friction))
    g = None if gain is None else np.atleast_2d(np.asarray(gain, dtype=float))

    def step(s: np.ndarray, w: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        out = np.zeros_like(s)
        qv = [(s[s_q][i], s[s_v][i]) if plant is None else (s[s_p[i]][0], s[s_p[i]][1]) for i in range(n)]
        u, vu = [], []
        for i, j in enumerate(joints):
            true = np.vstack(qv[i])
            if hw.sensor is not None:
                sen, x = hw.sensor[j], s[s_sen[i]]
                y = la.matmul(sen.C, x) + la.matmul(sen.D, true)
                out[s_sen[i]] = la.matmul(sen.A, x) + la.matmul(sen.B, true)
            else:
                y = true
            ctl, x = controllers[i], s[s_ctl[i]]
            u.append((la.matmul(ctl.C, x) + la.matmul(ctl.D, y))[0])
            out[s_ctl[i]] = la.matmul(ctl.A, x) + la.matmul(ctl.B, y)
            if velocity_used is not None:
                cv, dv = velocity_used[i]
                vu.append(la.matmul(cv, x) + la.matmul(dv, y))
        u = np.array(u)
        cmd = w if w is not None else (u if compensation is None else u + la.matmul(np.asarray(compensation), np.array(vu)))
        a = _period_stages(hw, s, s_per, joints, [cmd[i][None, :] for i in range(n)], out)
        if plant is not None:
            if g is not None:
                a = list(la.matmul(g, np.vstack(a))[:, None, :])
            for i, (ap, bp) in enumerate(plant):
                out[s_p[i]] = la.matmul(ap, s[s_p[i]]) + la.matmul(bp, a[i])
            return out, u
        _substep_plant(hw, s, (s_q, s_v), s_sub, joints, a, substeps, h, k_imp, out, g)
        return out, u

    a_cl = step(np.eye(big_n), None)[0]
    if n != 1:
        return a_cl, None
    cols, u = step(np.hstack([np.eye(big_n), np.zeros((big_n, 1))]),
                   np.hstack([np.zeros((1, big_n)), np.ones((1, 1))]))
    return a_cl, LinearJoint(cols[:, :big_n], cols[:, big_n:], u[:, :big_n], u[:, big_n:])


def _period_stages(hw: HardwareModel, s: np.ndarray, s_per, joints, a: list[np.ndarray], out: np.ndarray,
                   ) -> list[np.ndarray]:
    """The commands ``a`` (one per joint) through the period stages, in order, their states (slices ``s_per`` of
    ``s``) moved into ``out``: the commands that leave the last."""
    for st, sl in zip(hw.period_stages, s_per, strict=True):
        for i, j in enumerate(joints):
            sys, x = st[j], s[sl[i]]
            a[i], out[sl[i]] = la.matmul(sys.C, x) + la.matmul(sys.D, a[i]), la.matmul(sys.A, x) + la.matmul(sys.B, a[i])
    return a


def _substep_plant(hw: HardwareModel, s: np.ndarray, s_qv, s_sub, joints, a: list[np.ndarray], substeps: int,
                   h: float, k_imp, out: np.ndarray, g=None, d=None) -> None:
    """The joints (slices ``s_qv`` of ``s``) and the sub-step stages' states (``s_sub``) over one period of
    :func:`_sub_steps`, written into ``out``."""
    s_q, s_v = s_qv
    xs = [[s[sl[i]] for i in range(len(joints))] for sl in s_sub]
    out[s_q], out[s_v] = _sub_steps(a, s[s_q], s[s_v], xs, hw.substep_stages, joints, substeps, h, k_imp, g, d)
    for k, sl in enumerate(s_sub):
        for i in range(len(joints)):
            out[sl[i]] = xs[k][i]


def _sub_steps(a: list[np.ndarray], q: np.ndarray, v: np.ndarray, xs: list[list[np.ndarray]], stages, joints,
               substeps: int, h: float, k_imp: np.ndarray | None, g: np.ndarray | None = None,
               d: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The joints over one period of ``substeps`` semi-implicit Euler steps, the held command ``a`` passing the
    sub-step stages (their states ``xs`` updated in place) in each, then the plant's gain ``g``, plus the held
    disturbance acceleration ``d`` if given: the joints' ``(q, v)`` at its end."""
    for _ in range(substeps):
        f = list(a)
        for k, st in enumerate(stages):
            for i, j in enumerate(joints):
                sys, x = st[j], xs[k][i]
                f[i], xs[k][i] = la.matmul(sys.C, x) + la.matmul(sys.D, f[i]), la.matmul(sys.A, x) + la.matmul(sys.B, f[i])
        acc = np.vstack(f) if g is None else la.matmul(g, np.vstack(f))
        v = v + h * (acc if d is None else acc + d)
        if k_imp is not None:
            v = la.matmul(k_imp, v)
        q = q + h * v
    return q, v


def open_plant(hw: HardwareModel, period: float, substeps: int | None, friction: np.ndarray | None = None, *,
               plant: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The seven joints behind the hardware's actuator stages over one control period, open: ``(A, B, G)`` of
    ``x+ = A x + B a + G d``, ``a`` the commands (7), ``d`` a disturbance acceleration held over the period (7).

    The states: the joints' ``[q (7), v (7)]`` (or ``plant``'s own, whose first 14 are those), then each sub-step
    stage's, then each period stage's, joint by joint. The command passes the period stages in order, then the
    plant integrates the period as :func:`compose_loop` does: ``substeps`` semi-implicit Euler steps with each
    sub-step stage's output and ``d`` applied, the viscous friction ``friction`` (acceleration units, ``M^-1 C_f``,
    7 x 7, coupling the joints) implicitly; or ``plant = (A, B, G)``, a discrete plant at the control rate (the
    sub-step stages then in it). The sensor is not part of it (:func:`hardware_model`'s ``sensor``)."""
    lay = _Layout()
    if plant is None:
        s_q, s_v = lay.take(7), lay.take(7)
        s_sub = [[lay.take(st[j].states) for j in range(7)] for st in hw.substep_stages]
    else:
        s_p, s_sub = lay.take(plant[0].shape[0]), []
    s_per = [[lay.take(st[j].states) for j in range(7)] for st in hw.period_stages]
    big_n = lay.size
    h = period / substeps if substeps else period
    k_imp = None if friction is None else la.inv(np.eye(7) + h * np.asarray(friction))
    cols = big_n + 14
    s = np.hstack([np.eye(big_n), np.zeros((big_n, 14))])
    w = np.hstack([np.zeros((7, big_n)), np.eye(7), np.zeros((7, 7))])
    d = np.hstack([np.zeros((7, big_n + 7)), np.eye(7)])
    out = np.zeros((big_n, cols))
    a = _period_stages(hw, s, s_per, range(7), [w[i][None, :] for i in range(7)], out)
    if plant is not None:
        ap, bp, gp = plant
        out[s_p] = la.matmul(ap, s[s_p]) + la.matmul(bp, np.vstack(a)) + la.matmul(gp, d)
    else:
        _substep_plant(hw, s, (s_q, s_v), s_sub, range(7), a, substeps, h, k_imp, out, d=d)
    return out[:, :big_n], out[:, big_n:big_n + 7], out[:, big_n + 7:]


def loop_systems(ctl: LinearJoint, info, joint: int, period: float, *,
                 substeps: int | None = None, gain: float | None = None) -> tuple[np.ndarray, LinearJoint]:
    """One joint's closed loop (state matrix) and its open loop broken at the controller's output, composed from the
    hardware's parts (:func:`compose_loop`). ``substeps``: the plant integrated as MuJoCo integrates it, in that many
    sub-steps per period, with the stages that act in them; None: the continuous joint under the hold with the drive
    lag of ``info`` (:func:`joint_plant`: a controller's design model). ``gain``: the plant's acceleration per
    commanded acceleration (None: 1)."""
    hw = hardware_model(info, period, substeps)
    plant = None if substeps is not None else [joint_plant(float(info.lag_time_constant[joint]), period)]
    a_cl, open_loop = compose_loop([ctl], hw, [joint], period, substeps, plant=plant,
                                   gain=None if gain is None else np.array([[gain]]))
    return a_cl, open_loop
