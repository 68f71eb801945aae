"""The single parameter set of the VGT-7 manipulator.

Every number of ``shared/spec/manipulator.md`` that describes the machine lives here, once.
The MJCF (:mod:`vgt7sim.sim.mjcf`), the kinematics, the dynamics model, the tests and the
experiments all take their numbers from a :class:`Params`. A perturbed copy (``replace``,
``scaled``) describes a mismatched plant or a mismatched controller model.

Items the paper does not give and the project assumes are marked *(assumed)*.

Conventions (spec, "Frames and coordinates"):

* actuated coordinates ``q = (s1, v1, p1, s2, v2, p2, psi3)`` in [m] (legs) and [rad] (psi3);
* passive coordinates ``(alpha1, beta1, gamma1, theta1, alpha2, beta2, gamma2, theta2)`` in [rad].
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.errors import ParameterError, check_fields

#: Names of the actuated coordinates, in the order used everywhere.
ACTUATED_NAMES: tuple[str, ...] = ("s1", "v1", "p1", "s2", "v2", "p2", "psi3")
#: Names of the passive coordinates, in the order used everywhere.
PASSIVE_NAMES: tuple[str, ...] = (
    "alpha1", "beta1", "gamma1", "theta1", "alpha2", "beta2", "gamma2", "theta2",
)
#: The largest encoder zero offset a Params accepts [m, rad] (as the sensor's own bound).
ENCODER_OFFSET_LIMIT = 0.1
#: Units of the actuated coordinates.
ACTUATED_UNITS: tuple[str, ...] = ("m", "m", "m", "m", "m", "m", "rad")


def legs_and_twist(leg: float, twist: float) -> np.ndarray:
    """A per-joint array (7,): ``leg`` on each of the six legs, ``twist`` on the twist (float)."""
    return np.array([leg] * 6 + [twist], dtype=float)


@dataclass(frozen=True)
class RigidBody:
    """Mass properties of one rigid body.

    Attributes:
        mass: mass [kg].
        com: centre of mass in the body's frame [m], shape (3,).
        inertia: inertia about the centre of mass, in the body's axes [kg m^2], as
            ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` (MuJoCo's ``fullinertia`` order).
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6

    def inertia_matrix(self) -> np.ndarray:
        """The inertia tensor about the COM in body axes [kg m^2], shape (3, 3)."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])

    def scaled(self, factor: float) -> RigidBody:
        """The same body with mass and inertia multiplied by ``factor`` (COM unchanged)."""
        return RigidBody(
            mass=self.mass * factor,
            com=self.com,
            inertia=tuple(factor * x for x in self.inertia),  # type: ignore[arg-type]
        )


@dataclass(frozen=True)
class Module:
    """Geometry of one planar VGT module.

    Attributes:
        b: half base width: the base pivots sit at h = -b and h = +b [m] *(assumed 0.100)*.
        d: half top width: the platform A11-B11 is 2 d long [m] *(assumed 0.075)*.
    """

    b: float = 0.100
    d: float = 0.075


@dataclass(frozen=True)
class Leg:
    """The two bodies of every prismatic leg (plant only; the paper's model neglects them).

    Each leg is a cylinder on its base pivot and a rod on the slide, both uniform slender
    rods *(assumed)*.

    Attributes:
        cylinder_mass: mass of the cylinder [kg].
        rod_mass: mass of the rod [kg].
        length: length of each part [m].
        cylinder_com: distance of the cylinder's COM from the base pivot [m].
        rod_com_from_end: distance of the rod's COM back from the leg's far end [m].
        radius: radius used only for the axial moment of inertia m r^2 / 2 [m]
            *(assumed 0.01: MuJoCo rejects the zero axial inertia of an ideal slender rod)*.
    """

    cylinder_mass: float = 0.010
    rod_mass: float = 0.010
    length: float = 0.15
    cylinder_com: float = 0.075
    rod_com_from_end: float = 0.075
    radius: float = 0.010

    def transverse_inertia(self, mass: float) -> float:
        """Moment of inertia of a part about a transverse axis through its COM [kg m^2]."""
        return mass * self.length**2 / 12.0

    def axial_inertia(self, mass: float) -> float:
        """Moment of inertia of a part about its own axis [kg m^2]."""
        return 0.5 * mass * self.radius**2


@dataclass(frozen=True)
class Payload:
    """A point-like payload rigidly fixed to the end-effector (a tool, say).

    Attributes:
        mass: payload mass [kg]; 0 for none.
        offset: position of the payload's COM in frame {3} [m], shape (3,).
    """

    mass: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _paper_platform1() -> RigidBody:
    # Link 7 of the paper's appendix, at O1, axes of {1}.
    return RigidBody(mass=2.75, inertia=(18.42e-3, 18.47e-3, 36.77e-3, 0.0, 0.0, 0.0))


def _paper_platform2() -> RigidBody:
    # Link 8, at O2, axes of {2}, with its -0.09e-3 product of inertia.
    return RigidBody(mass=2.75, inertia=(17.59e-3, 17.51e-3, 34.64e-3, -0.09e-3, 0.0, 0.0))


def _paper_end_effector() -> RigidBody:
    # Link 9, centre at O2 + 0.05 u3(2) (assumed), axes of {3}.
    return RigidBody(mass=0.75, com=(0.0, 0.0, 0.05), inertia=(0.654e-3, 0.654e-3, 0.884e-3, 0, 0, 0))


@dataclass(frozen=True)
class Params:
    """Every number that describes the VGT-7 manipulator.

    Attributes:
        module1: geometry of the first (lower) VGT module.
        module2: geometry of the second (upper) VGT module.
        h1: height of the twist actuator carrying the tool: P = O2 + h1 u3(2) [m] *(assumed)*.
        q_min: lower joint limits of ``q`` [m, rad], shape (7,) *(assumed)*.
        q_max: upper joint limits of ``q`` [m, rad], shape (7,) *(assumed)*.
        platform1: link 7, frame {1} at O1.
        platform2: link 8, frame {2} at O2.
        end_effector: link 9, frame {3} (the twist body).
        leg: mass properties of the leg bodies (plant and ``full`` model only).
        payload: extra mass on the end-effector (none by default).
        friction: viscous friction on each of the six prismatic joints [N s/m].
        gravity: magnitude of gravity, acting along -u3 [m/s^2].
        encoder_offset: the zero offsets of the seven encoders as a *controller's model* believes them
            (7,) [m for a leg, rad for the twist]: the model reads a joint as its encoder's value minus this (a
            calibration identifies them, :mod:`vgt7sim.calibration`). The plant's true offsets are a property of its
            sensor (:class:`~vgt7sim.hardware.sensors.Encoders`, a hardware file's ``leg_offset_um``), so a plant's
            ``Params`` keeps them zero.
    """

    module1: Module = field(default_factory=Module)
    module2: Module = field(default_factory=Module)
    h1: float = 0.100
    q_min: tuple[float, ...] = (0.200, 0.200, 0.250, 0.200, 0.200, 0.250, -math.pi)
    q_max: tuple[float, ...] = (0.320, 0.320, 0.400, 0.320, 0.320, 0.400, math.pi)
    platform1: RigidBody = field(default_factory=_paper_platform1)
    platform2: RigidBody = field(default_factory=_paper_platform2)
    end_effector: RigidBody = field(default_factory=_paper_end_effector)
    leg: Leg = field(default_factory=Leg)
    payload: Payload = field(default_factory=Payload)
    friction: float = 200.0
    gravity: float = 9.81
    encoder_offset: tuple[float, ...] = (0.0,) * 7

    def __post_init__(self) -> None:
        self.validate()

    # ------------------------------------------------------------------ constructors
    @classmethod
    def nominal(cls) -> Params:
        """The spec's nominal parameter set."""
        return cls()

    def replace(self, **changes: Any) -> Params:
        """A copy with some top-level fields replaced (validated; an unknown field is an error listing them)."""
        check_fields("Params", changes, (f.name for f in dataclasses.fields(self)))
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ derived values
    @property
    def joint_viscous(self) -> np.ndarray:
        """The viscous friction of each actuated joint (7,) [N s/m; the twist's 0]: :attr:`friction` on the legs."""
        return legs_and_twist(self.friction, 0.0)

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits [m, rad], shape (7,)."""
        return np.asarray(self.q_min, dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits [m, rad], shape (7,)."""
        return np.asarray(self.q_max, dtype=float)

    @property
    def q_home(self) -> np.ndarray:
        """The ``home`` configuration: mid-range of every limit [m, rad], shape (7,)."""
        return 0.5 * (self.lower + self.upper)

    def module(self, i: int) -> Module:
        """Geometry of module ``i`` (1 or 2)."""
        if i == 1:
            return self.module1
        if i == 2:
            return self.module2
        raise ParameterError(f"module index must be 1 or 2, got {i!r}")

    def end_effector_total(self) -> RigidBody:
        """The end-effector body with the payload merged in (parallel-axis theorem)."""
        ee, pl = self.end_effector, self.payload
        if pl.mass == 0.0:
            return ee
        m = ee.mass + pl.mass
        c_ee, c_pl = np.asarray(ee.com), np.asarray(pl.offset)
        c = (ee.mass * c_ee + pl.mass * c_pl) / m
        inertia = ee.inertia_matrix()
        for mass, pos in ((ee.mass, c_ee), (pl.mass, c_pl)):
            r = pos - c
            inertia = inertia + mass * (la.dot(r, r) * np.eye(3) - np.outer(r, r))
        full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
        return RigidBody(mass=m, com=tuple(float(x) for x in c), inertia=tuple(float(x) for x in full))  # type: ignore[arg-type]

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        """Raise :class:`ParameterError` naming the first invalid value."""

        def positive(name: str, value: float) -> None:
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")

        def nonnegative(name: str, value: float) -> None:
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ParameterError(f"{name} must be a finite number >= 0, got {value!r}")

        for name, kind in (("module1", Module), ("module2", Module), ("platform1", RigidBody), ("platform2", RigidBody),
                           ("end_effector", RigidBody), ("leg", Leg), ("payload", Payload)):
            value = getattr(self, name)
            if not isinstance(value, kind):
                raise ParameterError(f"Params.{name} must be a {kind.__name__}, got {value!r}")
        for i, mod in ((1, self.module1), (2, self.module2)):
            positive(f"module{i}.b", mod.b)
            positive(f"module{i}.d", mod.d)
        positive("h1", self.h1)
        if len(self.q_min) != 7 or len(self.q_max) != 7:
            raise ParameterError(f"q_min and q_max must have 7 entries, got {len(self.q_min)} and {len(self.q_max)}")
        for name, lo, hi in zip(ACTUATED_NAMES, self.q_min, self.q_max, strict=True):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ParameterError(f"limits of {name} must be finite with lower < upper, got [{lo!r}, {hi!r}]")
        for name, lo in zip(ACTUATED_NAMES[:6], self.q_min[:6], strict=True):
            if lo <= 0:
                raise ParameterError(f"lower limit of leg {name} must be > 0 m, got {lo!r}")
        for name, body in (("platform1", self.platform1), ("platform2", self.platform2),
                           ("end_effector", self.end_effector)):
            positive(f"{name}.mass", body.mass)
            if len(body.com) != 3 or len(body.inertia) != 6:
                raise ParameterError(f"{name}: com needs 3 entries and inertia 6, got {body.com!r}, {body.inertia!r}")
            try:
                eig = np.linalg.eigvalsh(body.inertia_matrix())
            except (TypeError, ValueError):
                raise ParameterError(f"{name}.inertia must be 6 numbers, got {body.inertia!r}") from None
            if not np.all(np.isfinite(eig)) or eig.min() <= 0:
                raise ParameterError(f"{name}.inertia must be positive definite, got {body.inertia!r}")
            a, b, c = eig  # principal moments: a rigid body's satisfy the triangle inequalities (MuJoCo refuses others)
            if a + b < c * (1 - 1e-9):
                raise ParameterError(f"{name}.inertia {body.inertia!r} has principal moments {a:.6g}, {b:.6g}, {c:.6g} "
                                     f"[kg m^2]: {a:.6g} + {b:.6g} < {c:.6g}, which no rigid body has (the triangle "
                                     "inequality of principal moments)")
        for name in ("cylinder_mass", "rod_mass", "length", "cylinder_com", "rod_com_from_end", "radius"):
            positive(f"leg.{name}", getattr(self.leg, name))
        nonnegative("payload.mass", self.payload.mass)
        nonnegative("friction", self.friction)
        nonnegative("gravity", self.gravity)
        try:
            off = np.asarray(self.encoder_offset, dtype=float)
        except (TypeError, ValueError):
            off = np.full(1, np.nan)
        if off.shape != (7,) or not np.all(np.isfinite(off)) or np.abs(off).max() > ENCODER_OFFSET_LIMIT:
            raise ParameterError(f"encoder_offset must be 7 finite numbers within +-{ENCODER_OFFSET_LIMIT:g} "
                                 f"[m, rad], got {self.encoder_offset!r}")
        object.__setattr__(self, "encoder_offset", tuple(float(x) for x in off))  # hashable, whatever was given

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready nested dict of every value (for summaries)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Params:
        """Inverse of :meth:`as_dict` (unknown keys are an error naming them)."""
        nested = {"module1": Module, "module2": Module, "platform1": RigidBody, "platform2": RigidBody,
                  "end_effector": RigidBody, "leg": Leg, "payload": Payload}
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ParameterError(f"unknown Params fields {sorted(unknown)}; valid: {', '.join(sorted(known))}")
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in nested:
                sub = nested[key]
                fields = {f.name for f in dataclasses.fields(sub)}
                bad = set(value) - fields
                if bad:
                    raise ParameterError(f"unknown {key} fields {sorted(bad)}; valid: {', '.join(sorted(fields))}")
                kwargs[key] = sub(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
            else:
                kwargs[key] = tuple(value) if isinstance(value, list) else value
        return cls(**kwargs)
