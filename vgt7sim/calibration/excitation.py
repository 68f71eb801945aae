"""Excitation trajectories for the dynamic identification (:mod:`vgt7sim.calibration.drive_fit`): a finite Fourier
series on each joint, faded in and out, inside the joint limits and the assemblable region, chosen among random
candidates by the condition number of the regressor it would give.

Each joint follows (Swevers et al.'s periodic excitation, here windowed so that it starts and ends at rest)

    q_j(t) = q0_j + w(t) sum_{l=1..H} (a_jl sin(l w0 t) + b_jl cos(l w0 t)),

with ``w`` a ramp of ``ramp`` seconds at each end, ``x / 2 pi - sin(x) / 2 pi`` for ``x = 2 pi u / ramp``, whose
first and second derivatives vanish at both of its ends: the motion starts and ends at rest, and the acceleration
is continuous. Its velocity and acceleration are exact (the product rule), so the plan the controller tracks is
consistent. Pure numpy on the controller's kinematics: it never
reaches MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vgt7sim.calibration.poses import assembly_quality
from vgt7sim.errors import CalibrationError
from vgt7sim.model.kinematics import forward_kinematics
from vgt7sim.params import Params, legs_and_twist
from vgt7sim.planning.planner import JointPlan

#: Peak speed of the excitation on each joint [m/s x 6, rad/s].
PEAK_SPEED = legs_and_twist(0.06, 1.5)
#: Fraction of each joint's range kept clear of its limits.
MARGIN = 0.1
#: The smallest sine of a triangle's angle along the trajectory (:func:`~vgt7sim.calibration.poses.assembly_quality`).
MIN_SINE = 0.3


@dataclass(frozen=True)
class Excitation:
    """A windowed finite Fourier series on each joint (module docstring).

    Attributes:
        q0: the centre and the start (7,) [m, rad].
        a, b: sine and cosine amplitudes (7, H) [m, rad].
        base_hz: the fundamental ``w0 / 2 pi`` [Hz].
        duration: [s].
        ramp: the fade at each end [s].
    """

    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    base_hz: float
    duration: float
    ramp: float

    def _window(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r, d = self.ramp, self.duration
        w, w1, w2 = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
        for mask, u, sign in ((t < r, t, 1.0), (t > d - r, d - t, -1.0)):
            x = 2.0 * np.pi * u[mask] / r
            w[mask] = (x - np.sin(x)) / (2.0 * np.pi)
            w1[mask] = sign * (1.0 - np.cos(x)) / r
            w2[mask] = 2.0 * np.pi * np.sin(x) / r**2
        return w, w1, w2

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, q-dot, q-ddot)`` at the times ``t`` (N,), each (N, 7)."""
        t = np.asarray(t, dtype=float)
        h = np.arange(1, self.a.shape[1] + 1)
        wl = 2.0 * np.pi * self.base_hz * h  # (H,)
        s, c = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))  # (N, H)
        f = s @ self.a.T + c @ self.b.T
        f1 = (c * wl) @ self.a.T - (s * wl) @ self.b.T
        f2 = -(s * wl**2) @ self.a.T - (c * wl**2) @ self.b.T
        w, w1, w2 = (x[:, None] for x in self._window(t))
        return self.q0 + w * f, w1 * f + w * f1, w2 * f + 2.0 * w1 * f1 + w * f2

    def plan(self, params: Params, rate_hz: float) -> JointPlan:
        """The excitation as a joint plan at ``rate_hz``, with the tip path the model's kinematics give it."""
        n = int(round(self.duration * rate_hz)) + 1
        t = np.arange(n) / rate_hz
        q, qd, qdd = self.sample(t)
        r = forward_kinematics(q, params, check=False).tip
        rd, rdd = np.gradient(r, t, axis=0), np.gradient(np.gradient(r, t, axis=0), t, axis=0)
        return JointPlan(t=t, q=q, qd=qd, qdd=qdd, r=r, rd=rd, rdd=rdd, multipliers=np.zeros((n, 3)),
                         at_limit=np.zeros((n, 7), dtype=bool), rate_hz=rate_hz, stats={"excitation": True})


def random_excitation(params: Params, rng: np.random.Generator, *, duration: float = 20.0, base_hz: float = 0.2,
                      harmonics: int = 5, ramp: float = 1.0) -> Excitation:
    """A random excitation scaled to the limits less :data:`MARGIN`, :data:`PEAK_SPEED` and the assemblable region.

    Raises:
        CalibrationError: bad arguments, or no scaling keeps the triangles at sines >= :data:`MIN_SINE`.
    """
    if not (math.isfinite(duration) and 2.0 * ramp < duration <= 600.0 and ramp > 0):
        raise CalibrationError(f"an excitation lasts more than twice its ramp ({ramp!r} s) and at most 600 s, got "
                               f"{duration!r} s")
    if not (isinstance(harmonics, int) and 1 <= harmonics <= 50 and 0 < base_hz <= 5.0):
        raise CalibrationError(f"an excitation has 1 to 50 harmonics of a base frequency in (0, 5] Hz, got {harmonics!r}"
                               f" of {base_hz!r} Hz")
    q0 = params.q_home
    half = (0.5 - MARGIN) * (params.upper - params.lower)
    a = rng.normal(size=(7, harmonics)) / np.arange(1, harmonics + 1)
    b = rng.normal(size=(7, harmonics)) / np.arange(1, harmonics + 1)
    exc = Excitation(q0=q0, a=a, b=b, base_hz=base_hz, duration=duration, ramp=ramp)
    t = np.linspace(0.0, duration, int(duration * 100) + 1)
    q, qd, _ = exc.sample(t)
    scale = np.minimum(half / np.abs(q - q0).max(axis=0), PEAK_SPEED / np.abs(qd).max(axis=0))
    for _ in range(30):
        exc = Excitation(q0=q0, a=a * scale[:, None], b=b * scale[:, None], base_hz=base_hz, duration=duration,
                         ramp=ramp)
        quality = assembly_quality(exc.sample(t)[0], params)
        if np.nan_to_num(quality, nan=0.0).min() >= MIN_SINE:
            return exc
        scale[:6] *= 0.85  # the legs' motion shrinks until every triangle stays well formed
    raise CalibrationError(f"no scaling of the excitation keeps every triangle's sines >= {MIN_SINE}")
