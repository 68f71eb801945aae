"""Sensor parts: encoders (quantization and white noise on q) and the velocity the controller gets.

A real VGT-7 measures its legs with linear encoders and its twist with a rotary one; the controller's q-dot is
then not measured at all but estimated from the encoder counts. :class:`Encoders` is that sensor:

* **quantization**: ``q_m = res * round((q + n) / res)`` per joint (``res`` [m] for a leg, ``2 pi / counts`` [rad]
  for the twist; 0: not quantized), rounding to the nearest count (an encoder whose zero is calibrated);
* **white noise** ``n ~ N(0, noise^2)`` per joint and sample, drawn from the run's sensor random source (seeded);
* **zero offsets**: each encoder reads its joint plus a constant ``offset`` (the leg length or twist angle where it
  reads zero is not where the model thinks; a calibration identifies it), ``q_m = q + offset`` before the noise and
  the counts;
* **velocity** (:data:`VELOCITY_ESTIMATES`):

  - ``true``: MuJoCo's exact q-dot (an ideal tachometer);
  - ``difference``: the backward difference of the measured positions, ``(q_m,k - q_m,k-1) / T``; it is the mean
    velocity over the last period, so it lags the true one by half a period;
  - ``filtered``: that difference through a first-order low pass of cut-off ``cutoff_hz``, discretised exactly at
    the control rate, ``v_k = v_k-1 + beta (d_k - v_k-1)``, ``beta = 1 - exp(-2 pi f_c T)``; its linear model
    is :meth:`EncoderInfo.linearize`.

  The first sample has no previous one: the estimate is zero there (every run starts at rest).

The controller learns how its q-dot is estimated from :meth:`Encoders.describe` (an :class:`EncoderInfo` in its
``Setup.hardware``), never from the plant; the zero offsets are the plant's truth, not told (a controller knows the
offsets its model believes, ``Params.encoder_offset``). :meth:`EncoderInfo.linearize` is the estimate's linear model
(quantization and noise left out: they set an error floor, not stability).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from vgt7sim.errors import ParameterError
from vgt7sim.hardware.contract import PartInfo
from vgt7sim.hardware.part import Sensor, per_joint
from vgt7sim.lti import LinearJoint, difference_blend
from vgt7sim.params import ENCODER_OFFSET_LIMIT

#: How the controller's q-dot may be estimated.
VELOCITY_ESTIMATES = ("true", "difference", "filtered")


@dataclass(frozen=True)
class IdealSensor(Sensor):
    """The plant's exact joints, at the instant of the control step (nothing to describe: exact)."""

    def measure(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return q, qd

    def describe(self) -> None:
        return None


@dataclass(frozen=True)
class EncoderInfo(PartInfo):
    """What a controller may know of :class:`Encoders`: the counts, the noise and how q-dot is estimated.

    Attributes:
        resolution: one count per joint (7,) [m, rad] (0: not quantized).
        noise: RMS white noise per joint (7,) [m, rad].
        velocity: one of :data:`VELOCITY_ESTIMATES`.
        velocity_cutoff_hz: the low pass of the ``filtered`` estimate [Hz] (None otherwise).
    """

    kind: ClassVar[str] = "encoders"
    role: ClassVar[str] = "sensor"

    resolution: tuple[float, ...] = (0.0,) * 7
    noise: tuple[float, ...] = (0.0,) * 7
    velocity: str = "true"
    velocity_cutoff_hz: float | None = None

    def linearize(self, period: float, substeps: int) -> tuple[LinearJoint, ...]:
        """Per joint: the exact joints (``true``: no state), or the estimate ``v_k = (1 - beta) v_k-1 + beta (q_k -
        q_k-1) / T`` (``beta`` 1 for the plain difference) with the states ``[q_k-1, v_k-1]``; input the true
        ``[q, q-dot]``, output the measured ones."""
        if self.velocity == "true":
            sys = LinearJoint(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.eye(2))
            return (sys,) * 7
        beta = difference_blend(self.velocity_cutoff_hz, period) if self.velocity == "filtered" else 1.0
        c = np.array([[0.0, 0.0], [-beta / period, 1.0 - beta]])
        d = np.array([[1.0, 0.0], [beta / period, 0.0]])
        return (LinearJoint(c, d, c, d),) * 7  # the next state is [q, v] measured now: the output itself


@dataclass
class Encoders(Sensor):
    """Encoders on the seven joints, and the velocity estimate the controller gets (see the module docstring).

    Attributes:
        resolution: one count per joint (7,) (or one number for all) [m for a leg, rad for the twist]; 0: none.
        noise: RMS white noise per joint (7,) [m, rad], added before quantization; 0: none.
        offset: the zero offset of each encoder (7,) [m, rad]: it reads the true joint plus this; 0: none.
        velocity: one of :data:`VELOCITY_ESTIMATES`.
        cutoff_hz: the low pass of the ``filtered`` estimate [Hz] (only for it).
    """

    resolution: np.ndarray = field(default_factory=lambda: np.zeros(7))
    noise: np.ndarray = field(default_factory=lambda: np.zeros(7))
    velocity: str = "true"
    cutoff_hz: float | None = None
    offset: np.ndarray = field(default_factory=lambda: np.zeros(7))
    _rng: np.random.Generator | None = field(default=None, init=False, repr=False, compare=False)
    _prev: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.resolution = per_joint("encoder resolution", self.resolution)
        self.noise = per_joint("encoder noise", self.noise)
        try:
            off = np.array(np.broadcast_to(np.asarray(self.offset, dtype=float), (7,)))
        except (TypeError, ValueError):
            raise ParameterError(f"encoder offset must be a number or 7 numbers [m, rad], got {self.offset!r}") from None
        if not np.isfinite(off).all() or (np.abs(off) > ENCODER_OFFSET_LIMIT).any():
            i = int(np.flatnonzero(~np.isfinite(off) | (np.abs(off) > ENCODER_OFFSET_LIMIT))[0])
            raise ParameterError(f"encoder offset[{i}] = {float(off[i])!r} must be finite and within "
                                 f"+-{ENCODER_OFFSET_LIMIT:g} [m, rad]")
        self.offset = off
        self._offset = bool(off.any())
        if self.velocity not in VELOCITY_ESTIMATES:
            raise ParameterError(f"velocity estimate must be one of {', '.join(VELOCITY_ESTIMATES)}, "
                                 f"got {self.velocity!r}")
        if self.velocity == "filtered":
            c = self.cutoff_hz
            if isinstance(c, bool) or not isinstance(c, int | float) or not (math.isfinite(c) and c > 0):
                raise ParameterError(f"the filtered velocity estimate needs cutoff_hz, a finite number > 0 [Hz], "
                                     f"got {c!r}")
            self.cutoff_hz = float(c)
        elif self.cutoff_hz is not None:
            raise ParameterError(f"cutoff_hz is for the filtered velocity estimate only (velocity = "
                                 f"{self.velocity!r}), got {self.cutoff_hz!r}")
        self._quantized = self.resolution > 0
        self._all_quantized = bool(self._quantized.all())
        self._any_quantized = bool(self._quantized.any())
        self._res = np.where(self._quantized, self.resolution, 1.0)
        self._noisy = bool((self.noise > 0).any())

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._prev = None

    def position(self, q: np.ndarray) -> np.ndarray:
        """The measured positions of the true ``q`` (the offset added, noise drawn from the run's source, then
        quantized)."""
        if self._offset:
            q = q + self.offset
        if self._noisy:
            q = q + self._rng.normal(0.0, 1.0, 7) * self.noise
        if self._all_quantized:
            q = np.round(q / self._res) * self._res
        elif self._any_quantized:
            q = np.where(self._quantized, np.round(q / self._res) * self._res, q)
        return q

    def measure(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qm = self.position(q)
        if self.velocity == "true":
            return qm, qd
        prev = self._prev
        if prev is None:
            v = np.zeros(7)
        else:
            t0, q0, v0 = prev
            dt = t - t0
            if not dt > 0:
                raise ParameterError(f"encoders measured twice at t = {t!r} s: a velocity estimate needs time to "
                                     "advance between measurements")
            v = (qm - q0) / dt
            if self.velocity == "filtered":
                v = v0 + difference_blend(self.cutoff_hz, dt) * (v - v0)
        self._prev = (t, qm, v)
        return qm, v

    def describe(self) -> EncoderInfo:
        """What a controller may know of this sensor (the offsets are not told: they are the plant's truth)."""
        return EncoderInfo(resolution=tuple(self.resolution.tolist()), noise=tuple(self.noise.tolist()),
                           velocity=self.velocity, velocity_cutoff_hz=self.cutoff_hz)

    def __repr__(self) -> str:
        res = ", ".join(f"{x:.3g}" for x in self.resolution)
        noise = "" if not self._noisy else ", noise [" + ", ".join(f"{x:.3g}" for x in self.noise) + "]"
        if self._offset:
            noise += ", offset [" + ", ".join(f"{x:.3g}" for x in self.offset) + "]"
        vel = self.velocity + ("" if self.cutoff_hz is None else f" {self.cutoff_hz:g} Hz")
        return f"Encoders(resolution [{res}]{noise}, velocity {vel})"
