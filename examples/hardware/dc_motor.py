"""A current-controlled DC motor behind each joint: a user's own actuator stage, in one file, run with no edit to
vgt7sim.

Each leg is driven by a motor turning a ball screw of lead ``lead_mm``, the twist by a motor through a gear of ratio
``twist_gear``; ``G`` is the transmission (``2 pi / lead`` [rad/m] on a leg, the ratio on the twist). The drive's
current loop makes the force follow the command, but the supply voltage ``V`` bounds the current: the winding
needs ``i R + k_e G v`` volts, so the force lies between

    F_min(v) = -k_t G (V + k_e G v) / R   and   F_max(v) = k_t G (V - k_e G v) / R,

``k_t`` the torque constant [N m/A] (= ``k_e`` [V s/rad] in SI units), ``R`` the winding resistance [ohm], ``v`` the
joint's speed [m/s, rad/s]. The limit falls with speed, to zero at the no-load speed ``V / (k_e G)``. The stage acts
in every plant sub-step (``acts = "substep"``), on the true joint speed there.

Use it from a hardware file (``dc_motor.toml`` beside this file)::

    [[actuator.stage]]
    kind = "dc_motor.py:DcMotor"
    supply_voltage_V = 6.0

Below its limits it passes its command on: its linear model is the identity (:meth:`DcMotorInfo.linearize`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vgt7sim import Option, ParameterError, PartInfo
from vgt7sim.hardware import ActuatorStage, LinearJoint, static


def _positive(x) -> str | None:
    return None if x > 0 else "must be > 0"


@dataclass(frozen=True)
class DcMotorInfo(PartInfo):
    """What a controller may know of the motors: the force constant ``k_t G`` and the back-EMF constant ``k_e G``
    at each joint (7,) [N/A, V s/m], the resistance [ohm] and the supply voltage [V]."""

    kind: ClassVar[str] = "dc-motor"
    acts: ClassVar[str] = "substep"
    force_constant: tuple[float, ...] = ()
    back_emf: tuple[float, ...] = ()
    resistance_ohm: float = 1.0
    supply_voltage_V: float = 24.0

    def stall_force(self) -> np.ndarray:
        """The most force at rest (7,) [N, N m]."""
        return np.asarray(self.force_constant) * self.supply_voltage_V / self.resistance_ohm

    def linearize(self, period: float, substeps: int) -> tuple[LinearJoint, ...]:
        return (static(1.0),) * 7  # below its limits the motor passes its command on


@dataclass(frozen=True)
class DcMotor(ActuatorStage):
    """Current-controlled DC motors whose force limit falls with speed (module docstring).

    Attributes:
        torque_constant_Nm_per_A: k_t [N m/A] (the back-EMF constant k_e [V s/rad] is the same number in SI units).
        resistance_ohm: R [ohm].
        supply_voltage_V: V [V].
        lead_mm: the legs' ball-screw lead [mm].
        twist_gear: the twist's gear ratio.
    """

    acts: ClassVar[str] = "substep"
    options: ClassVar[dict[str, Option]] = {
        "torque_constant_Nm_per_A": Option(0.05, (float,), "N m/A", "motor torque constant", check=_positive),
        "resistance_ohm": Option(1.0, (float,), "ohm", "winding resistance", check=_positive),
        "supply_voltage_V": Option(24.0, (float,), "V", "supply voltage", check=_positive),
        "lead_mm": Option(5.0, (float,), "mm", "the legs' ball-screw lead", check=_positive),
        "twist_gear": Option(50.0, (float,), "", "the twist's gear ratio", check=_positive),
    }

    torque_constant_Nm_per_A: float = 0.05
    resistance_ohm: float = 1.0
    supply_voltage_V: float = 24.0
    lead_mm: float = 5.0
    twist_gear: float = 50.0

    def __post_init__(self) -> None:
        for name in self.options:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
                raise ParameterError(f"DC motor: {name} must be a finite number > 0, got {value!r}")
        transmission = np.array([2.0 * math.pi / (self.lead_mm * 1e-3)] * 6 + [self.twist_gear])
        object.__setattr__(self, "_kf", self.torque_constant_Nm_per_A * transmission)  # [N/A, N m/A]
        object.__setattr__(self, "_ke", self.torque_constant_Nm_per_A * transmission)  # [V s/m, V s/rad]

    def reset(self) -> None:
        """Nothing to reset: the motor has no state of its own."""

    def limits(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F_min, F_max)`` (7,) [N, N m] at the joint speeds ``qd`` (7,)."""
        v, r = self.supply_voltage_V, self.resistance_ohm
        emf = self._ke * qd
        return -self._kf * (v + emf) / r, self._kf * (v - emf) / r

    def apply(self, t: float, command: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        lo, hi = self.limits(qd)
        return np.minimum(np.maximum(command, lo), hi)

    def describe(self) -> DcMotorInfo:
        return DcMotorInfo(force_constant=tuple(self._kf.tolist()), back_emf=tuple(self._ke.tolist()),
                           resistance_ohm=self.resistance_ohm, supply_voltage_V=self.supply_voltage_V)
