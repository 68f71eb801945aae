"""Cartesian tip trajectories with analytic first and second derivatives.

A trajectory maps times ``t`` (shape (N,)) [s] to the tip position, velocity and
acceleration, each of shape (N, 3) [m, m/s, m/s^2], over its time span ``(t0, t1)`` [s].

* :class:`Lissajous`: the paper's Case 1, ``X = X0 + ax sin t``, ``Y = Y0 + ay cos t``,
  ``Z = Z0 + az sin 2t cos 2t``.
* :class:`Waypoints`: straight segments between waypoints with a time scaling: ``cubic``,
  ``s(tau) = 3 tau^2 - 2 tau^3`` (zero velocity at every corner; the paper's Case 2), ``quintic``,
  ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero velocity and acceleration at every corner), or ``linear``
  (constant speed on each segment; a corner where the velocity would jump is refused, naming its time).
* :class:`FunctionPath`: a user's callables r(t), r-dot(t), r-ddot(t).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

import vgt7sim.libm as libm
from vgt7sim.errors import ParameterError, UnknownNameError, check_finite_array
from vgt7sim.planning.tool_axis import axis_angles

#: the time scalings of :class:`Waypoints`
SCALINGS = ("cubic", "quintic", "linear")


@dataclass(frozen=True)
class PathSample:
    """Samples of a trajectory: ``t`` (N,) [s]; ``r``, ``rd``, ``rdd`` (N, 3) [m, m/s, m/s^2].

    A trajectory that also holds the tool axis gives the platform angles that hold it (theta1, theta2) as
    ``angles``, ``angles_d``, ``angles_dd`` (N, 2) [rad, rad/s, rad/s^2] (:mod:`vgt7sim.planning.tool_axis`);
    None for the tip alone.
    """

    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    rdd: np.ndarray
    angles: np.ndarray | None = None
    angles_d: np.ndarray | None = None
    angles_dd: np.ndarray | None = None


@runtime_checkable
class TipPath(Protocol):
    """What the planner needs of a trajectory."""

    @property
    def t_span(self) -> tuple[float, float]:
        """Start and end time [s]."""
        ...

    def sample(self, t: np.ndarray) -> PathSample:
        """Position, velocity and acceleration at times ``t`` (N,) [s]."""
        ...


def path_times(t) -> np.ndarray:
    """The times a path is asked at, checked: finite numbers [s], at least one dimension."""
    return np.atleast_1d(check_finite_array("t", t)).astype(float)


@dataclass(frozen=True)
class Lissajous:
    """The closed spatial curve of the paper's Case 1.

    Attributes:
        centre: (X0, Y0, Z0) [m].
        amplitude: (ax, ay, az) [m].
        duration: length of the time span starting at 0 [s] (2 pi: one loop).
    """

    centre: tuple[float, float, float]
    amplitude: tuple[float, float, float]
    duration: float = 2.0 * np.pi

    @property
    def t_span(self) -> tuple[float, float]:
        return (0.0, float(self.duration))

    def sample(self, t) -> PathSample:
        t = path_times(t)
        x0, y0, z0 = self.centre
        ax, ay, az = self.amplitude
        s, c = np.sin(t), np.cos(t)
        s4, c4 = np.sin(4 * t), np.cos(4 * t)
        # sin 2t cos 2t = sin(4t) / 2
        r = np.stack((x0 + ax * s, y0 + ay * c, z0 + 0.5 * az * s4), axis=-1)
        rd = np.stack((ax * c, -ay * s, 2.0 * az * c4), axis=-1)
        rdd = np.stack((-ax * s, -ay * c, -8.0 * az * s4), axis=-1)
        return PathSample(t=t, r=r, rd=rd, rdd=rdd)


@dataclass(frozen=True)
class Waypoints:
    """Straight segments through waypoints, each with the same time scaling.

    Attributes:
        points: waypoints [m], shape (K, 3), K >= 2.
        durations: duration of each segment [s], shape (K - 1,).
        t0: start time [s].
        scaling: ``"cubic"`` (default), ``"quintic"`` or ``"linear"`` (see the module docstring).
    """

    points: tuple[tuple[float, float, float], ...]
    durations: tuple[float, ...]
    t0: float = 0.0
    scaling: str = "cubic"

    def __post_init__(self) -> None:
        pts = check_finite_array("waypoints", self.points)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
            raise ParameterError(f"waypoints must have shape (K >= 2, 3), got {pts.shape}")
        dur = check_finite_array("durations", self.durations)
        if dur.shape != (pts.shape[0] - 1,) or np.any(dur <= 0):
            raise ParameterError(f"durations must be {pts.shape[0] - 1} positive numbers, got {self.durations!r}")
        if self.scaling not in SCALINGS:
            raise UnknownNameError("time scaling", self.scaling, SCALINGS)
        if self.scaling == "linear":  # constant speed: the velocity must not jump at an inner corner
            vel = np.diff(pts, axis=0) / dur[:, None]
            for k in range(1, len(dur)):
                jump = float(np.linalg.norm(vel[k] - vel[k - 1]))
                if jump > 1e-9 * max(1.0, float(np.abs(vel).max())):
                    t = float(self.t0 + dur[:k].sum())
                    raise ParameterError(
                        f"the path's velocity jumps at t = {t:.6g} s (waypoint {k}): from {np.round(vel[k - 1], 6).tolist()} "
                        f"to {np.round(vel[k], 6).tolist()} m/s, by {jump:.6g} m/s; a linear time scaling needs "
                        "collinear, equally fast segments there (cubic or quintic scaling stop at every waypoint)")

    @property
    def t_span(self) -> tuple[float, float]:
        return (float(self.t0), float(self.t0 + sum(self.durations)))

    def sample(self, t) -> PathSample:
        t = path_times(t)
        pts = np.asarray(self.points, dtype=float)
        dur = np.asarray(self.durations, dtype=float)
        ends = self.t0 + np.cumsum(dur)
        starts = ends - dur
        seg = np.clip(np.searchsorted(ends, t, side="left"), 0, len(dur) - 1)
        # a time exactly on a corner belongs to the segment that ends there
        T = dur[seg]
        tau = np.clip((t - starts[seg]) / T, 0.0, 1.0)
        s, sd, sdd = _scaling(self.scaling, tau, T)
        inside = (t >= self.t0) & (t <= ends[-1])
        sd = np.where(inside, sd, 0.0)
        sdd = np.where(inside, sdd, 0.0)
        delta = pts[seg + 1] - pts[seg]
        r = pts[seg] + s[:, None] * delta
        return PathSample(t=t, r=r, rd=sd[:, None] * delta, rdd=sdd[:, None] * delta)


def _scaling(kind: str, tau: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The time scaling s(tau) in [0, 1] and its time derivatives ds/dt [1/s], d2s/dt2 [1/s^2]."""
    if kind == "linear":
        return tau, 1.0 / T + 0.0 * tau, 0.0 * tau
    if kind == "quintic":
        t3, t4, t5 = (libm.power(tau, k) for k in (3.0, 4.0, 5.0))  # libm's pow: the same on every CPU
        return (10 * t3 - 15 * t4 + 6 * t5, (30 * tau**2 - 60 * t3 + 30 * t4) / T,
                (60 * tau - 180 * tau**2 + 120 * t3) / T**2)
    return 3 * tau**2 - 2 * libm.power(tau, 3.0), (6 * tau - 6 * tau**2) / T, (6 - 12 * tau) / T**2


@dataclass(frozen=True)
class FunctionPath:
    """A user-defined trajectory from callables.

    Attributes:
        r: position function, t (N,) -> (N, 3) [m].
        rd: velocity function [m/s].
        rdd: acceleration function [m/s^2].
        t_span: (t0, t1) [s].
    """

    r: Callable[[np.ndarray], np.ndarray]
    rd: Callable[[np.ndarray], np.ndarray]
    rdd: Callable[[np.ndarray], np.ndarray]
    t_span: tuple[float, float]

    def sample(self, t) -> PathSample:
        t = path_times(t)
        out = []
        for name, f in (("r", self.r), ("rd", self.rd), ("rdd", self.rdd)):
            x = check_finite_array(f"trajectory {name}(t)", f(t))
            if x.shape != (t.size, 3):
                raise ParameterError(f"trajectory {name}(t) must return shape ({t.size}, 3), got {x.shape}")
            out.append(x)
        return PathSample(t, *out)


@dataclass(frozen=True)
class TimeWindow:
    """The first part of a trajectory: the same path on [t0, t_end].

    Attributes:
        base: the full trajectory.
        t_end: end of the window [s] (clipped to the base's span).
    """

    base: TipPath
    t_end: float

    @property
    def t_span(self) -> tuple[float, float]:
        t0, t1 = self.base.t_span
        return (t0, min(t1, max(t0, float(self.t_end))))

    def sample(self, t) -> PathSample:
        return self.base.sample(t)


def sample_times(t_span: tuple[float, float], rate_hz: float) -> np.ndarray:
    """Times ``t0, t0 + 1/rate, ...`` up to and including t1 when it falls on the grid [s]."""
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ParameterError(f"rate_hz must be a finite number > 0, got {rate_hz!r}")
    t0, t1 = t_span
    n = int(np.floor((t1 - t0) * rate_hz + 1e-9)) + 1
    return t0 + np.arange(n) / rate_hz


@dataclass(frozen=True)
class WithAxis:
    """A tip trajectory with the tool axis held on a fixed unit vector ``axis`` (3,) in {0} all along.

    Attributes:
        base: the tip trajectory.
        axis: the unit vector the tool axis holds (a_z > 0).
    """

    base: TipPath
    axis: tuple[float, float, float]

    def __post_init__(self) -> None:
        axis_angles(self.axis)  # a clear error for a vector that is not a unit axis

    @property
    def t_span(self) -> tuple[float, float]:
        return self.base.t_span

    def sample(self, t) -> PathSample:
        s = self.base.sample(t)
        th = np.broadcast_to(axis_angles(self.axis), (len(s.t), 2)).copy()
        zero = np.zeros_like(th)
        return PathSample(t=s.t, r=s.r, rd=s.rd, rdd=s.rdd, angles=th, angles_d=zero, angles_dd=zero.copy())
