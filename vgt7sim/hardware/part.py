"""The contract of a hardware part: a :class:`Sensor` (the plant's true joints to what the controller reads) or an
:class:`ActuatorStage` (the controller's command to what reaches the plant), each described once, in the part.

A part, shipped or a user's own, is a small class (a dataclass is easiest) that overrides what it has to say:

* **step**: ``Sensor.measure(t, q, qd)`` once per control period; ``ActuatorStage.apply(t, command, q, qd)`` once
  per period (``acts = "period"``, in the loop) or in every plant sub-step (``acts = "substep"``), seeing the true
  state of the seven joints it drives (``q``, ``qd`` (7,) [m, rad], [m/s, rad/s]): a DC motor's back-EMF, a dry
  friction, a current loop can be written as a stage;
* ``describe()``: what a controller may know of the part, a :class:`~vgt7sim.hardware.contract.PartInfo` of
  its own fields (the single source of a controller's ``Setup.hardware``; nothing is dropped);
* ``linearize(period, substeps)``: the part's own discrete-time linear model, from its description (the formula
  lives in the description class, so that a controller designing from its ``Setup`` and the analysis composing the
  loop use the same one); None: no linear model, and ``vgt7sim analyze`` says so;
* ``mjcf_attributes()``: for a stage that MuJoCo realises inside its sub-steps, the attributes of the seven
  actuators (``forcerange``, ``dyntype`` ...).

``options`` declares the keys a hardware file may give the part (``kind = "FILE.py:Class"``), typed as a
controller's options are (:class:`~vgt7sim.control.base.Option`); the part is built as ``Class(**options)``.
Anchors: Drake's system blocks (each owns its update, parameters and linearisation), dm_control's wrappers,
mjlab's actuator classes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vgt7sim.errors import ParameterError
from vgt7sim.hardware.contract import ACTS, PartInfo
from vgt7sim.lti import LinearJoint
from vgt7sim.options import Option

__all__ = ["ActuatorStage", "Sensor", "Transmission", "Undescribed", "describe_part", "per_joint", "positive_per_joint"]


@dataclass(frozen=True)
class Undescribed(PartInfo):
    """The description of a part that says nothing of itself (its class name only): no linear model."""

    kind: str = "part"  # type: ignore[misc]
    role: str = "actuator"  # type: ignore[misc]
    acts: str = "period"  # type: ignore[misc]


class _Part:
    """What every part has: a name, its options, a description and its linear model (defaults: nothing known)."""

    #: The keys a hardware file may set (name -> Option), passed to the constructor (or to ``from_options``).
    options: ClassVar[Mapping[str, Option]] = {}
    #: A shipped part's name in a hardware file (``[[actuator.stage]] kind = "force-lag"``; a user's part is named by
    #: ``FILE.py:Class``): :func:`vgt7sim.hardware.files.shipped_kinds` finds every part of ``vgt7sim.hardware``
    #: that declares one.
    kind: ClassVar[str | None] = None
    role: ClassVar[str] = "actuator"
    acts: ClassVar[str] = "period"

    def describe(self) -> PartInfo | None:
        """What a controller may know of the part (default: its class name only, no linear model)."""
        return Undescribed(kind=type(self).__name__, role=self.role, acts=self.acts)

    def linearize(self, period: float, substeps: int) -> tuple[LinearJoint, ...] | None:
        """The part's linear model: its description's (:meth:`PartInfo.linearize`)."""
        info = self.describe()
        return None if info is None else info.linearize(period, substeps)


class Sensor(_Part):
    """A sensor part: what the controller observes of the plant's actuated joints.

    ``reset(rng)`` starts a run (``rng``: the run's own random source for the sensor, seeded); ``measure`` is called
    once per control period with the time [s] and the plant's true q, q-dot (7,) and returns the measured ones.
    """

    role: ClassVar[str] = "sensor"

    def reset(self, rng: np.random.Generator) -> None:
        """Start a run (default: nothing to reset)."""

    def measure(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError


class ActuatorStage(_Part):
    """An actuator stage: what it passes on of its command.

    ``reset()`` starts a run; ``apply(t, command, q, qd)`` returns the stage's output (7,) [N, N m] for its command
    (7,), with the true joints ``q``, ``qd`` (7,) it acts on; once per control period (``acts = "period"``) or in
    every plant sub-step (``acts = "substep"``). A stage that MuJoCo realises declares ``mjcf_attributes()`` and
    passes its command on. ``uses_state = False`` tells the loop that the stage ignores ``q`` and ``qd`` (they are
    then not read for it).
    """

    uses_state: ClassVar[bool] = True

    def reset(self) -> None:
        """Start a run (default: nothing to reset)."""

    def apply(self, t: float, command: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return command

    def mjcf_attributes(self) -> list[dict[str, str]] | None:
        """The MJCF attributes of the seven actuators that MuJoCo realises for this stage (None: none)."""
        return None


class Transmission(_Part):
    """A transmission part: the drive train in the actuated joints themselves, which MuJoCo realises from the joints'
    attributes (``mjcf_joint_attributes()``: seven dicts of ``armature``, ``frictionloss``, ``damping`` and the
    screw's ``screw_stiffness``, ``screw_damping``). It has no place in the signal chain (its effect is in the plant,
    which every analysis takes from the plant's model); its description says what it adds to a model's terms
    (:meth:`~vgt7sim.hardware.drive.DriveInfo.model_terms`) and where a compliant joint is read (``encoder``)."""

    role: ClassVar[str] = "transmission"
    acts: ClassVar[str] = "substep"

    def reset(self) -> None:
        """Start a run (default: nothing to reset)."""

    def mjcf_joint_attributes(self) -> list[dict[str, float]]:
        raise NotImplementedError


def describe_part(part: object, role: str) -> PartInfo | None:
    """A part's description: its ``describe()``, or (a part without one) its class name only."""
    fn = getattr(part, "describe", None)
    if callable(fn):
        info = fn()
        if info is not None and not isinstance(info, PartInfo):
            raise ParameterError(f"hardware part {type(part).__name__}: describe() must return a PartInfo (or None), "
                                 f"got {type(info).__name__}")
        if info is not None and info.acts not in ACTS:
            raise ParameterError(f"hardware part {type(part).__name__}: acts must be one of {', '.join(ACTS)}, got "
                                 f"{info.acts!r}")
        declared = getattr(part, "acts", None)
        if info is not None and declared is not None and declared != info.acts:
            raise ParameterError(f"hardware part {type(part).__name__}: it acts {declared!r} but its description "
                                 f"{type(info).__name__} says {info.acts!r}; expected one value for both")
        if info is not None and info.role != role:
            raise ParameterError(f"hardware part {type(part).__name__}: it is a {role} but its description "
                                 f"{type(info).__name__} says role {info.role!r}; expected {role!r}")
        return info
    return Undescribed(kind=type(part).__name__, role=role, acts=str(getattr(part, "acts", "period")))


def per_joint(name: str, value, *, allow_inf: bool = False) -> np.ndarray:
    """A (7,) array of finite numbers >= 0 from a scalar or 7 values, else a named error."""
    try:
        arr = np.array(np.broadcast_to(np.asarray(value, dtype=float), (7,)))
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number or 7 numbers, got {value!r}") from None
    ok = (arr >= 0) & (np.isfinite(arr) | (allow_inf & np.isposinf(arr)))
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise ParameterError(f"{name}[{i}] = {float(arr[i])!r} must be a finite number >= 0")
    return arr


def positive_per_joint(name: str, value, unit: str, inf_means: str) -> np.ndarray:
    """A (7,) array of numbers > 0 (inf allowed) from a scalar or 7 values, else a named error."""
    arr = per_joint(name, value, allow_inf=True)
    if (arr <= 0).any():
        i = int(np.flatnonzero(arr <= 0)[0])
        raise ParameterError(f"{name}[{i}] = {float(arr[i])!r} must be > 0 [{unit}] (inf: {inf_means})")
    return arr
