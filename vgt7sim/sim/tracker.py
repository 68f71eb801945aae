"""An external tracker: a sensor of the tool tip's position in its own frame, as a calibration measures the robot.

A laser tracker or an optical one stands somewhere near the robot at a pose nobody knows to the micrometre: its
frame {T} has the orientation ``rotation`` (R_0T, its axes in {0}) and the origin ``position`` in the robot's base
frame {0}. It reports the tip as ``R_0T^T (p_tip - position) + n``, ``n`` white noise of ``noise`` [m] RMS per
axis drawn from the run's random source; optionally at its own ``rate_hz`` (a sample every 1 / rate, not every
call) and ``latency_s`` late (what it reports at t is the tip of t - latency). The pose is what a calibration
identifies with the robot's geometry (6 registration parameters); :meth:`Tracker.placed_at_random` stands one at
an unknown pose, a few degrees and centimetres off.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.errors import ParameterError, check_finite_array
from vgt7sim.model.rotations import exp_so3


def rotation_from_vector(rv: np.ndarray) -> np.ndarray:
    """The rotation matrix of a rotation vector (axis times angle [rad]; Rodrigues): the calibration's ``Exp``."""
    return exp_so3(rv)


@dataclass
class Tracker:
    """A tracker of the tool tip (module docstring).

    Attributes:
        rotation: its frame's orientation in {0} (3, 3), a rotation matrix.
        position: its frame's origin in {0} (3,) [m].
        noise: white noise per axis [m] RMS (default 10 um).
        rate_hz: samples per second (None: one at every call).
        latency_s: how late each sample is reported [s] (0: at once).
    """

    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    noise: float = 10e-6
    rate_hz: float | None = None
    latency_s: float = 0.0
    _rng: np.random.Generator | None = field(default=None, init=False, repr=False, compare=False)
    _history: deque = field(default_factory=deque, init=False, repr=False, compare=False)
    _next_sample: float = field(default=-math.inf, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        r = check_finite_array("tracker rotation", self.rotation, (3, 3))
        if np.abs(r.T @ r - np.eye(3)).max() > 1e-9 or np.linalg.det(r) < 0:
            raise ParameterError("tracker rotation must be a rotation matrix (orthonormal, det +1)")
        self.rotation = r
        self.position = check_finite_array("tracker position", self.position, (3,))
        for name in ("noise", "latency_s"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, int | float) or not (math.isfinite(x) and x >= 0):
                raise ParameterError(f"tracker {name} must be a finite number >= 0, got {x!r}")
        if self.rate_hz is not None and (isinstance(self.rate_hz, bool) or not isinstance(self.rate_hz, int | float)
                                         or not (math.isfinite(self.rate_hz) and self.rate_hz > 0)):
            raise ParameterError(f"tracker rate_hz must be a finite number > 0 [Hz] or None, got {self.rate_hz!r}")

    @classmethod
    def placed_at_random(cls, rng: np.random.Generator, *, angle_deg: float = 3.0, offset_m: float = 0.05,
                         **kwargs) -> Tracker:
        """A tracker at an unknown pose: rotated by about ``angle_deg`` about a random axis and moved by about
        ``offset_m`` along a random direction from {0} (both normal draws of that RMS)."""
        rv = rng.normal(0.0, math.radians(angle_deg) / math.sqrt(3.0), 3)
        p = rng.normal(0.0, offset_m / math.sqrt(3.0), 3)
        return cls(rotation=rotation_from_vector(rv), position=p, **kwargs)

    def reset(self, rng: np.random.Generator) -> None:
        """Start again: ``rng``, the run's random source for the tracker (seeded); no sample taken yet."""
        self._rng = rng
        self._history = deque()
        self._next_sample = -math.inf

    def exact(self, tip: np.ndarray) -> np.ndarray:
        """The tip ``tip`` (3,) [m, in {0}] in the tracker's frame, without noise."""
        return la.matmul(self.rotation.T, np.asarray(tip, dtype=float) - self.position)

    def measure(self, t: float, tip: np.ndarray) -> np.ndarray | None:
        """The tracker's report at time ``t`` [s] of the tip ``tip`` (3,) [m, in {0}] now: a (3,) measurement in its
        frame [m], or None when it has no sample to report yet (its rate, its latency)."""
        if self._rng is None:
            raise ParameterError("tracker.reset(rng) must come before tracker.measure()")
        tip = check_finite_array("tip", tip, (3,))
        if t + 1e-12 >= self._next_sample:  # a sample taken now
            self._history.append((t, self.exact(tip) + self._rng.normal(0.0, 1.0, 3) * self.noise))
            self._next_sample = t + (1.0 / self.rate_hz if self.rate_hz else 0.0)
        due = t - self.latency_s + 1e-12
        out = None
        while self._history and self._history[0][0] <= due:
            out = self._history.popleft()[1]
        return out
