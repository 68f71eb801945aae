"""A drilling task's feed: where it is slowed (:func:`feed_zones`) and the feed in time (:func:`feed_pieces`).

A surgeon slows the feed where the bone would push harder than the tool may (the thrust drives the lateral force
that moves the hole sideways) and where the far cortex may give way (the thrust lost at once is the plunge). The
zones are depths; in time, each change of feed is a smooth ramp of the task's ``ramp_time``, placed so that the
slower feed holds over the whole zone that asks for it.
"""

from __future__ import annotations

import numpy as np

import vgt7sim.libm as libm
from vgt7sim.errors import ParameterError

#: The slowest feed a feed plan may ask [m/s].
MIN_FEED_RATE = 1.0e-6


def check_feed_plan(task) -> None:
    """The feed plan's fields of a drilling task checked (its numbers' signs are checked with the task's others).

    Raises:
        ParameterError: naming the field and what is expected.
    """
    if not isinstance(task.stop_on_breakthrough, bool):
        raise ParameterError(f"drilling task stop_on_breakthrough must be true or false, got "
                             f"{task.stop_on_breakthrough!r}")
    if not (0.5 <= task.feed_exponent <= 1.5):
        raise ParameterError(f"drilling task feed_exponent must be in [0.5, 1.5] (published bone: 0.8-1), got "
                             f"{task.feed_exponent!r}")
    if not task.detection_drop < 1.0:
        raise ParameterError(f"drilling task detection_drop must be a share in (0, 1), got {task.detection_drop!r}")
    if (task.plunge_allowed > 0) != (task.plunge_per_newton > 0):
        raise ParameterError("drilling task: plunge_allowed and plunge_per_newton go together (the allowed plunge "
                             "and the robot's plunge per newton set the breakthrough feed); got "
                             f"{task.plunge_allowed!r} and {task.plunge_per_newton!r}")


def check_slowest(task, zones) -> None:
    """A feed plan whose slowest feed is below :data:`MIN_FEED_RATE` is refused, naming what slowed it."""
    slowest = min(v for _, v in zones)
    if slowest < MIN_FEED_RATE:
        raise ParameterError(f"the drilling task's feed plan slows to {slowest:.3g} m/s (thrust_allowed "
                             f"{task.thrust_allowed:g} N, plunge_allowed {task.plunge_allowed:g} m); at least "
                             f"{MIN_FEED_RATE:g} m/s is taken (a feed slower than a micrometre a second does not cut)")


def feed_zones(task) -> tuple[tuple[float, float], ...]:
    """A drilling task's feed plan over depth: ``(from depth [m], feed [m/s])`` each, from the standoff on. The feed
    rate everywhere, slowed where a layer under the drill point would push more than ``thrust_allowed`` (to the feed
    at which the hardest layer under the point gives that thrust) and over the breakthrough window (to the
    :attr:`breakthrough_feed`). One zone: the constant feed of the shipped task."""
    cuts = {-task.standoff}
    top = 0.0
    layers = []
    for i, layer in enumerate(task.layers):
        # the point pushes on the layer from the apex's entry until it has left it (the last: until through)
        end = top + layer.thickness + task.point_length if i + 1 < len(task.layers) else task.through_depth
        layers.append((top, end, layer.thrust_coefficient))
        cuts.update((top, end))
        top += layer.thickness
    window = task.breakthrough_window
    if window is not None:
        cuts.update(window)
    cuts = sorted(c for c in cuts if -task.standoff <= c < task.depth)
    zones: list[tuple[float, float]] = []
    for i, lo in enumerate(cuts):
        hi = cuts[i + 1] if i + 1 < len(cuts) else task.depth
        feed = task.feed_rate
        if task.thrust_allowed > 0:
            # the point spans [d - L_p, d] for d in [lo, hi): the layers it may touch
            touched = [c for a, b, c in layers if a < hi and b > lo and c > 0]
            if touched:
                feed = min(feed, task.feed_for(task.thrust_allowed, max(touched)))
        if window is not None and hi > window[0] and lo < window[1]:
            feed = min(feed, task.breakthrough_feed)
        if zones and zones[-1][1] == feed:
            continue
        zones.append((lo, feed))
    return tuple(zones)


def ramp(v0: float, v1: float, u: np.ndarray, tr: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth change of feed from ``v0`` to ``v1`` over ``tr`` [s], ``v = v0 + (v1 - v0) (3x^2 - 2x^3)``: the
    distance, feed and acceleration ``u`` [s] into it."""
    x = np.clip(u / tr, 0.0, 1.0)
    x3, x4 = libm.power(x, 3.0), libm.power(x, 4.0)  # libm's pow: the same on every CPU
    return (v0 * u + (v1 - v0) * tr * (x3 - 0.5 * x4), v0 + (v1 - v0) * (3 * x**2 - 2 * x3),
            (v1 - v0) / tr * (6 * x - 6 * x**2))


def feed_pieces(zones, start: float, end: float, tr: float, t0: float) -> tuple:
    """The feed of ``zones`` in time: ``(t start [s], duration [s], depth at start [m], v0, v1 [m/s])`` each, a
    cruise where ``v0 == v1`` and a ramp of ``tr`` otherwise. Slowing down ends as a zone starts (the slower feed
    holds in it), speeding up starts as it starts; the feed starts from rest at ``start`` and stops at ``end``.

    Raises:
        ParameterError: a zone too short for its ramps (a shorter ramp_time fits it).
    """
    feeds = [0.0, *(f for _, f in zones), 0.0]
    bounds = [start, *(d for d, _ in zones[1:]), end]
    pieces: list[tuple[float, float, float, float, float]] = []
    t, d = t0, start
    for k in range(1, len(feeds) - 1):
        v_in, v, v_out = feeds[k - 1], feeds[k], feeds[k + 1]
        # the ramp into this zone: at its start when speeding up (or from rest), before it when slowing down
        if v > v_in:
            pieces.append((t, tr, d, v_in, v))
            t, d = t + tr, d + 0.5 * (v_in + v) * tr
        # the ramp out of it ends at its end when slowing down, starts there when speeding up
        stop = bounds[k] - (0.5 * (v + v_out) * tr if v_out < v else 0.0)
        if stop < d - 1e-12:
            raise ParameterError(f"the drilling task's feed zone from {bounds[k - 1] * 1e3:.3f} mm to "
                                 f"{bounds[k] * 1e3:.3f} mm at {v * 1e3:.3g} mm/s is too short for its ramps of "
                                 f"{tr:g} s; a shorter ramp_time fits it")
        cruise = max(0.0, stop - d) / v
        pieces.append((t, cruise, d, v, v))
        t, d = t + cruise, d + v * cruise
        if v_out < v:
            pieces.append((t, tr, d, v, v_out))
            t, d = t + tr, d + 0.5 * (v + v_out) * tr
    return tuple(pieces)


def pieces_at(pieces, t: np.ndarray, tr: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth [m], feed [m/s] and acceleration [m/s^2] of the feed ``pieces`` (:func:`feed_pieces`) at ``t``."""
    d, v, a = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    starts = np.array([p[0] for p in pieces])
    idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(pieces) - 1)
    for i, (ts, dur, d0, v0, v1) in enumerate(pieces):
        m = idx == i
        if not m.any():
            continue
        u = np.clip(t[m] - ts, 0.0, dur)
        if v0 == v1:
            d[m], v[m], a[m] = d0 + v0 * u, v0, 0.0
        else:
            dd, vv, aa = ramp(v0, v1, u, tr)
            d[m], v[m], a[m] = d0 + dd, vv, aa
    return d, v, a
