"""What a controller may know of its hardware: each part's own description (:class:`PartInfo`), gathered in a
:class:`HardwareInfo` (a controller's ``Setup.hardware``).

A hardware part (:mod:`vgt7sim.hardware`) describes itself once, with a :class:`PartInfo` of its own fields; the
description also carries the part's linear model (:meth:`PartInfo.linearize`), the one formula that the stability
analysis composes and that ``dob-hw`` designs from. Nothing is flattened and nothing is dropped: a user's part's
own fields reach the controller as they are (:meth:`HardwareInfo.part`).

The quantities most controllers ask about (the delay, the drive lag, the force limits, how the velocity is
estimated, the encoders' counts and noise) are read off the parts that declare them, by field name
(:attr:`HardwareInfo.delay_periods` ...): a user's part that has a ``force_limit`` field is a force limit to every
controller, whatever its class.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from vgt7sim.errors import ParameterError
from vgt7sim.lti import LinearJoint

_NONE7 = (0.0,) * 7
_INF7 = (math.inf,) * 7

#: Where a part acts: once per control period in the loop, or in every plant sub-step (in MuJoCo or the plant).
ACTS = ("period", "substep")
#: A part's role: between the plant's joints and the controller (``sensor``), between the controller's command and
#: the plant (``actuator``: a stage of the chain), or in the plant's joints themselves (``transmission``: a drive
#: train, realised in MuJoCo on the actuated joints, adding its terms to the model).
ROLES = ("sensor", "actuator", "transmission")


@dataclass(frozen=True)
class PartInfo:
    """What a controller may know of one hardware part. Subclass it (a frozen dataclass) with the part's fields.

    Class attributes:
        kind: the part's name in messages and tables.
        role: ``sensor`` or ``actuator``.
        acts: ``period`` (once per control period, in the loop) or ``substep`` (in every plant sub-step).
        linear_exact: the part's linear model is its whole effect (a delay, a lag, a filter), not a model about an
            operating point (a limit, a motor's line, a play): what reads a part's effect off its model alone (the
            identification's applied force) takes only such parts.

    Fields with these names are read by :class:`HardwareInfo` for every controller: ``delay_periods`` [periods],
    ``lag_time_constant`` (7,) [s], ``force_limit`` (7,) [N, N m]; on a sensor ``velocity``, ``velocity_cutoff_hz``
    [Hz], ``resolution`` (7,) [m, rad] and ``noise`` (7,) [m, rad].
    """

    kind: ClassVar[str] = "part"
    role: ClassVar[str] = "actuator"
    acts: ClassVar[str] = "period"
    linear_exact: ClassVar[bool] = False

    def linearize(self, period: float, substeps: int) -> tuple[LinearJoint, ...] | None:
        """The part's discrete-time linear model, one system per joint (7): a sensor maps the true ``[q, q-dot]``
        (2 inputs) to the measured ones (2 outputs) once per control period; an actuator stage maps its command (1)
        to its output (1), once per period (``acts = "period"``) or once per plant sub-step of ``period /
        substeps`` (``acts = "substep"``). None: the part has no linear model (the analysis says so)."""
        return None


@dataclass(frozen=True)
class HardwareInfo:
    """What a controller may know of the hardware it runs on (from its :class:`~vgt7sim.control.base.Setup`, never
    from the plant).

    Attributes:
        name: the hardware profile's name (``ideal``: MuJoCo's exact joints, the force applied at once).
        parts: each part's description, the sensor's first, then the actuator's stages in the order they act.
        believed_offset: the encoders' zero offsets its model believes (``Params.encoder_offset``) (7,) [m, rad],
            which the run has already subtracted from every reading the controller observes.
    """

    name: str = "ideal"
    parts: tuple[PartInfo, ...] = ()
    believed_offset: tuple[float, ...] = _NONE7

    def __post_init__(self) -> None:
        bad = next((p for p in self.parts if not isinstance(p, PartInfo)), None) if isinstance(self.parts, tuple) \
            else self.parts
        if bad is not None:
            raise ParameterError(f"HardwareInfo.parts must be a tuple of PartInfo, got {bad!r:.80}")
        if len(self.believed_offset) != 7:
            raise ParameterError(f"HardwareInfo.believed_offset must be 7 numbers [m, rad], got {self.believed_offset!r}")

    @property
    def ideal(self) -> bool:
        """Exact joints, no delay, no lag, no limits: no part at all."""
        return not self.parts and not any(self.believed_offset)

    def part(self, kind: str) -> PartInfo | None:
        """The description of the part called ``kind`` (None: there is none)."""
        return next((p for p in self.parts if p.kind == kind), None)

    @property
    def sensor(self) -> PartInfo | None:
        return next((p for p in self.parts if p.role == "sensor"), None)

    @property
    def transmission(self) -> PartInfo | None:
        """The description of the drive train in the joints (role ``transmission``; None: rigid, ideal joints)."""
        return next((p for p in self.parts if p.role == "transmission"), None)

    def _per_joint(self, field: str, combine, default: tuple[float, ...]) -> tuple[float, ...]:
        values = [np.asarray(getattr(p, field), dtype=float) for p in self.parts
                  if p.role == "actuator" and hasattr(p, field)]
        if not values:
            return default
        return tuple(float(x) for x in combine(np.broadcast_arrays(*values)))

    @property
    def delay_periods(self) -> int:
        """Whole control periods between a measurement and the force computed from it reaching the plant."""
        return int(sum(int(getattr(p, "delay_periods", 0)) for p in self.parts if p.role == "actuator"))

    @property
    def lag_time_constant(self) -> tuple[float, ...]:
        """The first-order lag of each actuator's force behind its command (7,) [s] (0: none; several lags: their
        sum, the lag of the chain at low frequency)."""
        return self._per_joint("lag_time_constant", lambda a: np.sum(a, axis=0), _NONE7)

    @property
    def force_limit(self) -> tuple[float, ...]:
        """The most force each actuator delivers (7,) [N, N m] (inf: unlimited; several limits: the least)."""
        return self._per_joint("force_limit", lambda a: np.min(a, axis=0), _INF7)

    def _sensor_field(self, field: str, default):
        return getattr(self.sensor, field, default) if self.sensor is not None else default

    @property
    def velocity(self) -> str:
        """How the measured q-dot is estimated: ``true``, ``difference`` or ``filtered``."""
        return str(self._sensor_field("velocity", "true"))

    @property
    def velocity_cutoff_hz(self) -> float | None:
        """The low pass of the ``filtered`` estimate [Hz] (None otherwise)."""
        return self._sensor_field("velocity_cutoff_hz", None)

    @property
    def resolution(self) -> tuple[float, ...]:
        """The encoders' count per joint (7,) [m, rad] (0: not quantized)."""
        return tuple(self._sensor_field("resolution", _NONE7))

    @property
    def noise(self) -> tuple[float, ...]:
        """RMS white noise on each measured joint (7,) [m, rad]."""
        return tuple(self._sensor_field("noise", _NONE7))

    @property
    def position_variance(self) -> np.ndarray:
        """The variance of each measured joint's error (7,) [m^2, rad^2]: a count's uniform error ``res^2 / 12`` plus
        the white noise's ``noise^2`` (what dob-hw's filter and the bound take the encoders for)."""
        return np.asarray(self.resolution, dtype=float) ** 2 / 12.0 + np.asarray(self.noise, dtype=float) ** 2

    def describe(self) -> dict:
        """Every part's fields, by kind (for a summary or a message)."""
        return {"name": self.name, "parts": [{"kind": p.kind, **asdict(p)} for p in self.parts],
                "believed_offset": list(self.believed_offset)}
