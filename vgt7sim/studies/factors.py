"""Model-mismatch factors: named perturbations of a :class:`~vgt7sim.Params` or of the hardware.

Each parameter factor maps a *level* (in the factor's unit) to a perturbed copy of the parameters. Level
0 is always the nominal value, exactly. Applied to the plant, the perturbed ``Params`` is
compiled into the MuJoCo model at load time (the MJCF files on disk stay nominal); applied to
the controller, it changes the planner's kinematics and the dynamics model.

A hardware factor (``target == "hardware"``: encoder resolution, computation delay, force lag, force limit,
velocity filter) maps a level to a changed hardware profile: it changes a field of the part that has it
(:meth:`~vgt7sim.hardware.profile.Hardware.changed_part`), and a user's part is changed, never replaced. Applied to the
plant, the robot's hardware changes and the controller is told the study's profile; applied to the model, the
controller is told the changed one; applied to both, the robot changes and the controller knows it. Level 0 of a
hardware factor means the feature is absent (exact joints, no delay, no lag, no limit, a plain difference).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vgt7sim.errors import ParameterError, UnknownNameError
from vgt7sim.hardware import ComputationDelay, Drive, Encoders, ForceLag, ForceLimit, Hardware, IdealSensor
from vgt7sim.params import Module, Params, Payload, legs_and_twist


@dataclass(frozen=True)
class Factor:
    """A named mismatch factor.

    Attributes:
        name: identifier used on the command line and in study files.
        unit: unit of the level (``%`` for relative changes).
        description: what it changes.
        low, high: the valid range of levels.
        apply: (params, level) -> perturbed params (a hardware factor: (hardware, level) -> hardware).
        target: ``params`` or ``hardware``: what it perturbs.
        integer: its levels are whole numbers.
    """

    name: str
    unit: str
    description: str
    low: float
    high: float
    apply: Callable
    target: str = "params"
    integer: bool = False

    def __call__(self, what, level: float):
        if not (self.low <= level <= self.high):
            raise ParameterError(f"level {level!r} of factor {self.name} is outside its range "
                                 f"[{self.low:g}, {self.high:g}] {self.unit}")
        if self.integer and float(level) != round(level):
            raise ParameterError(f"level {level!r} of factor {self.name} must be a whole number [{self.unit}]")
        return self.apply(what, float(level))


def _pct(level: float) -> float:
    return 1.0 + level / 100.0


def _platforms(p: Params, level: float) -> Params:
    f = _pct(level)
    return p.replace(platform1=p.platform1.scaled(f), platform2=p.platform2.scaled(f))


def _legs(p: Params, level: float) -> Params:
    f = _pct(level)
    return p.replace(leg=dataclasses.replace(p.leg, cylinder_mass=p.leg.cylinder_mass * f, rod_mass=p.leg.rod_mass * f))


def _payload_mass(p: Params, level: float) -> Params:
    offset = p.payload.offset if p.payload.mass > 0 else (0.0, 0.0, p.h1)
    return p.replace(payload=Payload(mass=level, offset=offset))


def _payload_offset(p: Params, level: float) -> Params:
    mass = p.payload.mass
    return p.replace(payload=Payload(mass=mass, offset=(level / 1e3, 0.0, p.h1)))


def _module(which: tuple[int, ...], attr: str) -> Callable[[Params, float], Params]:
    def apply(p: Params, level: float) -> Params:
        changes = {}
        for m in which:
            mod: Module = p.module(m)
            changes[f"module{m}"] = dataclasses.replace(mod, **{attr: getattr(mod, attr) + level / 1e3})
        return p.replace(**changes)

    return apply


FACTORS: dict[str, Factor] = {f.name: f for f in (
    Factor("platform_mass", "%", "mass and inertia of both platforms (links 7 and 8)", -90, 300, _platforms),
    Factor("platform1_mass", "%", "mass and inertia of platform 1 (link 7)", -90, 300,
           lambda p, x: p.replace(platform1=p.platform1.scaled(_pct(x)))),
    Factor("platform2_mass", "%", "mass and inertia of platform 2 (link 8)", -90, 300,
           lambda p, x: p.replace(platform2=p.platform2.scaled(_pct(x)))),
    Factor("end_effector_mass", "%", "mass and inertia of the end-effector (link 9)", -90, 300,
           lambda p, x: p.replace(end_effector=p.end_effector.scaled(_pct(x)))),
    Factor("leg_mass", "%", "mass of every leg cylinder and rod", -90, 1000, _legs),
    Factor("friction", "%", "viscous friction coefficient of the six legs", -100, 300,
           lambda p, x: p.replace(friction=p.friction * _pct(x))),
    Factor("payload_mass", "kg", "point payload (a tool) at the tool tip, in {3}", 0, 5, _payload_mass),
    Factor("payload_offset", "mm", "lateral offset of the payload along u1(3) (with payload_mass)", -100, 100,
           _payload_offset),
    Factor("b", "mm", "half base width b of both modules", -20, 20, _module((1, 2), "b")),
    Factor("d", "mm", "half top width d of both modules", -20, 20, _module((1, 2), "d")),
    Factor("b1", "mm", "half base width b of module 1", -20, 20, _module((1,), "b")),
    Factor("d1", "mm", "half top width d of module 1", -20, 20, _module((1,), "d")),
    Factor("b2", "mm", "half base width b of module 2", -20, 20, _module((2,), "b")),
    Factor("d2", "mm", "half top width d of module 2", -20, 20, _module((2,), "d")),
    Factor("h1", "mm", "height h1 of the twist actuator (tool length)", -50, 50,
           lambda p, x: p.replace(h1=p.h1 + x / 1e3)),
)}


def _sensor_field(hw: Hardware, field: str, make) -> Hardware:
    """The profile with its sensor's ``field`` set to ``make(old value)``; an ideal sensor becomes encoders."""
    sensor = hw.sensor
    if isinstance(sensor, IdealSensor):
        return hw.with_sensor(Encoders(**{field: make(getattr(Encoders(), field))}))
    if not hasattr(sensor, field):
        raise ParameterError(f"hardware {hw.name}: its sensor {type(sensor).__name__} has no field {field!r} for "
                             "this factor to change")
    return hw.changed_part(sensor, **{field: make(getattr(sensor, field))})


def _encoder(hw: Hardware, level: float) -> Hardware:
    return _sensor_field(hw, "resolution", lambda old: legs_and_twist(level * 1e-6, old[6] if level else 0.0))


def _stage(hw: Hardware, cls: type, level: float, field: str, value, *, at: int | None = None) -> Hardware:
    """The profile with the stage of class ``cls`` given ``value`` in ``field`` (level 0: the stage removed; none
    there: one added, at ``at``)."""
    stage = hw.find(cls)
    if level == 0:
        return hw if stage is None else hw.without(stage)
    if stage is None:
        return hw.with_part(None, cls(value), at=at)
    return hw.changed_part(stage, **{field: value})


def _before(hw: Hardware, cls: type) -> int | None:
    """The index of the first stage of class ``cls`` (None: none, at the end)."""
    return next((i for i, s in enumerate(hw.stages) if isinstance(s, cls)), None)


def _lag(hw: Hardware, level: float) -> Hardware:
    return _stage(hw, ForceLag, level, "bandwidth_hz", np.full(7, float(level)))


def _limit(hw: Hardware, level: float) -> Hardware:
    old = hw.find(ForceLimit)
    twist = float(old.limit[6]) if old is not None else math.inf
    return _stage(hw, ForceLimit, level, "limit", legs_and_twist(level, twist), at=_before(hw, ForceLag))


def _delay(hw: Hardware, level: float) -> Hardware:
    return _stage(hw, ComputationDelay, int(round(level)), "periods", int(round(level)), at=0)


def _drive(field: str) -> Callable[[Hardware, float], Hardware]:
    """A factor setting every leg's drive ``field`` (the twist's kept); a profile without a drive gets one."""

    def apply(hw: Hardware, level: float) -> Hardware:
        drive = hw.find(Drive)
        if drive is None:
            return hw if level == 0 else hw.with_part(None, Drive(**{field: legs_and_twist(level, 0.0)}))
        return hw.changed_part(drive, **{field: legs_and_twist(level, float(getattr(drive, field)[6]))})

    return apply


def _screw_stiffness(hw: Hardware, level: float) -> Hardware:
    drive = hw.find(Drive)
    k = legs_and_twist(level * 1e6, 0.0)
    if drive is None:
        return hw if level == 0 else hw.with_part(None, Drive(screw_stiffness=k))
    damping = drive.screw_damping if level > 0 else np.zeros(7)  # a rigid screw has no give to damp
    return hw.changed_part(drive, screw_stiffness=k, screw_damping=damping)


def _velocity_filter(hw: Hardware, level: float) -> Hardware:
    if isinstance(hw.sensor, IdealSensor) or not hasattr(hw.sensor, "cutoff_hz"):
        hw = _sensor_field(hw, "velocity", lambda old: "difference")
    return hw.changed_part(hw.sensor, velocity="filtered" if level else "difference", cutoff_hz=level or None)


def _offset(joint: int, scale: float) -> Callable[[Hardware, float], Hardware]:
    """A factor setting one encoder's zero offset (``scale``: the level's unit in m or rad)."""

    def apply(hw: Hardware, level: float) -> Hardware:
        offset = np.array(hw.encoder_offset)
        offset[joint] = level * scale
        return hw.with_encoder_offset(offset)

    return apply


HARDWARE_FACTORS: dict[str, Factor] = {f.name: f for f in (
    *(Factor(f"leg{i + 1}_offset", "mm", f"zero offset of leg {i + 1}'s encoder (it reads its length plus this)", -10,
             10, _offset(i, 1e-3), target="hardware") for i in range(6)),
    Factor("twist_offset", "mrad", "zero offset of the twist's encoder", -100, 100, _offset(6, 1e-3), target="hardware"),
    Factor("encoder_resolution", "um", "count of the legs' linear encoders (0: exact; the twist's kept)", 0, 100,
           _encoder, target="hardware"),
    Factor("computation_delay", "periods", "whole control periods of computation delay", 0, 20,
           _delay, target="hardware", integer=True),
    Factor("force_lag_bandwidth", "Hz", "bandwidth of every drive's first-order force lag (0: none)", 0, 100000,
           _lag, target="hardware"),
    Factor("force_limit", "N", "the legs' force limit (0: none; the twist's kept)", 0, 100000, _limit,
           target="hardware"),
    Factor("drive_inertia", "kg", "inertia each leg's drive reflects onto it (J (2 pi / lead)^2; the twist's kept)", 0,
           100, _drive("reflected_inertia"), target="hardware"),
    Factor("drive_friction", "N", "dry friction of each leg's drive (the twist's kept)", 0, 500, _drive("coulomb"),
           target="hardware"),
    Factor("screw_stiffness", "N/um", "each leg's ball-screw axial stiffness (0: rigid; the screw's damping kept)",
           0, 1e6, _screw_stiffness, target="hardware"),
    Factor("velocity_filter", "Hz", "cut-off of the low pass on the differenced velocity (0: the plain difference)",
           0, 100000, _velocity_filter, target="hardware"),
)}
FACTORS.update(HARDWARE_FACTORS)


def factor(name: str) -> Factor:
    """The factor called ``name``.

    Raises:
        UnknownNameError: listing the valid factors.
    """
    if name not in FACTORS:
        raise UnknownNameError("factor", name, FACTORS)
    return FACTORS[name]


def perturb(params: Params, levels: dict[str, float]) -> Params:
    """Apply several parameter factors in turn (in the order given; hardware factors are left to
    :func:`perturb_hardware`)."""
    for name, level in levels.items():
        f = factor(name)
        if f.target == "params":
            params = f(params, level)
    return params


def perturb_hardware(hardware: Hardware, levels: dict[str, float]) -> Hardware:
    """Apply the hardware factors of ``levels`` in turn (the parameter factors are left to :func:`perturb`); the
    profile unchanged (the same object) when there are none."""
    for name, level in levels.items():
        f = factor(name)
        if f.target == "hardware":
            hardware = f(hardware, level)
    return hardware
