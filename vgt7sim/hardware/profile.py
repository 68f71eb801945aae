"""The hardware between the plant and the controller: a :class:`Hardware` profile is one sensor and one actuator (a
stage or an :class:`~vgt7sim.hardware.actuators.ActuatorChain` of stages), each a part
(:mod:`vgt7sim.hardware.part`) that steps, describes and linearises itself.

The loop (:class:`~vgt7sim.sim.loop.ClosedLoop`) measures through the sensor and acts through the actuator and
nothing else (architecture rule 8), as Drake joins a zero-order hold or a saturation to a plant: each non-ideality
is a part of its own, not a branch in the loop.

* ``ideal`` (the default): the controller reads MuJoCo's exact q and q-dot at the instant it computes, and its
  force reaches the plant at once; every run is then what it was before the hardware stage existed, bit for bit.
* ``delay``: a whole control period of computation delay.
* ``industrial``: 0.1 um linear encoders (2^20 counts per revolution on the twist), q-dot the backward difference
  of the counts, one period of delay, +-200 N on the legs (+-20 N m on the twist), a 300 Hz first-order force lag.
* ``budget``: 1 um encoders (2^16 counts per revolution), differenced q-dot, one period of delay, +-100 N (+-10 N
  m), a 100 Hz lag.

A controller knows of its hardware only what :meth:`Hardware.info` tells it through its
:class:`~vgt7sim.control.base.Setup`: every part's own description, never the plant. A profile is changed part by
part (:meth:`Hardware.with_part`, :meth:`Hardware.without`): a study's hardware factor changes a field of the part
that has it and never replaces a user's part.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from vgt7sim.errors import ParameterError
from vgt7sim.files import check_name
from vgt7sim.hardware.actuators import JOINT_ATTRIBUTES, ActuatorChain, IdealActuator, merge_mjcf_attributes
from vgt7sim.hardware.contract import HardwareInfo, PartInfo
from vgt7sim.hardware.part import Transmission, describe_part
from vgt7sim.hardware.sensors import Encoders, IdealSensor

__all__ = ["Hardware"]

def _check_sensor(name: str, sensor: object) -> None:
    if not (callable(getattr(sensor, "reset", None)) and callable(getattr(sensor, "measure", None))):
        raise ParameterError(f"hardware {name}: the sensor must have reset(rng) and measure(t, q, qd), got "
                             f"{type(sensor).__name__}")


def _check_breakaway(name: str, info: HardwareInfo) -> None:
    """A drive's dry friction must be below its force limit: otherwise no command moves the joint."""
    coulomb = getattr(info.transmission, "coulomb", None)
    if coulomb is None:
        return
    limit = np.asarray(info.force_limit, dtype=float)
    stuck = np.flatnonzero(np.asarray(coulomb, dtype=float) >= limit)
    if stuck.size:
        j = int(stuck[0])
        unit = "N m" if j == 6 else "N"
        raise ParameterError(f"hardware {name}: the drive's dry friction {coulomb[j]:g} {unit} on joint {j} is not below "
                             f"its force limit {limit[j]:g} {unit}: no command could move it; expected a friction below "
                             "the limit")


@dataclass(frozen=True)
class Hardware:
    """A hardware profile: the sensor and the actuator between the plant and the controller, and the transmission in
    the joints.

    The loop copies the parts at the start of each run, so one profile serves any number of runs.

    Attributes:
        name: the profile's name (run labels carry it when it is not ``ideal``, and summaries record it).
        sensor: a :class:`~vgt7sim.hardware.part.Sensor` (or any object with ``reset(rng)`` and ``measure``).
        actuator: an :class:`~vgt7sim.hardware.part.ActuatorStage` or an
            :class:`~vgt7sim.hardware.actuators.ActuatorChain` of them (a lone stage is held as a chain of one).
        transmission: a :class:`~vgt7sim.hardware.part.Transmission` (the drive train, realised in MuJoCo on the
            joints), or None (rigid joints). A transmission given among the actuator's stages is taken out of the
            chain and put here.
    """

    name: str = "ideal"
    sensor: object = field(default_factory=IdealSensor)
    actuator: object = field(default_factory=IdealActuator)
    transmission: object = None

    def __post_init__(self) -> None:
        check_name("hardware", self.name)
        _check_sensor(self.name, self.sensor)
        act = self.actuator
        if isinstance(act, Transmission):
            act = ActuatorChain(())
        if not (callable(getattr(act, "reset", None)) and callable(getattr(act, "apply", None))):
            raise ParameterError(f"hardware {self.name}: the actuator must have reset() and apply(t, command, q, qd), "
                                 f"got {type(act).__name__}")
        if not isinstance(act, ActuatorChain | IdealActuator):
            act = ActuatorChain((act,))
        given = [p for p in (act.parts if isinstance(act, ActuatorChain) else ()) if isinstance(p, Transmission)]
        given += [self.actuator] if isinstance(self.actuator, Transmission) else []
        if given:
            if len(given) > 1 or self.transmission is not None:
                raise ParameterError(f"hardware {self.name}: one transmission at most, got "
                                     f"{[*given, *([self.transmission] if self.transmission is not None else [])]!r}")
            object.__setattr__(self, "transmission", given[0])
            stages = tuple(p for p in act.parts if not isinstance(p, Transmission)) \
                if isinstance(act, ActuatorChain) else ()
            act = ActuatorChain(stages) if stages else IdealActuator()
        object.__setattr__(self, "actuator", act)
        if self.transmission is not None and not isinstance(self.transmission, Transmission):
            raise ParameterError(f"hardware {self.name}: the transmission must be a vgt7sim.hardware.Transmission, "
                                 f"got {type(self.transmission).__name__}")
        parts = [(self.sensor, "sensor"), *((s, "actuator") for s in self.stages)]
        for part, role in parts + ([(self.transmission, "transmission")] if self.transmission is not None else []):
            info = describe_part(part, role)
            if info is not None and info.role != role:
                raise ParameterError(f"hardware {self.name}: {type(part).__name__} describes itself as a "
                                     f"{info.role}, but it is the profile's {role}")
        _check_breakaway(self.name, self.info())

    @property
    def ideal(self) -> bool:
        """Both parts ideal (and no transmission): the run records no measured series (they equal the true ones)."""
        return isinstance(self.sensor, IdealSensor) and isinstance(self.actuator, IdealActuator) \
            and self.transmission is None

    @property
    def stages(self) -> tuple:
        """The actuator's stages, in the order they act (none for the ideal actuator)."""
        return self.actuator.parts if isinstance(self.actuator, ActuatorChain) else ()

    @property
    def encoder_offset(self) -> tuple[float, ...]:
        """The true zero offsets of the sensor's encoders (7,) [m, rad]: each reads its joint plus this (the plant's
        truth: a controller is never told it, :attr:`HardwareInfo.believed_offset`)."""
        off = getattr(self.sensor, "offset", None)
        return (0.0,) * 7 if off is None else tuple(float(x) for x in np.broadcast_to(off, (7,)))

    def info(self, *, believed_offset=None) -> HardwareInfo:
        """What a controller may know of this hardware: every part's own description (the sensor's first, then
        the stages' in order), and the offsets its model believes (none unless given)."""
        parts: list[PartInfo] = []
        sensor = describe_part(self.sensor, "sensor")
        if sensor is not None:
            parts.append(sensor)
        for stage in self.stages:
            info = describe_part(stage, "actuator")
            if info is not None:
                parts.append(info)
        if self.transmission is not None:
            info = describe_part(self.transmission, "transmission")
            if info is not None:
                parts.append(info)
        off = (0.0,) * 7 if believed_offset is None else tuple(float(x) for x in believed_offset)
        return HardwareInfo(name=self.name, parts=tuple(parts), believed_offset=off)

    def mjcf_attributes(self) -> list[dict[str, str]] | None:
        """The MJCF attributes of the seven actuators that the actuator's stages realise in MuJoCo (None: none)."""
        return merge_mjcf_attributes(self.stages)

    def mjcf_joint_attributes(self) -> list[dict[str, float]] | None:
        """The attributes of the seven actuated joints that the transmission realises in MuJoCo (a drive's
        ``armature``, ``frictionloss``, added ``damping``, its screw's give; a stage that declares some: added up),
        None: none."""
        merged: list[dict[str, float]] | None = None
        for stage in (*self.stages, *([self.transmission] if self.transmission is not None else [])):
            fn = getattr(stage, "mjcf_joint_attributes", None)
            attrs = fn() if callable(fn) else None
            if attrs is None:
                continue
            if len(attrs) != 7 or any(set(a) - JOINT_ATTRIBUTES for a in attrs):
                raise ParameterError(f"actuator stage {stage!r}: mjcf_joint_attributes() must give 7 dicts of "
                                     f"{', '.join(sorted(JOINT_ATTRIBUTES))}, got {attrs!r:.120}")
            merged = merged or [{} for _ in range(7)]
            for m, a in zip(merged, attrs, strict=True):
                for k, v in a.items():
                    if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                        raise ParameterError(f"actuator stage {stage!r}: joint attribute {k} = {v!r} must be a finite "
                                             "number >= 0")
                    m[k] = m.get(k, 0.0) + float(v)
        return None if merged is None or not any(merged) else merged

    def describe(self) -> dict[str, str]:
        """For the run's summary: the profile's name and its parts."""
        out = {"name": self.name, "sensor": repr(self.sensor), "actuator": repr(self.actuator)}
        if self.transmission is not None:
            out["transmission"] = repr(self.transmission)
        return out

    # ------------------------------------------------------------------ changing parts
    def renamed(self, name: str) -> Hardware:
        return dataclasses.replace(self, name=name)

    def with_sensor(self, sensor: object) -> Hardware:
        """The profile with another sensor."""
        return dataclasses.replace(self, sensor=sensor)

    def with_encoder_offset(self, offset) -> Hardware:
        """The profile whose encoders read each joint plus ``offset`` (7,) [m, rad] (an ideal sensor becomes exact
        encoders with these offsets; a sensor of one's own must have an ``offset`` field)."""
        try:
            offset = np.array(np.broadcast_to(np.asarray(offset, dtype=float), (7,)))
        except (TypeError, ValueError):
            raise ParameterError(f"hardware {self.name}: encoder offsets must be a number or 7 numbers [m, rad], got "
                                 f"{offset!r}") from None
        if isinstance(self.sensor, IdealSensor):
            return self.with_sensor(Encoders(offset=offset))
        if not hasattr(self.sensor, "offset"):
            raise ParameterError(f"hardware {self.name}: its sensor {type(self.sensor).__name__} has no offset field")
        return self.changed_part(self.sensor, offset=offset)

    def find(self, cls: type) -> object | None:
        """The first part (the sensor, then the stages, then the transmission) that is a ``cls``."""
        return next((p for p in (self.sensor, *self.stages, self.transmission) if isinstance(p, cls)), None)

    def with_part(self, old: object | None, new: object, *, at: int | None = None) -> Hardware:
        """The profile with the part ``old`` (the sensor, a stage or the transmission, by identity) replaced by
        ``new``; ``old`` None: ``new`` inserted as a stage at index ``at`` (None: last), or a transmission set."""
        if old is not None and old is self.sensor:
            return self.with_sensor(new)
        if (old is not None and old is self.transmission) or (old is None and isinstance(new, Transmission)):
            return dataclasses.replace(self, transmission=new)
        stages = list(self.stages)
        if old is None:
            stages.insert(len(stages) if at is None else at, new)
        else:
            i = next((k for k, s in enumerate(stages) if s is old), None)
            if i is None:
                raise ParameterError(f"hardware {self.name} has no part {old!r}")
            stages[i] = new
        return dataclasses.replace(self, actuator=ActuatorChain(tuple(stages)))

    def without(self, stage: object) -> Hardware:
        """The profile without the stage ``stage`` or its transmission (by identity); the ideal actuator when no
        stage is left."""
        if stage is not None and stage is self.transmission:
            return dataclasses.replace(self, transmission=None)
        if not any(s is stage for s in self.stages):
            raise ParameterError(f"hardware {self.name} has no stage {stage!r}; its stages: {self.actuator!r}")
        stages = tuple(s for s in self.stages if s is not stage)
        return dataclasses.replace(self, actuator=ActuatorChain(stages) if stages else IdealActuator())

    def changed_part(self, part: object, **fields) -> Hardware:
        """The profile with some fields of one of its parts changed (``dataclasses.replace``: its checks run)."""
        if not dataclasses.is_dataclass(part):
            raise ParameterError(f"hardware {self.name}: part {type(part).__name__} is not a dataclass; its fields "
                                 f"{', '.join(fields)} cannot be changed")
        names = {f.name for f in dataclasses.fields(part) if f.init}
        unknown = sorted(set(fields) - names)
        if unknown:
            raise ParameterError(f"hardware {self.name}: part {type(part).__name__} has no field {unknown[0]!r}; "
                                 f"its fields: {', '.join(sorted(names))}")
        return self.with_part(part, dataclasses.replace(part, **fields))
