"""A disturbance observer that knows its hardware (``dob-hw``): computed-force control with an extended-state
observer of each joint, designed for the delay, the drive lag, the encoders and the force limits its ``Setup``
names.

Why ``dob`` fails on real hardware: its time-delay estimate ``(q-dot_k - q-dot_k-1) / T - q-ddot_cmd_k-1`` assumes
that the last command acted over the last period at once and that q-dot is measured. A computation delay, a force
lag or a differenced velocity breaks that assumption, and the observer feeds its own command changes back as a
disturbance, which diverges (``vgt7sim analyze`` predicts it).

``dob-hw`` models what its hardware does instead. Per joint, under computed force the plant is
``q'' = f + d``, ``tau f' = a - f`` (``tau``: the drive lag, 0 for none), ``d`` a constant disturbance
acceleration, ``a`` the commanded acceleration applied D periods after it was computed
(:func:`~vgt7sim.lti.joint_plant`, exact under the zero-order hold). Each period it

1. **estimates** ``[q, v, f, d]`` from the measured positions (a steady-state Kalman filter in current form: white
   acceleration that no one can predict and should not be chased, a disturbance that drifts, the encoders' count
   as measurement noise), driving its model with the acceleration actually applied over the last period: the
   command of D periods before, as clipped at the force limits, not the one computed now. A velocity the sensor
   estimates is not used (differenced from encoder counts it is the mean of the last period, half a period late);
   a true one is measured too;
2. **predicts** the state D periods ahead, at the time its command will act, from the commands already on their
   way (a Smith predictor);
3. **commands** ``a = a_r - d_hat + tau j_r - K [q - q_r, v - v_r, f - f_r]`` at that time, ``K`` placing the
   tracking poles at about ``natural_frequency_hz`` (the lag's own pole kept where it is fast), the reference
   extrapolated D periods ahead along the plan (``j_r``: its jerk), and ``F = M a + C`` from its model;
4. **respects the limits**: the force is brought within the hardware's limits and the motors' torque-speed line
   (option ``saturation``: each joint clipped alone, or the 7-bound QP that keeps the tip's acceleration,
   :mod:`vgt7sim.control.saturation`), and the acceleration of the force sent is what it remembers as applied (no
   wind-up, no disturbance invented by the clamp).

It knows its hardware only from ``setup.hardware`` (architecture rule 8), never from the plant. On ideal hardware
(no delay, no lag, exact joints) it is the same design with D = 0 and tau = 0.
"""

from __future__ import annotations

import copy
import warnings
from collections import deque
from typing import ClassVar

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control import kernels
from vgt7sim.control.base import Action, Diagnostic, HardwareInfo, Observation, Setup
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.saturation import SATURATION_MODES, box_qp, task_weight
from vgt7sim.errors import ParameterError, Vgt7Warning
from vgt7sim.hardware.limits import DriveLimits
from vgt7sim.lti import (
    CONVENTION_MS,
    LinearJoint,
    continuous_poles,
    dare,
    joint_plant,
    lag_bandwidth_hz,
    linear_map,
    loop_systems,
    margins,
    peak_sensitivity,
    place_siso,
)
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.options import Option, within

#: The tracking frequencies [Hz] the design tries, fastest first, and the margins it keeps on the linear model of its
#: loop (:func:`~vgt7sim.lti.loop_systems`, one joint alone). One joint alone is not the robot: the legs'
#: viscous friction, which the force compensates at a velocity D periods old, couples the joints. Under two periods
#: of delay with a true velocity the 60 Hz and 50 Hz designs, with 2.7 and 3.1 dB on a joint alone, diverge at about
#: 248 Hz, as the coupled analysis (:func:`vgt7sim.analysis.stability.coupled_loop`) predicts; every design with
#: 3.4 dB or more held (``experiments/stability_check.py``).
TRACKING_FREQUENCIES_HZ = (60.0, 50.0, 40.0, 30.0, 20.0)
MIN_GAIN_MARGIN_DB = 3.3
MIN_PHASE_MARGIN_DEG = 15.0
#: The margin rules the design may keep (option ``margins``): ``dob-hw`` (its own: the margins above, the frequencies
#: above) and ``convention`` (the motion-control convention: a peak sensitivity of at most 2 on each joint's loop,
#: a gain margin of 6.0 dB and 29 deg of phase; the frequencies below 20 Hz tried too).
MARGIN_RULES = ("dob-hw", "convention")
CONVENTION_FREQUENCIES_HZ = TRACKING_FREQUENCIES_HZ + (15.0, 12.0, 10.0, 8.0, 6.0, 5.0)
CONVENTION_SLACK = 0.98
#: The other defaults, chosen with ``experiments/hardware_study.py``.
DEFAULT_ACCELERATION_NOISE = 1.0
DEFAULT_DRIFT = 1.0
#: The least position noise the observer assumes [m, rad]: a floor for its Kalman design, which with exact joints
#: would cancel the zero at z = -1 of the sampled double integrator, with a huge gain near half the control rate
#: that the plant's unmodelled dynamics (the loops' constraint compliance, the sub-steps) turn into a divergence.
NOISE_FLOOR = 1e-7


def _positive(x: object) -> str | None:
    return None if x > 0 else "must be > 0"  # type: ignore[operator]


class ObserverGroup:
    """The joints that share one design (one drive lag), and their observer and tracking matrices: dob-hw's design
    block (a variant of dob-hw, such as ``examples/controllers/lqg.py:JointLqg``, builds on it)."""

    def __init__(self, joints: np.ndarray, tau: float, period: float, delay: int, fn_hz: float, noise: dict) -> None:
        self.fn_hz, self.drift = fn_hz, noise["drift"]
        self.joints, self.tau, self.delay = joints, tau, delay
        self.lag = tau > 0
        a, b = joint_plant(tau, period, disturbance=True)
        self.A, self.B = a, b[:, 0]
        n = a.shape[0]
        self.n = n
        # the observer: the steady-state Kalman gain (current form) of white acceleration (unpredictable: not to
        # be chased), a drifting disturbance (to be cancelled) and the encoders' quantization
        g = joint_plant(0.0, period)[1][:, 0]  # [T^2 / 2, T]: one period of unit acceleration
        gw = np.zeros(n)
        gw[:2] = g
        gd = np.zeros(n)
        gd[-1] = 1.0
        q = noise["acceleration"] ** 2 * np.outer(gw, gw) + noise["drift"] ** 2 * np.outer(gd, gd)
        self.velocity = noise["velocity"]
        c = np.eye(n)[:2] if self.velocity else np.eye(n)[:1]
        r = np.diag([noise["position"] ** 2, noise["rate"] ** 2][: c.shape[0]])
        p = dare(a.T, c.T, q + 1e-30 * np.eye(n), r)
        self.L = la.matmul(la.matmul(p, c.T), la.inv(la.matmul(la.matmul(c, p), c.T) + r))  # (n, outputs)
        self.C = c
        ac, bc = joint_plant(tau, period)
        lag_hz = lag_bandwidth_hz(tau) if self.lag else None
        extra = max(lag_hz, 1.5 * fn_hz) if lag_hz else None
        z_ctl = np.exp(continuous_poles(fn_hz, ac.shape[0], extra_hz=extra) * period)
        self.K = place_siso(ac, bc, z_ctl)
        # prediction over the delay: x_k+D = A^D x_k + sum_j A^(D-1-j) B a_k+j
        self.AD = la.matrix_power(a, delay)
        self.AB = [la.matmul(la.matrix_power(a, delay - 1 - j), self.B) for j in range(delay)]

    def predict(self, x: np.ndarray, queued: list[np.ndarray]) -> np.ndarray:
        """The state D periods ahead (n, g) from ``x`` (n, g) and the accelerations on their way (D of (g,))."""
        out = la.matmul(self.AD, x)
        for ab, a in zip(self.AB, queued, strict=True):
            out = out + ab[:, None] * a[None, :]
        return out

    def linear(self, output: str = "command") -> LinearJoint:
        """This design as a linear state space (input the measured ``[q, q-dot]``, output the commanded
        acceleration, the desired motion zero, the limits not reached): states the estimate, the applied
        acceleration of the last period and the D on their way. ``output="velocity"``: the velocity estimate its
        force's C is evaluated at instead (the analysis' friction coupling)."""
        n, dly = self.n, self.delay

        def step(s: np.ndarray, y: np.ndarray):
            x, queued = s[:n], list(s[n:])
            x = la.matmul(self.A, x) + self.B * queued[0]
            innov = np.array([y[0] - x[0]]) if not self.velocity else np.array([y[0] - x[0], y[1] - x[1]])
            x = x + la.matmul(self.L, innov)
            pred = self.predict(x[:, None], [np.array([a]) for a in queued[1:]])[:, 0]
            u = self.law(pred, 0.0, 0.0, 0.0, 0.0)
            return np.concatenate([x, queued[1:], [u]]), np.array([u if output == "command" else x[1]])

        return linear_map(step, n + dly + 1, 2)

    def law(self, pred: np.ndarray, q_r, v_r, a_r, j_r) -> np.ndarray:
        """The commanded acceleration (g,) from the predicted state (n, g) and the reference there."""
        d = pred[-1]
        err = [pred[0] - q_r, pred[1] - v_r]
        ff = a_r - d
        if self.lag:
            err.append(pred[2] - ff)
            ff = ff + self.tau * j_r
        return ff - sum(k * e for k, e in zip(self.K, err, strict=True))


def _keeps(rule: str, open_loop: LinearJoint, period: float) -> bool:
    """Whether a joint's loop keeps the margin ``rule`` (:data:`MARGIN_RULES`)."""
    if rule == "convention":
        # 2 % below the convention's bound: the design's loop is sampled exactly, the plant's in MuJoCo's sub-steps
        # (analyze's), which moves the peak by about 0.3 %
        return peak_sensitivity(open_loop, period) <= CONVENTION_SLACK * CONVENTION_MS
    gm, pm, _ = margins(open_loop, period, points=600)
    return gm >= MIN_GAIN_MARGIN_DB and pm >= MIN_PHASE_MARGIN_DEG


def _design(info: HardwareInfo, joints: np.ndarray, tau: float, period: float, delay: int, fn: float | None,
            noise: dict, rule: str = "dob-hw", fastest: tuple[float, ...] = ()) -> ObserverGroup:
    """The design of a group of joints: at ``fn``, or (None) at the fastest tracking frequency whose loop keeps the
    margin ``rule``: dob-hw's own (:data:`MIN_GAIN_MARGIN_DB` and :data:`MIN_PHASE_MARGIN_DEG`, over
    :data:`TRACKING_FREQUENCIES_HZ`) or the convention (a peak sensitivity of at most 2, over
    :data:`CONVENTION_FREQUENCIES_HZ`), ``fastest`` tried before them; the slowest if none does."""
    key = (info, tuple(joints.tolist()), tau, period, delay, fn, tuple(sorted(noise.items())), rule, fastest)
    try:
        group = _DESIGNS.get(key)
    except TypeError:  # a user's part described with unhashable fields: designed afresh, not kept
        key, group = None, None
    if group is None:
        tried = fastest + (CONVENTION_FREQUENCIES_HZ if rule == "convention" else TRACKING_FREQUENCIES_HZ)
        for f in (fn,) if fn is not None else tried:
            try:
                group = ObserverGroup(joints, tau, period, delay, f, noise)
            except (np.linalg.LinAlgError, ValueError, OverflowError, FloatingPointError) as exc:
                raise ParameterError(f"controller dob-hw: its observer cannot be designed at {f:g} Hz for this "
                                     f"hardware and noise model ({', '.join(f'{k} {v:g}' for k, v in noise.items())}): "
                                     f"{type(exc).__name__}: {exc}") from None
            if fn is not None:
                break
            _, open_loop = loop_systems(group.linear(), info, int(joints[0]), period)
            if _keeps(rule, open_loop, period):
                break
        else:
            if rule == "convention":  # the user asked for it: say where it is not met
                ms = peak_sensitivity(loop_systems(group.linear(), info, int(joints[0]), period)[1], period)
                warnings.warn(f"controller dob-hw: no tracking frequency down to {tried[-1]:g} Hz keeps the "
                              f"convention (peak sensitivity <= {CONVENTION_MS:g}) on joints {joints.tolist()} of "
                              f"{info.name}: {ms:.2f} at {tried[-1]:g} Hz, which it uses (the observer's own "
                              "bandwidth, set by its noise model, bounds it)", Vgt7Warning, stacklevel=4)
        if key is not None:
            _DESIGNS[key] = group
    return copy.copy(group)


_DESIGNS: dict = {}


def _packed(groups: list[ObserverGroup], delay: int) -> tuple | None:
    """The groups' matrices per joint for :func:`vgt7sim.control.kernels.observer_period` (None where a group is
    not dob-hw's own ``ObserverGroup``, whose period the kernel repeats)."""
    if any(type(g) is not ObserverGroup or g.n > 4 or g.L.shape[1] > 2 or len(g.K) != g.n - 1 for g in groups):
        return None
    a, b, lgain, k, ad = np.zeros((7, 4, 4)), np.zeros((7, 4)), np.zeros((7, 4, 2)), np.zeros((7, 3)), np.zeros((7, 4, 4))
    ab, n = np.zeros((7, max(delay, 1), 4)), np.zeros(7, dtype=np.int64)
    lag, vel, tau = np.zeros(7, dtype=bool), np.zeros(7, dtype=bool), np.zeros(7)
    for g in groups:
        m = g.n
        for j in g.joints:
            a[j, :m, :m], b[j, :m], ad[j, :m, :m] = g.A, g.B, g.AD
            lgain[j, :m, :g.L.shape[1]], k[j, :len(g.K)] = g.L, g.K
            for i, row in enumerate(g.AB):
                ab[j, i, :m] = row
            n[j], lag[j], vel[j], tau[j] = m, g.lag, g.velocity, g.tau
    return a, b, lgain, k, ad, ab, n, lag, vel, tau


class HardwareObserverControl(ComputedForceControl):
    """CFC with an extended-state observer and a predictor designed for the run's hardware (module docstring).

    Options: ``natural_frequency_hz`` (the tracking poles); ``margins`` (the rule that chooses them when it is not
    given: dob-hw's own or the motion-control convention); ``acceleration_noise`` and ``disturbance_drift`` (the
    observer's noise model: how much of the unexplained acceleration is white, not to be chased, and how fast the
    disturbance to cancel drifts); ``saturation`` (what a command beyond the limits becomes).
    """

    name = "dob-hw"
    #: Whether a period runs as one compiled call (:func:`vgt7sim.control.kernels.observer_period`) where the
    #: groups are dob-hw's own; False: the per-group Python reference (the same bits, tested).
    compiled_period: ClassVar[bool] = True
    #: The tracking frequencies [Hz] tried before :data:`TRACKING_FREQUENCIES_HZ` (none for dob-hw).
    faster_tracking_hz: ClassVar[tuple[float, ...]] = ()
    diagnostics: ClassVar[dict[str, Diagnostic]] = {
        "disturbance": Diagnostic(shape=(7,), unit="m/s^2, rad/s^2"),
        "saturated": Diagnostic(dtype="bool", default=False),
    }
    options: ClassVar[dict[str, Option]] = {
        "natural_frequency_hz": Option(None, (float,), "Hz",
                                       "tracking poles, a pair of damping 0.8 at this frequency (None: the fastest "
                                       "of 60, 50, 40, 30, 20 Hz that keeps the margins on its hardware)",
                                       nullable=True, check=_positive),
        "acceleration_noise": Option(DEFAULT_ACCELERATION_NOISE, (float,), "m/s^2",
                                     "RMS of the unpredictable acceleration, redrawn every period",
                                     check=within(1e-6, 1e6)),
        "disturbance_drift": Option(DEFAULT_DRIFT, (float,), "m/s^2",
                                    "RMS change per period of the disturbance to cancel", check=within(1e-6, 1e6)),
        "margins": Option("dob-hw", (str,), "", "the margin rule the design keeps when it chooses its tracking "
                          "frequency: 'dob-hw' (3.3 dB and 15 deg on each joint's loop) or 'convention' (a peak "
                          "sensitivity of at most 2: 6 dB and 29 deg)", choices=MARGIN_RULES),
        "saturation": Option("clip", (str,), "", "what a command beyond the drives' limits (the force limits, the "
                             "motors' torque-speed line at the estimated speed) becomes: 'clip' (each joint's force "
                             "clipped alone) or 'task' (the forces within the limits nearest the command in the tip's "
                             "acceleration, then the joints': a 7-bound QP, control/saturation.py)",
                             choices=SATURATION_MODES),
        "noise_floor": Option(NOISE_FLOOR, (float,), "m, rad",
                              "the least position noise the observer assumes (its robustness at high frequency)",
                              check=within(1e-12, 1e-2)),
    }

    def __init__(self, model: DynamicsModel, period: float, setup: Setup) -> None:
        super().__init__(model, period, setup)
        hw = setup.hardware
        fn = self.opts["natural_frequency_hz"]
        nyquist = 0.5 / self.period
        if fn is not None and fn * 1.6 >= nyquist:
            raise ParameterError(f"controller {self.name}: option natural_frequency_hz = {fn:g} Hz is too fast for "
                                 f"the control rate (its poles must stay below {nyquist / 1.6:.0f} Hz)")
        self.delay = int(hw.delay_periods)
        self.limits = DriveLimits.of(hw)
        self.groups = [_design(hw, joints, tau, self.period, self.delay, fn, noise, self.opts["margins"],
                               self.faster_tracking_hz) for joints, tau, noise in self.noise_models()]
        self._zero = np.zeros((7, 7))
        self.reset()

    def noise_models(self) -> list[tuple[np.ndarray, float, dict]]:
        """The groups of joints that share one design, each ``(joints, lag time constant, noise model)``: here the
        joints with the same lag and the same count share the options' acceleration noise and drift."""
        hw = self.setup.hardware
        pos_noise = np.sqrt(hw.position_variance)  # a count's uniform error and the noise
        taus = np.asarray(hw.lag_time_constant, dtype=float)
        out = []
        for key in sorted({(float(t), float(p)) for t, p in zip(taus, pos_noise, strict=True)}):
            joints = np.flatnonzero((taus == key[0]) & (pos_noise == key[1]))
            out.append((joints, key[0], self.measurement_noise(key[1]) | {
                "acceleration": self.opts["acceleration_noise"], "drift": self.opts["disturbance_drift"]}))
        return out

    def measurement_noise(self, position: float) -> dict:
        """The measurement's part of a noise model: the position's (at least the option ``noise_floor``), the rate's,
        and whether the velocity is measured."""
        return {"position": max(position, self.opts["noise_floor"]), "rate": self.opts["noise_floor"] / self.period,
                "velocity": self.setup.hardware.velocity == "true"}

    def reset(self) -> None:
        self._x: list[np.ndarray] | None = None  # the reference path's state, per group (n, joints)
        self._X = np.zeros((7, 4))  # the compiled path's, per joint
        self._packed_groups: list | None = None
        self._started = False
        self._queued: deque = deque()
        self._a_prev: np.ndarray | None = None

    def _compiled(self) -> tuple | None:
        """The groups packed for the compiled period (None: the reference path), packed again when a variant has
        replaced them after this class's design (dob-kf's common pace, a user's groups)."""
        if self._packed_groups is not self.groups:
            self._packed, self._packed_groups = _packed(self.groups, self.delay), self.groups
        return self._packed if self.compiled_period else None

    def estimate(self, row: int) -> np.ndarray:
        """Each joint's current estimate of state ``row`` (0: position, 1: velocity) (7,)."""
        if self._compiled() is not None:
            return self._X[:, row].copy()
        out = np.empty(7)
        for g, x in zip(self.groups, self._x, strict=True):
            out[g.joints] = x[row]
        return out

    def _period_reference(self, first, applied, y, v, queued, q_r, v_r, a_r, jerk):
        """The observer, the predictor and the law per group (the reference of :func:`kernels.observer_period`)."""
        if first:
            self._x = []
            for g in self.groups:
                x = np.zeros((g.n, len(g.joints)))
                x[0] = y[g.joints]
                self._x.append(x)
        else:
            for i, g in enumerate(self.groups):
                j = g.joints
                x = la.matmul(g.A, self._x[i]) + g.B[:, None] * applied[None, j]
                innov = (y[j] - x[0])[None, :] if not g.velocity else np.stack([y[j] - x[0], v[j] - x[1]])
                self._x[i] = x + la.matmul(g.L, innov)
        u, v_now, dist = np.empty(7), np.empty(7), np.empty(7)
        for i, g in enumerate(self.groups):
            j = g.joints
            pred = g.predict(self._x[i], [a[j] for a in queued])
            u[j] = g.law(pred, q_r[j], v_r[j], a_r[j], jerk[j])
            v_now[j] = self._x[i][1]
            dist[j] = self._x[i][-1]
        return u, v_now, dist

    def step(self, obs: Observation) -> Action:
        """Estimate, predict over the delay, command, clip."""
        y = np.asarray(obs.q, dtype=float)
        first = not self._started
        self._started = True
        applied = None if first else self._queued.popleft()
        a_d = np.asarray(obs.qdd_des, dtype=float)
        jerk = np.zeros(7) if self._a_prev is None else (a_d - self._a_prev) / self.period
        self._a_prev = a_d
        h = self.delay * self.period
        q_r = obs.q_des + h * obs.qd_des + 0.5 * h * h * a_d
        v_r = obs.qd_des + h * a_d
        a_r = a_d + h * jerk
        queued = list(self._queued) if not first else [np.zeros(7)] * self.delay
        v = np.asarray(obs.qd, dtype=float)
        packed = self._compiled()
        if packed is not None:  # the same arithmetic in one compiled call
            u, v_now, dist = np.empty(7), np.empty(7), np.empty(7)
            kernels.observer_period(first, *packed, self._X, np.zeros(7) if first else applied, y, v,
                                    np.array(queued).reshape(len(queued), 7), np.asarray(q_r, dtype=float),
                                    np.asarray(v_r, dtype=float), a_r, jerk, u, v_now, dist)
        else:
            u, v_now, dist = self._period_reference(first, applied, y, v, queued, q_r, v_r, a_r, jerk)
        force, _ = self.law(y, v_now, obs.q_des, obs.qd_des, u, self._zero, self._zero)
        expected = self.expected_tool_force(obs, y)
        if expected is not None:
            force = force + expected
        lo, hi = self.limits.interval(v_now)
        saturated = bool(np.any((force < lo) | (force > hi)))
        if saturated:
            terms = self.model.terms(y, v_now, check=False)
            if self.opts["saturation"] == "task":
                sent = box_qp(task_weight(terms.mass_matrix, terms.tip_jacobian), force, lo, hi)
            else:
                sent = np.clip(force, lo, hi)
            u = u + la.solve(terms.mass_matrix, sent - force)
            force = sent
        if first:
            self._queued.extend(u.copy() for _ in range(self.delay))  # the hardware starts primed with it
        self._queued.append(u)
        return Action(force=force, diagnostics={"disturbance": dist, "saturated": saturated})

    def expected_tool_force(self, obs: Observation, q: np.ndarray) -> np.ndarray | None:
        """The actuator forces (7,) that carry the tool force the controller expects this period, added to its
        command (the disturbance estimate then holds what is left); None here: dob-hw expects none and estimates it
        all."""
        return None

    def linear_joint(self, joint: int) -> LinearJoint:
        """The controller of one joint as a linear state space, input ``[q, q-dot]`` measured, output the commanded
        acceleration, the desired motion zero and the limits not reached (for :mod:`vgt7sim.analysis`)."""
        return next(g for g in self.groups if joint in g.joints).linear()

    def linear_variants(self) -> dict[str, object]:
        return {"": self.linear_joint}

    def linear_velocity_used(self, joint: int) -> tuple[np.ndarray, np.ndarray]:
        """``(Cv, Dv)``: the velocity its force's C is evaluated at, ``Cv x + Dv y`` in :meth:`linear_joint`'s state
        and input (its own estimate, not the measured velocity)."""
        lin = next(g for g in self.groups if joint in g.joints).linear("velocity")
        return lin.C[0], lin.D[0]
