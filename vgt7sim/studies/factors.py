"""Model-mismatch factors: named perturbations of a :class:`~vgt7sim.Params`.

Each factor maps a *level* (in the factor's unit) to a perturbed copy of the parameters. Level
0 is always the nominal value, exactly. Applied to the plant, the perturbed ``Params`` is
compiled into the MuJoCo model at load time (the MJCF files on disk stay nominal); applied to
the controller, it changes the planner's kinematics and the dynamics model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from vgt7sim.errors import ParameterError, UnknownNameError
from vgt7sim.params import Module, Params, Payload


@dataclass(frozen=True)
class Factor:
    """A named mismatch factor.

    Attributes:
        name: identifier used on the command line and in study files.
        unit: unit of the level (``%`` for relative changes).
        description: what it changes.
        low, high: the valid range of levels.
        apply: (params, level) -> perturbed params.
    """

    name: str
    unit: str
    description: str
    low: float
    high: float
    apply: Callable[[Params, float], Params]

    def __call__(self, params: Params, level: float) -> Params:
        if not (self.low <= level <= self.high):
            raise ParameterError(f"level {level!r} of factor {self.name} is outside its range "
                                 f"[{self.low:g}, {self.high:g}] {self.unit}")
        return self.apply(params, float(level))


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


def factor(name: str) -> Factor:
    """The factor called ``name``.

    Raises:
        UnknownNameError: listing the valid factors.
    """
    if name not in FACTORS:
        raise UnknownNameError("factor", name, FACTORS)
    return FACTORS[name]


def perturb(params: Params, levels: dict[str, float]) -> Params:
    """Apply several factors in turn (in the order given)."""
    for name, level in levels.items():
        params = factor(name)(params, level)
    return params
