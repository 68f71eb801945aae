"""Encoders that read through backlash: a user's own sensor part, in one file, run with no edit to vgt7sim.

Each joint's encoder scale is coupled to its joint through a play of ``dead_band_counts`` counts: the scale stays
where it is until the joint has moved across the dead band, then it is pushed along from the band's edge (the play
operator, ``c_k = clip(c_k-1, q_k - w/2, q_k + w/2)``, ``w`` the dead band [m, rad]). The reading is the scale's
position in whole counts; q-dot is the backward difference of the readings over the control period.

Use it from a hardware file (``backlash.toml`` beside this file)::

    [sensor]
    kind = "backlash_encoder.py:BacklashEncoder"
    resolution = [1e-7, 1e-7, 1e-7, 1e-7, 1e-7, 1e-7, 6e-6]
    dead_band_counts = 1.0

A play has no linear model (its effect depends on the motion's amplitude), so :meth:`BacklashInfo.linearize`
returns None and ``vgt7sim analyze`` says so. ``dob-hw`` designs from the counts and the differenced velocity it
is told (the fields it shares with the shipped encoders' description).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from vgt7sim import Option, ParameterError
from vgt7sim.hardware import EncoderInfo, Sensor


@dataclass(frozen=True)
class BacklashInfo(EncoderInfo):
    """What a controller may know: the counts, a differenced velocity, and the dead band [counts]."""

    kind: ClassVar[str] = "backlash-encoders"
    dead_band_counts: float = 1.0

    def linearize(self, period: float, substeps: int) -> None:
        return None  # a play is not linear


def _seven(value) -> bool:
    return isinstance(value, float) or (isinstance(value, list) and len(value) == 7)


@dataclass
class BacklashEncoder(Sensor):
    """Encoders through a play (module docstring).

    Attributes:
        resolution: one count per joint [m for a leg, rad for the twist]: 7 numbers, or one for every joint.
        dead_band_counts: the play's width [counts].
    """

    options: ClassVar[dict[str, Option]] = {
        "resolution": Option((1e-7,) * 6 + (6e-6,), (float, list), "m, rad", "one count per joint (7 numbers, or one)",
                             check=lambda v: None if _seven(v) else "must be a number or 7 numbers"),
        "dead_band_counts": Option(1.0, (float,), "counts", "width of the play",
                                   check=lambda v: None if v >= 0 else "must be >= 0"),
    }

    resolution: object = (1e-7,) * 6 + (6e-6,)
    dead_band_counts: float = 1.0
    _contact: np.ndarray | None = field(default=None, init=False, repr=False)
    _prev: tuple | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        res = np.array(np.broadcast_to(np.asarray(self.resolution, dtype=float), (7,)))
        if not (np.isfinite(res).all() and (res > 0).all()):
            raise ParameterError(f"backlash encoder: resolution must be 7 finite numbers > 0 [m, rad], got {res}")
        self.resolution = res
        self._half = 0.5 * self.dead_band_counts * res

    def reset(self, rng: np.random.Generator) -> None:
        self._contact, self._prev = None, None

    def position(self, q: np.ndarray) -> np.ndarray:
        """The reading of the true ``q`` (7,): the scale pushed across the play, then whole counts."""
        c = q.copy() if self._contact is None else np.clip(self._contact, q - self._half, q + self._half)
        self._contact = c
        return np.round(c / self.resolution) * self.resolution

    def measure(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qm = self.position(q)
        v = np.zeros(7) if self._prev is None else (qm - self._prev[1]) / (t - self._prev[0])
        self._prev = (t, qm)
        return qm, v

    def describe(self) -> BacklashInfo:
        return BacklashInfo(resolution=tuple(self.resolution.tolist()), velocity="difference",
                            dead_band_counts=self.dead_band_counts)
