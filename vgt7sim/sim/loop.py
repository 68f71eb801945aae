"""The closed loop: the MuJoCo plant, the hardware, the controller at the control rate with zero-order hold, and
the task's force on the tool.

Timing of one control step k (t_k = k T): the sensor measures q, q-dot from the plant's true joints; the controller
computes its command from that measurement and the desired motion; the actuator turns the command into the force
applied over [t_k, t_k+1); the task's force model gives the force on the tool (plant side, unknown to the
controller); the plant steps T with both held. The loop knows nothing about files or plots (architecture).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control.base import Action, Observation
from vgt7sim.errors import (
    AssemblyError,
    ControllerError,
    DivergenceError,
    HardwareError,
    ParameterError,
    TaskError,
    guarded,
)
from vgt7sim.params import Params
from vgt7sim.planning.planner import JointPlan
from vgt7sim.sim.plant import Plant
from vgt7sim.sim.spec import Resolved, RunSpec, controller_model, make_controller
from vgt7sim.tasks.base import ToolForce


class PlantTip:
    """The plant's tool tip as a task's force model sees it (:class:`~vgt7sim.tasks.base.TipState`), read on
    access."""

    __slots__ = ("_plant",)

    def __init__(self, plant: Plant) -> None:
        self._plant = plant

    @property
    def position(self) -> np.ndarray:
        return self._plant.tip

    @property
    def velocity(self) -> np.ndarray:
        return self._plant.tip_velocity

    @property
    def rotation(self) -> np.ndarray:
        return self._plant.tip_rotation


class Step(NamedTuple):
    """One control step: what the controller saw and returned, the force applied (with drives in MuJoCo: its mean
    over the period), the force on the tool and, with drives, which actuators' limits bound in the period."""

    observation: Observation
    action: Action
    applied: np.ndarray
    tool: ToolForce | None
    at_limit: np.ndarray | None = None


@dataclass(frozen=True)
class LoopState:
    """A snapshot of a :class:`ClosedLoop` (:meth:`ClosedLoop.get_state`): the sample index, the plant's state, the
    state of the loop's random sources and copies of its hardware and force model."""

    k: int
    plant: np.ndarray
    force_rng: dict
    sensor_rng: dict
    parts: tuple


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


class ClosedLoop:
    """Plant, hardware, controller, desired motion and the task's forces, advanced one control step at a time.

    Args:
        spec: the run.
        plan: the desired joint plan at the control rate.

    The controller receives read-only views of its measurements and of the plan: a controller that writes into its
    observation gets an error, and the sensor's state and the plan that other runs share stay as they were.
    """

    def __init__(self, spec: RunSpec, plan: JointPlan) -> None:
        self.spec = spec
        self.resolved: Resolved = spec.validate()
        rate = 1.0 / spec.settings.control_period
        if abs(plan.rate_hz - rate) > 1e-9 * rate:
            raise ParameterError(f"plan sampled at {plan.rate_hz} Hz, the control rate is {rate} Hz")
        self.plan = plan
        self._q, self._qd, self._qdd, self._r = (_read_only(x) for x in (plan.q, plan.qd, plan.qdd, plan.r))
        self._seeds = np.random.SeedSequence(spec.seed).spawn(3)  # the forces, the controller, the sensor
        self.model = controller_model(spec)
        hardware = self.resolved.hardware
        attrs = hardware.mjcf_attributes()
        if attrs is None and getattr(hardware.actuator, "substep", None) is not None:
            attrs = [{} for _ in range(7)]  # a stage acts in the sub-steps: the plant records the force it applies
        self.plant = Plant(spec.plant_params or Params.nominal(), spec.settings, actuators=attrs,
                           joints=hardware.mjcf_joint_attributes())
        self.tip = PlantTip(self.plant)
        drive = hardware.info().transmission
        self._motor_side = getattr(drive, "encoder", "leg") == "motor"  # encoders on the motors' side of the screws
        params = spec.plant_params or Params.nominal()
        margin = spec.settings.runaway_joint_margin * (params.upper - params.lower)
        self._q_lo, self._q_hi = params.lower - margin, params.upper + margin
        self._q_mid, self._q_half = 0.5 * (self._q_lo + self._q_hi), 0.5 * (self._q_hi - self._q_lo)
        self._last = len(plan) - 1
        self._max_err2 = spec.settings.runaway_tip_error ** 2
        believed = np.asarray(self.model.params.encoder_offset)
        self._zero = believed if believed.any() else None  # the model's encoder offsets, subtracted from readings
        # the run starts where the controller reads the plan's first sample: the true joints differ from it by the
        # encoders' true offsets less those the model believes (Params.encoder_offset)
        self._start_shift = believed - np.asarray(self.resolved.hardware.encoder_offset)
        self.reset()

    def reset(self) -> None:
        """Start the run again: the plant at rest at the plan's first sample, fresh random sources, a new
        controller, the hardware and the force model reset."""
        res = self.resolved
        self.plant.reset(self.plan.q[0] + self._start_shift if self._start_shift.any() else self.plan.q[0])
        self.k = 0
        self._observed: tuple[int, Observation] | None = None
        self.force_rng = np.random.default_rng(self._seeds[0])
        self.sensor_rng = np.random.default_rng(self._seeds[2])
        self.controller = make_controller(self.spec, self.model, np.random.default_rng(self._seeds[1]))
        self.sensor = copy.deepcopy(res.hardware.sensor)
        self.actuator = copy.deepcopy(res.hardware.actuator)
        self.sensor.reset(self.sensor_rng)
        self.actuator.reset()
        self._wire_actuator()
        self.force_model = res.task.force_model()
        self.forces_on = bool(self.spec.forces) and self.force_model is not None
        make = getattr(res.task, "supervisor", None)
        self.supervisor = make(self.model, self.spec.settings.control_period) if (
            self.forces_on and callable(make)) else None
        self._stop_t: float | None = None  # when the supervisor stopped the plan's clock (None: it runs)

    # -- the plan's clock: as planned until a task's supervisor stops it ------------------------------------------

    def plan_time(self, t: float) -> float:
        """Where along the plan the reference is at loop time ``t`` [s]: ``t`` until the supervisor stops the feed,
        then slowing smoothly to a hold over its ``stop_time``."""
        if self._stop_t is None:
            return t
        tr = self.supervisor.stop_time
        u = min(t - self._stop_t, tr)
        x = u / tr
        return self._stop_t + u - tr * (x**3 - 0.5 * x**4)

    def _rate(self, t: float) -> tuple[float, float]:
        """The plan clock's rate [-] and its derivative [1/s] at loop time ``t``."""
        if self._stop_t is None:
            return 1.0, 0.0
        tr = self.supervisor.stop_time
        x = min((t - self._stop_t) / tr, 1.0)
        return 1.0 - (3 * x**2 - 2 * x**3), -(6 * x - 6 * x**2) / tr

    def desired(self, k: int, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(q, q-dot, q-ddot, r)`` desired at sample k (loop time ``t``): the plan's samples, or with the clock
        stopped the plan between its samples (cubic Hermite in q and r, linear in q-dot and q-ddot) at
        :meth:`plan_time`, its rates scaled by the clock's."""
        if self._stop_t is None:
            return self._q[k], self._qd[k], self._qdd[k], self._r[k]
        plan = self.plan
        T = self.spec.settings.control_period
        f = (self.plan_time(t) - plan.t[0]) / T
        i = min(int(math.floor(f)), self._last - 1)
        h = f - i
        h00, h10, h01, h11 = 2 * h**3 - 3 * h**2 + 1, h**3 - 2 * h**2 + h, -2 * h**3 + 3 * h**2, h**3 - h**2
        q = h00 * plan.q[i] + h10 * T * plan.qd[i] + h01 * plan.q[i + 1] + h11 * T * plan.qd[i + 1]
        r = h00 * plan.r[i] + h10 * T * plan.rd[i] + h01 * plan.r[i + 1] + h11 * T * plan.rd[i + 1]
        qd = (1 - h) * plan.qd[i] + h * plan.qd[i + 1]
        qdd = (1 - h) * plan.qdd[i] + h * plan.qdd[i + 1]
        rate, drate = self._rate(t)
        return q, qd * rate, qdd * rate * rate + qd * drate, r

    @property
    def done(self) -> bool:
        """Whether the supervisor has stopped the feed and the tool has held for its hold time (the run ends)."""
        return self._stop_t is not None and self.plant.time >= (
            self._stop_t + self.supervisor.stop_time + self.supervisor.hold_time - 1e-9)

    def get_state(self) -> LoopState:
        """A snapshot of everything a step depends on but the controller (see :class:`LoopState`)."""
        return LoopState(k=self.k, plant=self.plant.get_state(), force_rng=self.force_rng.bit_generator.state,
                         sensor_rng=self.sensor_rng.bit_generator.state,
                         parts=copy.deepcopy((self.sensor, self.actuator, self.force_model)))

    def set_state(self, state: LoopState) -> None:
        """Restore a snapshot of :meth:`get_state` (the controller is left as it is)."""
        self.k = state.k
        self._observed = None
        self.plant.set_state(state.plant)
        self.force_rng.bit_generator.state = state.force_rng
        self.sensor_rng.bit_generator.state = state.sensor_rng
        self.sensor, self.actuator, self.force_model = copy.deepcopy(state.parts)
        self._wire_actuator()

    def _wire_actuator(self) -> None:
        """Whether the actuator's stages read the joints' state, and its stages that act in the plant's
        sub-steps (:attr:`~vgt7sim.hardware.actuators.ActuatorChain.substep`)."""
        self._needs_state = bool(getattr(self.actuator, "needs_state", False))
        self._substep = getattr(self.actuator, "substep", None)

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """What the controller reads now: ``(q, q-dot)`` (7,) each, the sensor's measurement less the encoder offsets
        its model believes (``Params.encoder_offset`` of the model; a constant, so q-dot is the sensor's)."""
        plant = self.plant
        t = plant.time
        true = (plant.q_motor, plant.qd_motor) if self._motor_side else (plant.q, plant.qd)
        name = type(self.sensor).__name__
        with guarded(HardwareError, lambda: f"sensor {name}", lambda: f" at t = {t:.6f} s"):
            q, qd = self.sensor.measure(t, *true)
            q, qd = np.asarray(q), np.asarray(qd)  # a part may return lists
        for label, v in (("q", q), ("qd", qd)):
            if v.dtype.kind not in "iuf":  # complex, boolean, object or text: converting would drop or guess
                raise HardwareError(f"sensor {name} measured {label} of dtype {v.dtype} at t = {t:.6f} s; expected "
                                    f"real numbers [m, rad], [m/s, rad/s]")
        q, qd = q.astype(float, copy=False), qd.astype(float, copy=False)
        if not (q.shape == (7,) and qd.shape == (7,)):
            raise HardwareError(f"sensor {name} measured q of shape {q.shape} and qd of shape {qd.shape} at "
                                f"t = {t:.6f} s; expected (7,) each [m, rad], [m/s, rad/s]")
        if not math.isfinite(float(q.sum() + qd.sum())) and not (np.isfinite(q).all() and np.isfinite(qd).all()):
            bad = "q" if not np.isfinite(q).all() else "qd"
            raise HardwareError(f"sensor {name} measured a non-finite {bad} at t = {t:.6f} s: "
                                f"{np.array2string(q if bad == 'q' else qd, precision=6)}")
        return (q, qd) if self._zero is None else (q - self._zero, qd)

    def observation(self) -> Observation:
        """What the controller sees at sample k: the measured joints and the desired motion, every array read-only
        (a controller that writes into its observation gets an error: it cannot reach the sensor's, the plan's or
        the loop's state). The sensor measures once per sample: asked again before :meth:`advance`, this returns
        the same observation, and :meth:`advance` acts on it."""
        k = self.k
        if self._observed is not None and self._observed[0] == k:
            return self._observed[1]
        q, qd = self.measure()
        if self._stop_t is None:
            obs = Observation(t=self.plant.time, q=_read_only(q), qd=_read_only(qd), q_des=self._q[k],
                              qd_des=self._qd[k], qdd_des=self._qdd[k], r_des=self._r[k])
        else:
            q_des, qd_des, qdd_des, r_des = (_read_only(x) for x in self.desired(k, self.plant.time))
            obs = Observation(t=self.plant.time, q=_read_only(q), qd=_read_only(qd), q_des=q_des, qd_des=qd_des,
                              qdd_des=qdd_des, r_des=r_des)
        self._observed = (k, obs)
        return obs

    def _tool_force(self, t: float) -> ToolForce:
        """The task's force on the tool this period, checked: a (3,) finite force [N] in a ToolForce."""
        name = self.resolved.task.name
        with guarded(TaskError, lambda: f"the force model of task {name}", lambda: f" at t = {t:.6f} s"):
            tool = self.force_model(t, self.tip, self.force_rng)
        force = getattr(tool, "force", None)
        try:
            ok = isinstance(tool, ToolForce) and np.shape(force) == (3,) and math.isfinite(float(np.sum(force)))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise TaskError(f"the force model of task {name} returned {tool!r} at t = {t:.6f} s; expected a ToolForce "
                            "whose force is a finite (3,) [N]")
        return tool

    def _check_runaway(self) -> None:
        """A tip error or a joint beyond the settings' bounds is a divergence (the plant ran away), named with the
        time, as MuJoCo's own warnings are."""
        plant = self.plant
        gap = plant.tip_view - self._r[min(self.k, self._last)]
        err2 = la.dot(gap, gap)
        q = plant.q
        if err2 <= self._max_err2 and (np.abs(q - self._q_mid) <= self._q_half).all():
            return
        if not err2 <= self._max_err2:
            raise DivergenceError(f"runaway: the tip is {math.sqrt(err2) * 1e3:.1f} mm from its path, beyond "
                                  f"runaway_tip_error = {self.spec.settings.runaway_tip_error * 1e3:g} mm",
                                  time=plant.time)
        out = (q < self._q_lo) | (q > self._q_hi) | ~np.isfinite(q)
        i = int(np.flatnonzero(out)[0])
        params = self.plant.params
        raise DivergenceError(f"runaway: joint {i} at {q[i]:.6g} is beyond its limits [{params.lower[i]:.6g}, "
                              f"{params.upper[i]:.6g}] by more than runaway_joint_margin = "
                              f"{self.spec.settings.runaway_joint_margin:g} of its range", time=plant.time)

    def advance(self, controller=None) -> Step:
        """One control step from sample k (with ``controller`` instead of the run's, if given).

        Raises:
            ControllerError: the controller raised, or returned something other than an Action with a (7,) force.
            DivergenceError: non-finite forces, a measured configuration that cannot be assembled, or a runaway (the
                tip or a joint beyond the settings' bounds).
        """
        ctl = controller or self.controller
        plant = self.plant
        t = plant.time
        obs = self.observation()
        try:
            with guarded(ControllerError, lambda: f"controller {getattr(ctl, 'name', type(ctl).__name__)}",
                         lambda: f" at t = {t:.6f} s"):
                action = ctl.step(obs)
        except AssemblyError as exc:  # the measured legs left the assemblable region: the plant ran away
            raise DivergenceError(f"measured configuration cannot be assembled ({exc})", time=t) from None
        force = getattr(action, "force", None)
        if force is None or np.shape(force) != (7,):
            name = getattr(ctl, "name", type(ctl).__name__)
            got = f"force of shape {np.shape(force)}" if force is not None else f"{type(action).__name__}"
            raise ControllerError(f"controller {name} returned {got} at t = {t:.6f} s; expected an "
                                  "Action whose force has shape (7,) [N, N m]")
        try:
            if np.iscomplexobj(force):
                raise TypeError("complex")
            total = float(force.sum() if isinstance(force, np.ndarray) else np.sum(force))
        except (TypeError, ValueError):
            name = getattr(ctl, "name", type(ctl).__name__)
            raise ControllerError(f"controller {name} returned a force that is not real numbers at t = {t:.6f} s: "
                                  f"{force!r}") from None
        if not math.isfinite(total):  # a sum is finite iff every entry is (for sane magnitudes)
            raise DivergenceError(f"controller produced non-finite forces {np.asarray(force)}", time=t)
        applied = self.actuator.apply(t, force, plant.q, plant.qd) if self._needs_state else self.actuator.apply(t, force)
        if self.k == 0:
            plant.prime(applied)  # the drives start in a steady state (sim.actuators)
        if self.supervisor is not None and self._stop_t is None:
            s_t = self.plan_time(t)
            if self.supervisor.update(t, s_t, obs.q, action.diagnostics):
                self._stop_t = t + self.spec.settings.control_period  # the next reference slows from the next sample
        tool = self._tool_force(self.plan_time(t)) if self.forces_on else None
        plant.step(applied, f_tip=None if tool is None else tool.force, substep=self._substep)
        self.k += 1
        self._check_runaway()
        if plant.drives:
            return Step(obs, action, plant.applied_force, tool, plant.at_limit)
        return Step(obs, action, applied, tool)
