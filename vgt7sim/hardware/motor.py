"""The motor of a drive train (the ``[drive]`` section's ``motor_*`` keys): a current-controlled DC motor whose
force limit falls with speed.

``G`` is the transmission of each joint: ``2 pi / lead`` [rad/m] through a leg's ball screw, the gear ratio on the
twist. The current loop makes the force follow the command, but the supply voltage ``V`` bounds the current: the
winding needs ``i R + k_e G v`` volts, so the force at the joint lies between

    F_min(v) = -k_t G (V + k_e G v) / R   and   F_max(v) = k_t G (V - k_e G v) / R,

``k_t`` the torque constant [N m/A] (= ``k_e`` [V s/rad] in SI units), ``R`` the winding resistance [ohm], ``v`` the
joint's speed [m/s, rad/s]: the stall force ``k_t G V / R`` at rest, falling to zero at the no-load speed
``V / (k_e G)``. The stage acts in every plant sub-step, on the true joint speed there. Below its limits it passes its
command on: its linear model is the identity. ``examples/hardware/dc_motor.py`` is the same motor written as a user's
part in one file (the example of the parts' contract); one test holds both to the torque-speed line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vgt7sim.errors import ParameterError
from vgt7sim.hardware.contract import PartInfo
from vgt7sim.hardware.part import ActuatorStage, per_joint
from vgt7sim.lti import LinearJoint, static

__all__ = ["DriveMotor", "DriveMotorInfo", "torque_speed_limits"]


def torque_speed_limits(k: np.ndarray, voltage: float, resistance: float, qd: np.ndarray) -> tuple[np.ndarray,
                                                                                                    np.ndarray]:
    """``(F_min, F_max)`` at the joint speeds ``qd`` (module docstring), ``k = k_t G`` the force constant at each
    joint [N/A, N m/A] (= the back-EMF constant at the joint, in SI units), broadcast against ``qd``."""
    return -k * (voltage + k * qd) / resistance, k * (voltage - k * qd) / resistance


@dataclass(frozen=True)
class DriveMotorInfo(PartInfo):
    """What a controller may know of the drives' motors (7,) each: the force constant ``k_t G`` [N/A, N m/A], the
    back-EMF constant at the joint ``k_e G`` [V s/m, V s/rad], the resistance [ohm] and the supply voltage [V]."""

    kind: ClassVar[str] = "drive-motor"
    acts: ClassVar[str] = "substep"
    force_constant: tuple[float, ...] = (0.0,) * 7
    back_emf: tuple[float, ...] = (0.0,) * 7
    resistance_ohm: float = 1.0
    supply_voltage_V: float = 24.0

    def stall_force(self) -> np.ndarray:
        """The most force at rest (7,) [N, N m]."""
        return np.asarray(self.force_constant) * self.supply_voltage_V / self.resistance_ohm

    def limits(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F_min, F_max)`` at the joint speeds ``qd`` (..., 7) [N, N m] (:func:`torque_speed_limits`)."""
        return torque_speed_limits(np.asarray(self.force_constant), self.supply_voltage_V, self.resistance_ohm, qd)

    def no_load_speed(self) -> np.ndarray:
        """The speed at which the force limit reaches zero (7,) [m/s, rad/s]."""
        return self.supply_voltage_V / np.asarray(self.back_emf)

    def linearize(self, period: float, substeps: int) -> tuple[LinearJoint, ...]:
        return tuple(static(1.0) for _ in range(7))  # below its limits the motor passes its command on


@dataclass(frozen=True)
class DriveMotor(ActuatorStage):
    """Current-controlled DC motors whose force limit falls with speed (module docstring).

    Attributes:
        torque_constant: k_t [N m/A] (the back-EMF constant k_e [V s/rad] is the same number in SI units).
        resistance: R [ohm].
        supply_voltage: V [V].
        transmission: G of each joint (7,) [rad/m on a leg, the gear ratio on the twist].
    """

    torque_constant: float = 0.05
    resistance: float = 1.0
    supply_voltage: float = 24.0
    transmission: object = 2.0 * math.pi / 5e-3
    acts: ClassVar[str] = "substep"

    def __post_init__(self) -> None:
        for name in ("torque_constant", "resistance", "supply_voltage"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
                raise ParameterError(f"drive motor: {name} must be a finite number > 0, got {value!r}")
        g = per_joint("drive motor transmission", self.transmission)
        if not (g > 0).all():
            raise ParameterError(f"drive motor: transmission {g.tolist()} must be > 0 on every joint")
        object.__setattr__(self, "transmission", g)
        object.__setattr__(self, "_k", self.torque_constant * g)  # [N/A, N m/A] = [V s/m, V s/rad]

    def reset(self) -> None:
        """Nothing to reset: the motor has no state of its own."""

    def limits(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F_min, F_max)`` (7,) [N, N m] at the joint speeds ``qd`` (7,)."""
        return torque_speed_limits(self._k, self.supply_voltage, self.resistance, qd)

    def apply(self, t: float, command: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        lo, hi = self.limits(qd)
        return np.minimum(np.maximum(command, lo), hi)

    def compiled_substep(self) -> tuple[np.ndarray, float, float] | None:
        """``(k, V, R)`` for the plant's compiled sub-steps (:func:`vgt7sim.sim.mjstep.motor_substeps`, the same
        arithmetic as :meth:`apply`); None for a subclass that changes :meth:`apply` or :meth:`limits`."""
        if type(self).apply is not DriveMotor.apply or type(self).limits is not DriveMotor.limits:
            return None
        return np.ascontiguousarray(self._k, dtype=float), float(self.supply_voltage), float(self.resistance)

    def describe(self) -> DriveMotorInfo:
        k = tuple(self._k.tolist())
        return DriveMotorInfo(force_constant=k, back_emf=k, resistance_ohm=self.resistance,
                              supply_voltage_V=self.supply_voltage)

    def __repr__(self) -> str:
        return (f"DriveMotor(k_t {self.torque_constant:g} N m/A, R {self.resistance:g} ohm, V {self.supply_voltage:g}"
                f" V, stall {self.describe().stall_force()[0]:.4g} N)")
