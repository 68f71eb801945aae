"""What the hardware gives each actuator: its force limits and its drive motors' torque-speed line
(:mod:`vgt7sim.hardware.motor`), for a plan's feasibility (:mod:`vgt7sim.planning.feasibility`) and a controller's
limits (:mod:`vgt7sim.control.saturation`) alike."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["DriveLimits"]


@dataclass(frozen=True)
class DriveLimits:
    """What the hardware gives each actuator (7,) each: the force limit [N, N m] (inf: none) and, where the drives
    have a motor, its torque-speed line (``force_constant`` ``k_t G`` [N/A, N m/A], ``resistance`` [ohm],
    ``voltage`` [V]; None: no motor line)."""

    force_limit: np.ndarray
    force_constant: np.ndarray | None = None
    resistance: float = 1.0
    voltage: float = 0.0
    coulomb: np.ndarray = field(default_factory=lambda: np.zeros(7))

    @classmethod
    def of(cls, info) -> DriveLimits:
        """The limits a :class:`~vgt7sim.hardware.contract.HardwareInfo` describes (its force limits, its drive
        motors' line, its drive train's dry friction)."""
        motor = info.part("drive-motor")
        drive = info.transmission
        coulomb = np.asarray(getattr(drive, "coulomb", (0.0,) * 7), dtype=float)
        if motor is None:
            return cls(force_limit=np.asarray(info.force_limit, dtype=float), coulomb=coulomb)
        return cls(force_limit=np.asarray(info.force_limit, dtype=float),
                   force_constant=np.asarray(motor.force_constant, dtype=float), resistance=float(motor.resistance_ohm),
                   voltage=float(motor.supply_voltage_V), coulomb=coulomb)

    @property
    def limited(self) -> bool:
        """Whether any actuator has a limit at all."""
        return bool(np.isfinite(self.force_limit).any()) or self.force_constant is not None

    def bounds(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(lo, hi, motor_binds)`` at the joint speeds ``qd`` (N, 7): the least and most force [N, N m], and where
        the motor's line, not the force limit, sets the side that binds first (N, 7) bool per side as (lo, hi)."""
        lim = np.broadcast_to(self.force_limit, qd.shape)
        lo, hi = -lim, lim.copy()
        motor_lo = np.zeros(qd.shape, dtype=bool)
        motor_hi = np.zeros(qd.shape, dtype=bool)
        if self.force_constant is not None:
            k = self.force_constant
            m_lo = -k * (self.voltage + k * qd) / self.resistance
            m_hi = k * (self.voltage - k * qd) / self.resistance
            motor_lo, motor_hi = m_lo > lo, m_hi < hi
            lo, hi = np.maximum(lo, m_lo), np.minimum(hi, m_hi)
        return lo, hi, np.stack((motor_lo, motor_hi))

    def interval(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` (7,) at one state's joint speeds ``qd`` (7,), as a controller asks it each period: the
        bounds of :meth:`bounds` without the binding flags, kept an interval beyond the no-load speed (where the
        line allows one sign only). Without a motor the same two arrays every time (not to be written to)."""
        if self.force_constant is None:
            return self._static
        k = self.force_constant
        lo = np.maximum(-self.force_limit, -k * (self.voltage + k * qd) / self.resistance)
        hi = np.minimum(self.force_limit, k * (self.voltage - k * qd) / self.resistance)
        return lo, np.maximum(hi, lo)

    @cached_property
    def _static(self) -> tuple[np.ndarray, np.ndarray]:
        lim = np.asarray(self.force_limit, dtype=float)
        return -lim, lim

    @property
    def static_limit(self) -> np.ndarray:
        """Each actuator's force at rest (7,): the force limit or the motor's stall force, the lesser."""
        lim = np.asarray(self.force_limit, dtype=float)
        if self.force_constant is not None:
            lim = np.minimum(lim, self.force_constant * self.voltage / self.resistance)
        return lim
