"""Actuator parts: a computation delay (in the loop) and the drives' force limits and first-order lag (in MuJoCo).

* :class:`ComputationDelay`: the command computed from the measurement at t_k reaches the actuators at
  t_k+D (a whole number D of control periods).
* :class:`ForceLimit`: each actuator delivers at most ``limit`` [N for a leg, N m for the twist]; MuJoCo's
  ``forcerange`` clamps the force inside every sub-step.
* :class:`ForceLag`: each actuator's force follows its command through a first-order lag of bandwidth
  ``bandwidth_hz``, ``tau F' = F_cmd - F``; MuJoCo's ``dyntype="filterexact"`` integrates it exactly in every
  plant sub-step, so the lag acts within the control period, not as its mean.

The limits and the lag are written into the MJCF of the run's plant (:meth:`mjcf_attributes`), since MuJoCo
models them where they act; the plant then reports the force it applied, averaged over each period, and whether a
limit bound in it. Each is an :class:`~vgt7sim.hardware.part.ActuatorStage`: it describes itself (a
:class:`~vgt7sim.hardware.contract.PartInfo` of its fields) and its linear model is in that description
(the delay a shift register at the control rate; the limit the identity, below it; the lag ``f+ = r f + (1 - r) a``
in every sub-step of ``h``, ``r = exp(-h / tau)``, its output the force at the sub-step's start, as
``filterexact`` applies it). :class:`ActuatorChain` joins stages in order: those acting once per period first,
then those acting in every sub-step (in the plant, or in MuJoCo from their attributes).

Every run starts in a steady state: before t = 0 the hardware has been applying the controller's first command
(:meth:`ComputationDelay.apply` fills its queue with it; the plant's lag state starts at it), so a run measures
how the hardware follows the path, not how it starts from zero force.
"""

from __future__ import annotations

import inspect
import math
from collections import deque
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from vgt7sim.errors import HardwareError, ParameterError, guarded
from vgt7sim.hardware.contract import PartInfo
from vgt7sim.hardware.part import ActuatorStage, Transmission, positive_per_joint
from vgt7sim.lti import LinearJoint, delay_line, lag_step, lag_time_constant, static
from vgt7sim.options import Option, within
from vgt7sim.params import legs_and_twist

#: The attributes of the actuated joints a stage may set in MuJoCo (a drive's reflected inertia, dry friction and
#: added viscous friction; :meth:`~vgt7sim.hardware.profile.Hardware.mjcf_joint_attributes`).
JOINT_ATTRIBUTES = frozenset({"armature", "frictionloss", "damping", "screw_stiffness", "screw_damping"})
#: The longest computation delay [control periods]: the loop's linear model holds seven states per period of it.
MAX_DELAY_PERIODS = 100
#: The slowest force lag a drive may have [Hz]: below it the force never follows a command within a run.
MIN_LAG_HZ = 1.0
#: The MJCF attributes of an actuator whose applied force the plant computes in closed form (the limits and the
#: first-order lag); any other that :data:`RECORDED_ATTRIBUTES` names, the plant reads from MuJoCo in every sub-step.
CLOSED_FORM_ATTRIBUTES = frozenset({"forcelimited", "forcerange", "dyntype", "dynprm"})
#: Every MJCF attribute of an actuator that a stage may set: the plant records the force MuJoCo applies for them.
RECORDED_ATTRIBUTES = CLOSED_FORM_ATTRIBUTES | frozenset({"gaintype", "gainprm", "biastype", "biasprm", "ctrllimited",
                                                          "ctrlrange", "actlimited", "actrange", "actearly"})


@dataclass(frozen=True)
class IdealActuator(ActuatorStage):
    """The command, applied at once and in full (nothing to describe)."""

    uses_state: ClassVar[bool] = False

    def apply(self, t: float, command: np.ndarray, q: np.ndarray | None = None,
              qd: np.ndarray | None = None) -> np.ndarray:
        return command

    def describe(self) -> None:
        return None


@dataclass(frozen=True)
class DelayInfo(PartInfo):
    """A computation delay of ``delay_periods`` whole control periods."""

    kind: ClassVar[str] = "computation-delay"
    linear_exact: ClassVar[bool] = True
    delay_periods: int = 1

    def linearize(self, period: float, substeps: int) -> tuple[LinearJoint, ...]:
        """A shift register of D states: the output is the command of D periods before."""
        return (delay_line(self.delay_periods),) * 7


@dataclass(frozen=True)
class LimitInfo(PartInfo):
    """The most force each actuator delivers, ``force_limit`` (7,) [N, N m] (inf: unlimited)."""

    kind: ClassVar[str] = "force-limit"
    acts: ClassVar[str] = "substep"
    force_limit: tuple[float, ...] = (math.inf,) * 7

    def linearize(self, period: float, substeps: int) -> tuple[LinearJoint, ...]:
        """Below its limit, the identity (a limit bounds a runaway, it cannot stabilise one)."""
        return (static(1.0),) * 7


@dataclass(frozen=True)
class LagInfo(PartInfo):
    """Each actuator's first-order force lag, ``lag_time_constant`` (7,) [s] (0: none)."""

    kind: ClassVar[str] = "force-lag"
    acts: ClassVar[str] = "substep"
    linear_exact: ClassVar[bool] = True
    lag_time_constant: tuple[float, ...] = (0.0,) * 7

    def linearize(self, period: float, substeps: int) -> tuple[LinearJoint, ...]:
        """Per sub-step of ``h = period / substeps``: ``f+ = r f + (1 - r) a``, ``r = exp(-h / tau)``, the output
        the force at the sub-step's start (MuJoCo's ``filterexact``); no state where there is no lag."""
        return tuple(lag_step(tau, period / substeps) for tau in self.lag_time_constant)


@dataclass
class ComputationDelay(ActuatorStage):
    """A whole number of control periods between a measurement and the force computed from it reaching the plant.

    The command of period k is applied over period k + ``periods``; before the first command arrives the actuators
    apply the first command (the run starts in a steady state).

    Attributes:
        periods: the delay [control periods], an integer >= 1.
    """

    periods: int = 1
    uses_state: ClassVar[bool] = False
    kind: ClassVar[str] = "computation-delay"
    options: ClassVar[dict[str, Option]] = {
        "delay_periods": Option(1, (int,), "control periods", "whole control periods of computation delay",
                                check=within(1, MAX_DELAY_PERIODS)),
    }
    _queue: deque = field(default_factory=deque, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.periods, bool) or not isinstance(self.periods, int | np.integer) or not (
                1 <= self.periods <= MAX_DELAY_PERIODS):
            raise ParameterError(f"computation delay must be an integer in [1, {MAX_DELAY_PERIODS}] [control periods] "
                                 f"(the analysis and dob-hw's design hold 7 states a period of it), got {self.periods!r}")
        self.periods = int(self.periods)
        self.reset()

    def reset(self) -> None:
        self._queue = deque()

    def apply(self, t: float, command: np.ndarray, q: np.ndarray | None = None,
              qd: np.ndarray | None = None) -> np.ndarray:
        command = np.array(command, dtype=float)
        if not self._queue:
            self._queue.extend(command.copy() for _ in range(self.periods))
        self._queue.append(command)
        return self._queue.popleft()

    @classmethod
    def from_options(cls, delay_periods: int) -> ComputationDelay:
        return cls(delay_periods)

    def describe(self) -> DelayInfo:
        return DelayInfo(delay_periods=self.periods)


@dataclass(frozen=True)
class ForceLimit(ActuatorStage):
    """The most force each actuator delivers (MuJoCo's ``forcerange``, inside every sub-step).

    Attributes:
        limit: per actuator (7,) (or one number) [N for a leg, N m for the twist]; ``inf``: unlimited.
    """

    limit: np.ndarray
    acts: ClassVar[str] = "substep"
    kind: ClassVar[str] = "force-limit"
    options: ClassVar[dict[str, Option]] = {
        "leg_force_limit_N": Option(math.inf, (float,), "N", "most force of a leg", check=within(1e-300, 1e9)),
        "twist_torque_limit_Nm": Option(math.inf, (float,), "N m", "most twist torque", check=within(1e-300, 1e9)),
    }

    @classmethod
    def from_options(cls, leg_force_limit_N: float, twist_torque_limit_Nm: float) -> ForceLimit:
        return cls(legs_and_twist(leg_force_limit_N, twist_torque_limit_Nm))

    def __post_init__(self) -> None:
        object.__setattr__(self, "limit", positive_per_joint("force limit", self.limit, "N, N m", "unlimited"))

    def mjcf_attributes(self) -> list[dict[str, str]]:
        return [{} if math.isinf(x) else {"forcelimited": "true", "forcerange": f"{-x!r} {x!r}"} for x in self.limit.tolist()]

    def describe(self) -> LimitInfo:
        return LimitInfo(force_limit=tuple(self.limit.tolist()))

    def __repr__(self) -> str:
        return "ForceLimit([" + ", ".join(f"{x:g}" for x in self.limit) + "])"


@dataclass(frozen=True)
class ForceLag(ActuatorStage):
    """A first-order lag from each actuator's command to its force, ``tau F' = F_cmd - F``, ``tau = 1 / (2 pi f)``
    (MuJoCo's ``dyntype="filterexact"``, integrated exactly in every sub-step).

    Attributes:
        bandwidth_hz: per actuator (7,) (or one number) [Hz]; ``inf``: no lag.
    """

    bandwidth_hz: np.ndarray
    acts: ClassVar[str] = "substep"
    kind: ClassVar[str] = "force-lag"
    options: ClassVar[dict[str, Option]] = {
        "leg_lag_hz": Option(math.inf, (float,), "Hz", "first-order force lag bandwidth of a leg",
                             check=within(MIN_LAG_HZ, 1e9)),
        "twist_lag_hz": Option(math.inf, (float,), "Hz", "first-order torque lag bandwidth of the twist",
                               check=within(MIN_LAG_HZ, 1e9)),
    }

    @classmethod
    def from_options(cls, leg_lag_hz: float, twist_lag_hz: float) -> ForceLag:
        return cls(legs_and_twist(leg_lag_hz, twist_lag_hz))

    def __post_init__(self) -> None:
        object.__setattr__(self, "bandwidth_hz", positive_per_joint("force lag bandwidth", self.bandwidth_hz, "Hz",
                                                                    "no lag"))
        slow = self.bandwidth_hz < MIN_LAG_HZ
        if slow.any():
            raise ParameterError(f"force lag bandwidth {self.bandwidth_hz[slow][0]:g} Hz is below {MIN_LAG_HZ:g} Hz "
                                 f"(a time constant over {lag_time_constant(MIN_LAG_HZ):.2g} s): no drive a control loop "
                                 "can act through; expected a bandwidth >= 1 Hz, or inf for no lag")

    @property
    def time_constant(self) -> np.ndarray:
        """tau per actuator (7,) [s] (0: no lag)."""
        return np.array([lag_time_constant(f) for f in self.bandwidth_hz.tolist()])

    def mjcf_attributes(self) -> list[dict[str, str]]:
        return [{} if tau == 0 else {"dyntype": "filterexact", "dynprm": f"{tau!r}"} for tau in self.time_constant.tolist()]

    def describe(self) -> LagInfo:
        return LagInfo(lag_time_constant=tuple(self.time_constant.tolist()))

    def __repr__(self) -> str:
        return "ForceLag([" + ", ".join(f"{x:g}" for x in self.bandwidth_hz) + "] Hz)"


def _takes_state(part: object) -> bool:
    """Whether ``part.apply`` takes the joints' state (``apply(t, command, q, qd)``), not only ``(t, command)``."""
    try:
        inspect.signature(part.apply).bind(0.0, None, None, None)
    except TypeError:
        return False
    except ValueError:  # a builtin whose signature cannot be read: the current contract
        return True
    return True


@dataclass
class ActuatorChain:
    """Actuator stages applied in order (each one's output is the next one's command): those that act once per
    control period (``acts = "period"``, in the loop) first, then those that act in every plant sub-step
    (``acts = "substep"``: in the plant, or in MuJoCo from their MJCF attributes).

    Attributes:
        parts: the stages, e.g. ``(ComputationDelay(1), ForceLimit(200), ForceLag(300))``.
    """

    parts: tuple

    def __post_init__(self) -> None:
        self.parts = tuple(self.parts)
        seen_substep = None
        for p in self.parts:
            if isinstance(p, Transmission):  # a drive given among the stages: the profile holds it as its transmission
                continue
            if not (callable(getattr(p, "reset", None)) and callable(getattr(p, "apply", None))):
                raise ParameterError(f"an actuator stage must have reset() and apply(t, command, q, qd), got {p!r}")
            acts = getattr(p, "acts", "period")
            if acts not in ("period", "substep"):
                raise ParameterError(f"actuator stage {p!r}: acts must be 'period' or 'substep', got {acts!r}")
            if acts == "substep":
                seen_substep = p
            elif seen_substep is not None:
                raise ParameterError(f"actuator stage {p!r} acts once per control period and cannot follow "
                                     f"{seen_substep!r}, which acts in every plant sub-step")
        stages = [p for p in self.parts if not isinstance(p, Transmission)]
        self._per_period = [p for p in stages if getattr(p, "acts", "period") == "period"]
        self._state = [_takes_state(p) for p in self._per_period]
        self.needs_state = any(s and getattr(p, "uses_state", True) for p, s in zip(self._per_period, self._state,
                                                                                     strict=True))
        self._in_plant = [p for p in stages if getattr(p, "acts", "period") == "substep"
                          and not (callable(getattr(p, "mjcf_attributes", None)) and p.mjcf_attributes() is not None)]

    def reset(self) -> None:
        for p in self.parts:
            p.reset()

    def apply(self, t: float, command: np.ndarray, q: np.ndarray | None = None,
              qd: np.ndarray | None = None) -> np.ndarray:
        """The stages that act once per period, in order (the others act in the plant); a stage's own error is named
        (:class:`~vgt7sim.errors.HardwareError`)."""
        for p, state in zip(self._per_period, self._state, strict=True):
            with guarded(HardwareError, lambda p=p: f"actuator stage {type(p).__name__}", lambda: f" at t = {t:.6f} s"):
                command = p.apply(t, command, q, qd) if state else p.apply(t, command)
            command = _checked(p, command, t, "")
        return command

    @property
    def substep(self):
        """The stages that act in every plant sub-step in the plant's own code (not MuJoCo's), as one function
        ``(t, command, q, qd) -> force`` for :meth:`~vgt7sim.sim.plant.Plant.step`; None: there is none."""
        if not self._in_plant:
            return None
        stages = self._in_plant

        def substep(t: float, command: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            for p in stages:
                with guarded(HardwareError, lambda p=p: f"actuator stage {type(p).__name__}",
                             lambda: f" in the sub-step at t = {t:.6f} s"):
                    command = p.apply(t, command, q, qd)
                command = _checked(p, command, t, " in the sub-step")
            return command

        # one shipped motor stage alone: the plant may run its sub-steps compiled (vgt7sim.sim.mjstep)
        only = stages[0] if len(stages) == 1 else None
        substep.motor = only.compiled_substep() if hasattr(only, "compiled_substep") else None
        return substep

    def mjcf_attributes(self) -> list[dict[str, str]] | None:
        return merge_mjcf_attributes(self.parts)

    def __repr__(self) -> str:
        return " -> ".join(repr(p) for p in self.parts)


def _checked(part, force, t: float, where: str) -> np.ndarray:
    """A stage's output as 7 finite floats, or a :class:`~vgt7sim.errors.HardwareError` naming the stage, the time
    and what it returned (a stage may return a list; complex, boolean or text values are refused, not cast)."""
    name = type(part).__name__
    f = np.asarray(force)
    if f.dtype.kind not in "iuf" or f.shape != (7,):
        raise HardwareError(f"actuator stage {name} returned {f.dtype} of shape {f.shape}{where} at t = {t:.6f} s; "
                            "expected 7 real forces [N, N m]")
    f = f.astype(float, copy=False)
    if not np.isfinite(f).all():
        raise HardwareError(f"actuator stage {name} returned a non-finite force{where} at t = {t:.6f} s: "
                            f"{np.array2string(f, precision=6)}")
    return f


def merge_mjcf_attributes(parts) -> list[dict[str, str]] | None:
    """The MJCF attributes of the seven actuators that ``parts`` declare, merged (None: none declares any)."""
    merged: list[dict[str, str]] | None = None
    for p in parts:
        attrs = p.mjcf_attributes() if callable(getattr(p, "mjcf_attributes", None)) else None
        if attrs is None:
            continue
        if len(attrs) != 7:
            raise ParameterError(f"actuator part {p!r} declares MJCF attributes for {len(attrs)} actuators, not 7")
        merged = [{} for _ in range(7)] if merged is None else merged
        for m, a in zip(merged, attrs, strict=True):
            for key, value in a.items():
                if key not in RECORDED_ATTRIBUTES:
                    raise ParameterError(f"actuator stage {p!r} sets the MJCF attribute {key!r}, whose applied force "
                                         "the plant cannot record; it records: " + ", ".join(sorted(RECORDED_ATTRIBUTES)))
                if not isinstance(value, str) or any(c in value for c in '<>&"'):
                    raise ParameterError(f"actuator stage {p!r}: MJCF attribute {key} = {value!r} must be a string "
                                         "without <, >, & or quotes")
            clash = set(m) & set(a)
            if clash:
                raise ParameterError(f"two actuator parts both set the MJCF attribute {sorted(clash)[0]!r}")
            m.update(a)
    return None if merged is None or not any(merged) else merged
