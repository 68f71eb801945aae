"""Per-joint linear models of the sampled loop: what a controller that knows its hardware designs with, and what the
stability analysis (:mod:`vgt7sim.analysis`) composes.

Under computed-force control the controller's model is exact to about 1 %, so each joint moves as a double
integrator driven by the commanded acceleration ``a``: ``q'' = a + d``. A drive with a first-order force lag of
time constant ``tau`` turns that into ``q'' = f + d``, ``tau f' = a - f``. :func:`joint_plant` discretises it exactly
under the zero-order hold of one control period (a controller's own design model).

The loop as the plant runs it is composed from the hardware's parts (:func:`compose_loop`): each part's linear model
(:meth:`~vgt7sim.control.hardware_info.PartInfo.linearize`: the sensor's at the control rate, each actuator stage's
at the control rate or in every sub-step) around the joints integrated as MuJoCo integrates them (semi-implicit
Euler in the run's sub-steps, the legs' viscous friction implicitly). :class:`LinearJoint` (a discrete state space
``x+ = A x + B y``, ``u = C x + D y``) and :func:`linear_map` are in :mod:`vgt7sim.control.statespace`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control.hardware_info import HardwareInfo
from vgt7sim.control.statespace import LinearJoint, linear_map, zoh
from vgt7sim.errors import ParameterError

__all__ = [
    "HardwareModel",
    "LinearJoint",
    "compose_loop",
    "continuous_poles",
    "hardware_model",
    "joint_plant",
    "linear_map",
    "loop_systems",
    "margins",
    "place_siso",
    "response",
    "zoh",
]


def joint_plant(tau: float, period: float, *, disturbance: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One joint under computed-force control, discretised at the control period.

    States ``[q, v]`` (``tau = 0``) or ``[q, v, f]`` (a drive lag of time constant ``tau`` [s]), plus a constant
    disturbance acceleration ``d`` last if ``disturbance``; the input is the commanded acceleration held over the
    period. Returns ``(A, B)`` with ``B`` of shape (n, 1).
    """
    lag = tau > 0
    n = (3 if lag else 2) + (1 if disturbance else 0)
    a = np.zeros((n, n))
    b = np.zeros((n, 1))
    a[0, 1] = 1.0
    if lag:
        a[1, 2] = 1.0
        a[2, 2] = -1.0 / tau
        b[2, 0] = 1.0 / tau
    else:
        b[1, 0] = 1.0
    if disturbance:
        a[1, n - 1] = 1.0
    return zoh(a, b, period)


def continuous_poles(natural_frequency_hz: float, n: int, *, damping: float = 0.8,
                     extra_hz: float | None = None) -> np.ndarray:
    """A pattern of ``n`` distinct continuous poles [rad/s] at about ``natural_frequency_hz``: a pair of damping
    ``damping``, then real poles (the first at ``extra_hz`` if given), each 15 % faster than the last."""
    w = 2.0 * np.pi * natural_frequency_hz
    poles = [complex(-damping * w, w * np.sqrt(1 - damping**2)), complex(-damping * w, -w * np.sqrt(1 - damping**2))]
    speed = 2.0 * np.pi * extra_hz if extra_hz is not None else 1.3 * w
    while len(poles) < n:
        poles.append(complex(-speed, 0.0))
        speed *= 1.15
    return np.array(poles[:n])


def place_siso(a: np.ndarray, b: np.ndarray, poles) -> np.ndarray:
    """The state feedback ``K`` (n,) that puts the eigenvalues of ``a - b K`` at ``poles`` (n, complex ones in
    conjugate pairs), for one input ``b`` (n, 1): Ackermann's formula ``K = e_n^T W^-1 p(a)``, ``W`` the
    controllability matrix and ``p`` the polynomial with those roots (unique for one input, so scipy's
    ``place_poles`` gives the same ``K`` to rounding; this one sums in an order that is the same on every CPU).

    Raises:
        np.linalg.LinAlgError: ``(a, b)`` is not controllable.
    """
    n = a.shape[0]
    coef = [1.0 + 0j]
    for p in poles:  # the monic polynomial's coefficients, highest power first
        coef = [c - p * prev for c, prev in zip([*coef, 0j], [0j, *coef], strict=True)]
    if np.abs(np.imag(coef)).max() > 1e-9 * np.abs(coef).max():
        raise ValueError(f"place_siso: the poles {poles!r} are not closed under conjugation")
    ctrb = np.empty((n, n))
    col = np.asarray(b, dtype=float)[:, 0]
    for i in range(n):
        ctrb[:, i] = col
        col = la.matmul(a, col)
    p_of_a = np.zeros((n, n))
    for c in coef:  # Horner: p(a) = ((a + c1) a + c2) a ...
        p_of_a = la.matmul(p_of_a, a) + float(np.real(c)) * np.eye(n)
    last = la.solve(ctrb.T, np.eye(n)[-1])  # e_n^T W^-1 as a column
    return la.matmul(last, p_of_a)


@dataclass(frozen=True)
class HardwareModel:
    """The linear models of a hardware's parts (:meth:`~vgt7sim.control.hardware_info.PartInfo.linearize`), each a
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


def hardware_model(info: HardwareInfo, period: float, substeps: int | None) -> HardwareModel:
    """The linear models of the parts of ``info`` at the control ``period`` [s] and ``substeps`` plant sub-steps per
    period (None: the stages that act in the sub-steps are left to the plant's model, :func:`joint_plant`)."""
    sensor, per_period, per_substep, missing = None, [], [], []
    for part in info.parts:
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
        a = [cmd[i][None, :] for i in range(n)]
        for st, sl in zip(hw.period_stages, s_per, strict=True):
            for i, j in enumerate(joints):
                sys, x = st[j], s[sl[i]]
                a[i], out[sl[i]] = la.matmul(sys.C, x) + la.matmul(sys.D, a[i]), la.matmul(sys.A, x) + la.matmul(sys.B, a[i])
        if plant is not None:
            if g is not None:
                a = list(la.matmul(g, np.vstack(a))[:, None, :])
            for i, (ap, bp) in enumerate(plant):
                out[s_p[i]] = la.matmul(ap, s[s_p[i]]) + la.matmul(bp, a[i])
            return out, u
        xs = [[s[sl[i]] for i in range(n)] for sl in s_sub]
        out[s_q], out[s_v] = _sub_steps(a, s[s_q], s[s_v], xs, hw.substep_stages, joints, substeps, h, k_imp, g)
        for k, sl in enumerate(s_sub):
            for i in range(n):
                out[sl[i]] = xs[k][i]
        return out, u

    a_cl = step(np.eye(big_n), None)[0]
    if n != 1:
        return a_cl, None
    cols, u = step(np.hstack([np.eye(big_n), np.zeros((big_n, 1))]),
                   np.hstack([np.zeros((1, big_n)), np.ones((1, 1))]))
    return a_cl, LinearJoint(cols[:, :big_n], cols[:, big_n:], u[:, :big_n], u[:, big_n:])


def _sub_steps(a: list[np.ndarray], q: np.ndarray, v: np.ndarray, xs: list[list[np.ndarray]], stages, joints,
               substeps: int, h: float, k_imp: np.ndarray | None, g: np.ndarray | None = None,
               ) -> tuple[np.ndarray, np.ndarray]:
    """The joints over one period of ``substeps`` semi-implicit Euler steps, the held command ``a`` passing the
    sub-step stages (their states ``xs`` updated in place) in each, then the plant's gain ``g``: the joints' ``(q,
    v)`` at its end."""
    for _ in range(substeps):
        f = list(a)
        for k, st in enumerate(stages):
            for i, j in enumerate(joints):
                sys, x = st[j], xs[k][i]
                f[i], xs[k][i] = la.matmul(sys.C, x) + la.matmul(sys.D, f[i]), la.matmul(sys.A, x) + la.matmul(sys.B, f[i])
        v = v + h * (np.vstack(f) if g is None else la.matmul(g, np.vstack(f)))
        if k_imp is not None:
            v = la.matmul(k_imp, v)
        q = q + h * v
    return q, v


def loop_systems(ctl: LinearJoint, info: HardwareInfo, joint: int, period: float, *,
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


def response(sys: LinearJoint, z: np.ndarray) -> np.ndarray:
    """The frequency response of a single-input single-output system at the points ``z``: ``C (zI - A)^-1 B + D``
    (one batched complex solve, as the real system ``[[Re, -Im], [Im, Re]]`` of :func:`vgt7sim.linalg.solve`)."""
    z = np.asarray(z, dtype=complex)
    n = sys.states
    eye = np.eye(n)
    a = np.empty((len(z), 2 * n, 2 * n))
    a[:, :n, :n] = a[:, n:, n:] = z.real[:, None, None] * eye - sys.A
    a[:, :n, n:] = -z.imag[:, None, None] * eye
    a[:, n:, :n] = z.imag[:, None, None] * eye
    rhs = np.zeros((len(z), 2 * n))
    rhs[:, :n] = sys.B[:, 0]
    x = la.solve(a, rhs[..., None])[..., 0]
    c = sys.C[0]
    return (la.matmul(x[:, :n], c) + 1j * la.matmul(x[:, n:], c)) + sys.D[0, 0]


def margins(open_loop: LinearJoint, period: float, points: int = 4000) -> tuple[float, float, float]:
    """Gain margin [dB], phase margin [deg] and gain crossover [Hz] of ``L = -G`` (``G``: the open loop, whose
    output closes onto its input), on a log grid from 0.01 Hz to half the control rate."""
    nyq = 0.5 / period
    f = np.geomspace(1e-2, nyq * (1 - 1e-9), points)
    big_l = -response(open_loop, np.exp(2j * np.pi * f * period))
    mag = np.abs(big_l)
    phase = np.unwrap(np.angle(big_l))
    gm, pm, fc = math.inf, math.inf, math.nan
    above = mag > 1.0
    for i in np.flatnonzero(above[:-1] != above[1:]):  # gain crossovers
        t = (0.0 - np.log(mag[i])) / (np.log(mag[i + 1]) - np.log(mag[i]))
        ph = phase[i] + t * (phase[i + 1] - phase[i])
        margin = ((math.degrees(ph) + 360.0) % 360.0) - 180.0  # 180 deg + the phase, wrapped to (-180, 180]
        if abs(margin) < abs(pm) or math.isinf(pm):
            pm, fc = margin, float(f[i] + t * (f[i + 1] - f[i]))
    wrapped = (phase + np.pi) / (2 * np.pi)  # integer crossings: phase = -180 deg (mod 360)
    cross = np.floor(wrapped)
    for i in np.flatnonzero(cross[:-1] != cross[1:]):  # phase crossovers
        t = (cross[i + 1] if cross[i + 1] > cross[i] else cross[i]) - wrapped[i]
        t = t / (wrapped[i + 1] - wrapped[i])
        m = mag[i] * (mag[i + 1] / mag[i]) ** t
        if m < 1.0:  # how far the gain may grow (a crossover above 1: how far it may shrink, not reported)
            gm = min(gm, -20.0 * math.log10(m))
    return gm, pm, fc
