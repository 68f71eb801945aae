"""The drilling task: a hole along an axis through a bone plate, with the thrust dropping at breakthrough.

The tool approaches the entry point along the drill axis, feeds at a constant rate through the plate (two
cortical layers round a cancellous one), stops at the planned depth, dwells, and retracts. The tool axis (u3 of
frame {3}) is held on the drill axis all along (:mod:`vgt7sim.planning.tool_axis`).

Depth is measured along the axis from the entry point, ``d = (P - entry) . a``. The depth profile d(t):

* approach: quintic, rest to rest, from ``-start_distance`` to ``-standoff`` in ``approach_time``;
* feed: from ``-standoff`` to ``depth`` at ``feed_rate``, the rate ramped up and down in ``ramp_time`` each
  (``v = feed_rate * (3 x^2 - 2 x^3)``, so that the acceleration is continuous);
* dwell at ``depth`` for ``dwell``;
* retract: quintic, rest to rest, back to ``-start_distance`` in ``retract_time``.

The tool force (plant side only; no controller knows it, architecture rule 6) is

    f = -F_t a + f_lat + f_d,    F_t = v_cmd(t)+ * sum_i c_i * (length of the drill point inside layer i) / L_p,

with ``v_cmd`` the commanded feed rate of the profile (thrust grows with feed rate: a quasi-static model; the
thrust does not follow the tip's own velocity, so the plant's step response to it stays the controller's), ``c_i``
each layer's thrust coefficient, and the drill point of length ``L_p`` spanning ``[d - L_p, d]``: the thrust
starts as the point enters the near cortex, and changes from layer to layer as the point crosses. At
*breakthrough* the far cortex gives way: when the bone left under the apex is thinner than ``cap`` (depth
``T - cap``, ``T`` the plate's thickness), that cap fractures and the thrust drops to zero at once, the sudden
drop that makes a hand-held drill plunge. With ``cap = 0`` the point cuts through instead, and the thrust falls
to zero between depth ``T`` (the apex leaves the far cortex) and ``T + L_p`` (the whole point is through).
``f_lat`` is a lateral force of ``lateral_ratio * F_t`` across the
axis turning at the spindle speed (torque-induced), and ``f_d`` the uniform disturbance of eq 16 (``eta`` per
axis).

Every constant is a field of :class:`DrillingTask` with its unit; all are *assumed*, of the order of published
surgical-drilling measurements (feed about 1 mm/s, thrust 10-40 N in cortical bone; see the docs' drilling page
for the sources). A user's own task is a TOML file of the same fields (:mod:`vgt7sim.tasks.drilling.file`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

import vgt7sim.libm as libm
import vgt7sim.linalg as la
from vgt7sim.control.base import Diagnostic
from vgt7sim.errors import ParameterError
from vgt7sim.planning.paths import PathSample, WithAxis, path_times
from vgt7sim.planning.tool_axis import axis_from_tilt, check_axis
from vgt7sim.tasks.base import Column, ForceStatistics, Overlay, Task, TipState, ToolForce
from vgt7sim.tasks.drilling.feed import check_feed_plan, check_slowest, feed_pieces, feed_zones, pieces_at
from vgt7sim.tasks.drilling.metrics import COLUMNS, SUPERVISED_COLUMNS, drilling_metrics

#: Bounds of a task's values that no drilling reaches: the thrust [N] (also the disturbance's bound), the feed rate
#: [m/s] and the spindle speed [rev/s] (60 000 rpm).
MAX_THRUST, MAX_FEED_RATE, MAX_SPINDLE_SPEED = 500.0, 0.05, 1000.0
#: colours (RGBA) of the rendered plate, planned axis and drill bit
PLATE_RGBA = (0.93, 0.86, 0.70, 0.6)
AXIS_RGBA = (0.85, 0.10, 0.10, 1.0)
BIT_RGBA = (0.70, 0.72, 0.78, 1.0)
#: half-width of the rendered plate, radius and length of the rendered bit [m]
PLATE_HALF_WIDTH, BIT_RADIUS, BIT_LENGTH = 0.015, 1.25e-3, 0.02


@dataclass(frozen=True)
class Layer:
    """One layer of the plate.

    Attributes:
        name: e.g. ``cortical``.
        thickness: along the axis [m].
        thrust_coefficient: thrust per feed rate [N/(m/s)] (2e4: 20 N at 1 mm/s).
    """

    name: str
    thickness: float
    thrust_coefficient: float


#: The default plate (assumed): near cortex, cancellous bone, far cortex.
DEFAULT_LAYERS = (Layer("cortical", 1.5e-3, 2.0e4), Layer("cancellous", 2.5e-3, 4.0e3), Layer("cortical", 1.5e-3, 2.0e4))


@dataclass(frozen=True)
class DrillingTask(Task):
    """A drilling task; every field is *assumed* (see the module docstring).

    Attributes:
        name: the task's name (run labels).
        case: the case study whose gains, GA bounds and threshold the controllers use.
        entry: entry point on the plate's near surface, in {0} [m].
        axis: drill axis, a unit vector in {0} with a_z > 0 (the feed direction).
        start_distance: where the tool starts, before the entry along the axis [m].
        standoff: where the approach ends and the feed starts, before the entry [m].
        approach_time: [s].
        feed_rate: [m/s].
        ramp_time: time to reach the feed rate and to stop from it [s].
        depth: planned depth past the entry [m].
        dwell: [s].
        retract_time: [s].
        layers: the plate, from the near surface.
        point_length: axial length of the drill point (cone) [m].
        cap: thickness of far cortex left under the apex at which it fractures [m] (0: the point cuts through).
        lateral_ratio: lateral force over thrust [-].
        spindle_speed: [rev/s].
        eta: disturbance bound per axis [N].
        feed_exponent: ``n`` of the thrust's law in the feed, ``F = c v_ref (v / v_ref)^n`` [-] (1: proportional,
            the shipped task's; published cortical-bone data rise less than in proportion).
        reference_feed: ``v_ref`` of that law [m/s] (the feed at which ``c v_ref`` is the thrust).
        thrust_allowed: the most thrust the feed may ask [N] (0: no cap): in each layer the feed is slowed to the
            feed at which the layer gives this thrust (:meth:`feed_zones`).
        plunge_allowed: the plunge allowed at breakthrough [m] (0: the feed is not slowed there); with
            ``plunge_per_newton`` it sets the feed over the window where the far cortex may end.
        plunge_per_newton: the plunge per newton of thrust lost at breakthrough [m/N], of the robot and controller
            that drill (measured: a run of the task at a known thrust; the task file says which).
        breakthrough_uncertainty: the far cortex gives way within +- this of its nominal depth [m] (the layers'
            thicknesses, each known only to within some tenths of a millimetre): the window the feed is slowed over.
        stop_on_breakthrough: a supervisor watches the controller's disturbance estimate and stops the feed
            where the thrust drops (:class:`~vgt7sim.tasks.drilling.supervisor.BreakthroughStop`).
        detection_drop: the share of the thrust, as estimated, whose loss within the window calls breakthrough [-].
    """

    @property
    def columns(self) -> tuple[Column, ...]:  # type: ignore[override]
        """The drilling table's columns, and the supervisor's where the task has one."""
        return COLUMNS + (SUPERVISED_COLUMNS if self.stop_on_breakthrough else ())

    name: str = "drilling"
    case: int = 2
    entry: tuple[float, float, float] = (0.0, 0.0, 0.60)
    axis: tuple[float, float, float] = tuple(float(x) for x in axis_from_tilt(math.radians(10.0), math.radians(45.0)))
    start_distance: float = 5.0e-3
    standoff: float = 0.5e-3
    approach_time: float = 1.0
    feed_rate: float = 1.0e-3
    ramp_time: float = 0.2
    depth: float = 6.5e-3
    dwell: float = 0.3
    retract_time: float = 1.0
    layers: tuple[Layer, ...] = DEFAULT_LAYERS
    point_length: float = 0.75e-3
    cap: float = 0.25e-3
    lateral_ratio: float = 0.1
    spindle_speed: float = 1000.0 / 60.0
    eta: float = 1.0
    feed_exponent: float = 1.0
    reference_feed: float = 1.0e-3
    thrust_allowed: float = 0.0
    plunge_allowed: float = 0.0
    plunge_per_newton: float = 0.0
    breakthrough_uncertainty: float = 0.0
    stop_on_breakthrough: bool = False
    detection_drop: float = 0.5
    _phase_times: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _feed_plan: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "axis", tuple(float(x) for x in check_axis(self.axis, "drilling axis")))
        for name in ("start_distance", "standoff", "approach_time", "feed_rate", "ramp_time", "depth", "dwell",
                     "retract_time", "point_length", "cap", "lateral_ratio", "spindle_speed", "eta", "feed_exponent",
                     "reference_feed", "thrust_allowed", "plunge_allowed", "plunge_per_newton",
                     "breakthrough_uncertainty", "detection_drop"):
            x = getattr(self, name)
            positive = name not in ("dwell", "lateral_ratio", "eta", "standoff", "cap", "thrust_allowed",
                                    "plunge_allowed", "plunge_per_newton", "breakthrough_uncertainty")
            if not (isinstance(x, int | float) and math.isfinite(x) and (x > 0 if positive else x >= 0)):
                raise ParameterError(f"drilling task {name} must be a finite number {'> 0' if positive else '>= 0'}, "
                                     f"got {x!r}")
        if not self.layers:
            raise ParameterError("drilling task needs at least one layer")
        for layer in self.layers:
            if not (math.isfinite(layer.thickness) and layer.thickness > 0 and math.isfinite(layer.thrust_coefficient)
                    and layer.thrust_coefficient >= 0):
                raise ParameterError(f"layer {layer.name!r}: thickness must be > 0 [m] and thrust_coefficient >= 0 "
                                     f"[N/(m/s)], got {layer.thickness!r} and {layer.thrust_coefficient!r}")
        for name, hi, unit in (("feed_rate", MAX_FEED_RATE, "m/s"), ("lateral_ratio", 1.0, "-"),
                               ("spindle_speed", MAX_SPINDLE_SPEED, "rev/s"), ("eta", MAX_THRUST, "N")):
            if getattr(self, name) > hi:
                raise ParameterError(f"drilling task {name} must be at most {hi:g} [{unit}], got {getattr(self, name)!r}")
        check_feed_plan(self)
        peak = self.thrust_law(self.feed_rate) * max(layer.thrust_coefficient for layer in self.layers)
        if peak > MAX_THRUST:
            raise ParameterError(f"the drilling task's thrust reaches {peak:.4g} N (feed_rate x the largest "
                                 f"thrust_coefficient); at most {MAX_THRUST:g} N is taken, well past what surgical "
                                 "drilling needs (10-40 N) and what the legs hold steadily")
        if self.point_length >= self.thickness:
            raise ParameterError(f"the drill point ({self.point_length:g} m) must be shorter than the plate "
                                 f"({self.thickness:g} m)")
        if self.cap >= self.layers[-1].thickness:
            raise ParameterError(f"cap ({self.cap:g} m) must be thinner than the last layer "
                                 f"({self.layers[-1].thickness:g} m)")
        if self.start_distance <= self.standoff:
            raise ParameterError(f"start_distance ({self.start_distance:g} m) must exceed standoff ({self.standoff:g} m)")
        feed = self.depth + self.standoff
        if feed < self.feed_rate * self.ramp_time:
            raise ParameterError(f"the feed ({feed:g} m from the standoff to the depth) is shorter than its ramps "
                                 f"take (feed_rate * ramp_time = {self.feed_rate * self.ramp_time:g} m)")
        t1 = self.approach_time
        zones = self.feed_zones()
        check_slowest(self, zones)
        if len(zones) == 1:
            t2 = t1 + feed / self.feed_rate + self.ramp_time
            object.__setattr__(self, "_feed_plan", ())
        else:
            pieces = feed_pieces(zones, -self.standoff, self.depth, self.ramp_time, t1)
            t2 = pieces[-1][0] + pieces[-1][1]
            object.__setattr__(self, "_feed_plan", pieces)
        t3 = t2 + self.dwell
        object.__setattr__(self, "_phase_times", (0.0, t1, t2, t3, t3 + self.retract_time))

    @property
    def thickness(self) -> float:
        """The plate's thickness T [m]."""
        return float(sum(layer.thickness for layer in self.layers))

    @property
    def breakthrough_depth(self) -> float:
        """Depth of breakthrough [m]: where the cap fractures (``T - cap``), or with ``cap = 0`` where the apex leaves
        the far cortex (``T``, the thrust starts to fall)."""
        return self.thickness - self.cap

    @property
    def through_depth(self) -> float:
        """Depth from which no thrust is left [m]: ``T - cap``, or ``T + L_p`` with ``cap = 0``."""
        return self.thickness - self.cap if self.cap > 0 else self.thickness + self.point_length

    @property
    def phases(self) -> dict[str, tuple[float, float]]:
        """Start and end of each phase [s]: approach, feed, dwell, retract."""
        t = self._phase_times
        return {"approach": (t[0], t[1]), "feed": (t[1], t[2]), "dwell": (t[2], t[3]), "retract": (t[3], t[4])}

    @property
    def axis_vector(self) -> np.ndarray:
        """The drill axis as an array (3,)."""
        return np.array(self.axis)

    def profile(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Planned depth d(t) [m], feed rate [m/s] and acceleration [m/s^2] along the axis, each (N,)."""
        t = path_times(t)
        t0, t1, t2, t3, t4 = self._phase_times
        s0, s1 = -self.start_distance, -self.standoff
        d, v, a = np.full_like(t, s0), np.zeros_like(t), np.zeros_like(t)  # at rest at the start before and after
        for lo, hi, x0, x1 in ((t0, t1, s0, s1), (t3, t4, self.depth, s0)):  # quintic rest-to-rest moves
            m = (t >= lo) & (t <= hi)
            T = hi - lo
            tau = (t[m] - lo) / T
            p3, p4, p5 = (libm.power(tau, k) for k in (3.0, 4.0, 5.0))  # libm's pow: the same on every CPU
            d[m] = x0 + (x1 - x0) * (10 * p3 - 15 * p4 + 6 * p5)
            v[m] = (x1 - x0) * (30 * tau**2 - 60 * p3 + 30 * p4) / T
            a[m] = (x1 - x0) * (60 * tau - 180 * tau**2 + 120 * p3) / T**2
        if self._feed_plan:
            m = (t > t1) & (t < t2)
            d[m], v[m], a[m] = pieces_at(self._feed_plan, t[m], self.ramp_time)
            d[(t >= t2) & (t < t3)] = self.depth
            return d, v, a
        vf, tr = self.feed_rate, self.ramp_time
        m = (t > t1) & (t < t2)
        u = t[m] - t1
        x_up = np.clip(u / tr, 0.0, 1.0)
        x_dn = np.clip((u - (t2 - t1 - tr)) / tr, 0.0, 1.0)
        # velocity vf (S(x_up) - S(x_dn)) with S(x) = 3x^2 - 2x^3; distance of a ramp vf tr (x^3 - x^4/2)
        # d = s1 + vf (G(u; 0) - G(u; Tf - tr)), G(u; c) the integral of S((w - c) / tr) clipped to [0, 1]
        (u3, u4), (d3, d4) = ((libm.power(x, 3.0), libm.power(x, 4.0)) for x in (x_up, x_dn))
        ramps = vf * tr * ((u3 - 0.5 * u4) - (d3 - 0.5 * d4))
        d[m] = s1 + ramps + vf * (np.clip(u - tr, 0.0, None) - np.clip(u - (t2 - t1), 0.0, None))
        v[m] = vf * ((3 * x_up**2 - 2 * u3) - (3 * x_dn**2 - 2 * d3))
        a[m] = vf / tr * ((6 * x_up - 6 * x_up**2) - (6 * x_dn - 6 * x_dn**2))
        d[(t >= t2) & (t < t3)] = self.depth
        return d, v, a

    @property
    def path(self) -> WithAxis:
        """The tip path with the axis held: what the planner follows."""
        return WithAxis(_AxialPath(self), self.axis)

    def slower(self, share: float) -> DrillingTask:
        """Every feed of the plan at ``share`` of its own: the feed rate, and the thrust cap lowered to the thrust
        the slower feed gives (the breakthrough feed follows, by its plunge, unless the feed rate is below it)."""
        if not 0.0 < share < 1.0:
            raise ParameterError(f"slower(share) takes a share in (0, 1), got {share!r}")
        cap = self.thrust_allowed * self.thrust_law(share * self.reference_feed) / self.thrust_law(self.reference_feed)
        return replace(self, feed_rate=self.feed_rate * share, thrust_allowed=cap)

    def feed_description(self) -> str:
        """The feed plan in a line, for a message: its feed rate, thrust cap and the feeds of its zones."""
        feeds = ", ".join(f"{v * 1e3:.3g}" for _, v in self.feed_zones())
        cap = f", thrust_allowed = {self.thrust_allowed:.4g} N" if self.thrust_allowed > 0 else ""
        return f"feed_rate = {self.feed_rate:.4g} m/s{cap}; feeds {feeds} mm/s"

    def supervisor(self, model, period: float):
        """The supervisor that stops the feed at breakthrough (``stop_on_breakthrough``), or None."""
        if not self.stop_on_breakthrough:
            return None
        from vgt7sim.tasks.drilling.supervisor import BreakthroughStop

        return BreakthroughStop(self, model, period)

    def planned_depth(self, t: float) -> float:
        """The planned depth at plan time ``t`` [m]."""
        return float(self.profile(np.array([t]))[0][0])

    def force_model(self) -> DrillingForces:
        return DrillingForces(self)

    def metrics(self, series: Mapping[str, np.ndarray]) -> dict:
        return drilling_metrics(self, series)

    def overlay(self) -> Overlay:
        """The plate (a slab across the planned axis), the planned axis, and the bit along the tool axis."""
        e, a = np.array(self.entry), self.axis_vector
        t = self.thickness
        return Overlay(boxes=((e + t / 2 * a, frame_along(a), (PLATE_HALF_WIDTH, PLATE_HALF_WIDTH, t / 2), PLATE_RGBA),),
                       lines=((np.array([e - 0.01 * a, e + (t + 0.01) * a]), AXIS_RGBA, 2.0),),
                       tool=(BIT_LENGTH, BIT_RADIUS, BIT_RGBA), axis=(e, a, self.depth))

    def figure(self, runs, metrics, color: Callable[[str, int], str]):
        from vgt7sim.tasks.drilling.figure import drilling_figure  # matplotlib, only where a figure is drawn

        return drilling_figure(self, runs, metrics, color)

    def thrust(self, depth: float, feed: float) -> float:
        """Thrust [N] with the apex at ``depth`` [m] and the commanded feed rate ``feed`` [m/s]."""
        if feed <= 0.0 or depth <= 0.0 or (self.cap > 0.0 and depth >= self.thickness - self.cap):
            return 0.0
        lo, hi = depth - self.point_length, depth
        total, top = 0.0, 0.0
        for layer in self.layers:
            bottom = top + layer.thickness
            inside = min(hi, bottom) - max(lo, top)
            if inside > 0.0:
                total += layer.thrust_coefficient * inside
            top = bottom
        return self.thrust_law(feed) * total / self.point_length

    def thrust_law(self, feed: float) -> float:
        """The feed's part of the thrust, ``v`` (``feed_exponent`` 1) or ``v_ref (v / v_ref)^n`` [m/s]."""
        if self.feed_exponent == 1.0:
            return feed
        return self.reference_feed * (feed / self.reference_feed) ** self.feed_exponent

    def feed_for(self, thrust: float, coefficient: float) -> float:
        """The feed [m/s] at which a layer of ``coefficient`` [N/(m/s)] gives ``thrust`` [N] (the law inverted)."""
        x = thrust / coefficient
        return x if self.feed_exponent == 1.0 else self.reference_feed * (x / self.reference_feed) ** (
            1.0 / self.feed_exponent)

    @property
    def breakthrough_window(self) -> tuple[float, float] | None:
        """The depths between which the far cortex may give way [m]: the breakthrough depth +- the layers' summed
        thickness uncertainty; None where the feed is not slowed for it."""
        if not self.plunge_allowed > 0:
            return None
        spread = self.breakthrough_uncertainty
        return (self.breakthrough_depth - spread, self.through_depth + spread)

    @property
    def breakthrough_feed(self) -> float:
        """The feed over the breakthrough window [m/s]: the feed whose thrust in the far cortex, lost at once, plunges
        ``plunge_allowed`` at ``plunge_per_newton`` (the feed rate where there is no window)."""
        if not self.plunge_allowed > 0:
            return self.feed_rate
        step = self.plunge_allowed / self.plunge_per_newton
        return min(self.feed_rate, self.feed_for(step, self.layers[-1].thrust_coefficient))

    def feed_zones(self) -> tuple[tuple[float, float], ...]:
        """The feed's plan over depth: ``(from depth [m], feed [m/s])`` each (:func:`~vgt7sim.tasks.drilling.feed.
        feed_zones`); one zone: the constant feed of the shipped task."""
        return feed_zones(self)

    @property
    def constant_feed_time(self) -> float:
        """How long the feed takes at the constant feed rate [s] (what slowing it costs is against this)."""
        return (self.depth + self.standoff) / self.feed_rate + self.ramp_time


@dataclass(frozen=True)
class _AxialPath:
    """The tip path of a drilling task, ``P(t) = entry + d(t) a``."""

    task: DrillingTask

    @property
    def t_span(self) -> tuple[float, float]:
        return (0.0, self.task.phases["retract"][1])

    def sample(self, t) -> PathSample:
        t = path_times(t)
        d, v, a = self.task.profile(t)
        e, ax = np.array(self.task.entry), self.task.axis_vector
        return PathSample(t=t, r=e + d[:, None] * ax, rd=v[:, None] * ax, rdd=a[:, None] * ax)


class DrillingForces:
    """The drilling task's :class:`~vgt7sim.tasks.base.ForceModel`: the force on the tool, drawn once per control
    period (plant side), and the thrust as a series."""

    series: ClassVar[dict[str, Diagnostic]] = {"thrust": Diagnostic(unit="N")}

    def __init__(self, task: DrillingTask) -> None:
        self.task = task
        self._entry, self._a = np.array(task.entry), task.axis_vector
        frame = frame_along(self._a)
        self._e1, self._e2 = frame[:, 0], frame[:, 1]

    def __call__(self, t: float, tip: TipState, rng: np.random.Generator) -> ToolForce:
        """Force on the tool (3,) [N] at time ``t`` [s] with the tip at ``tip.position`` [m], and the thrust [N]."""
        task = self.task
        depth = la.dot(tip.position - self._entry, self._a)
        feed = float(task.profile(np.array([t]))[1][0])
        thrust = task.thrust(depth, feed)
        phase = 2.0 * math.pi * task.spindle_speed * t
        lateral = task.lateral_ratio * thrust * (math.cos(phase) * self._e1 + math.sin(phase) * self._e2)
        return ToolForce(-thrust * self._a + lateral + rng.uniform(-task.eta, task.eta, 3), {"thrust": thrust})

    def expected(self, t: np.ndarray, rd: np.ndarray | None = None) -> np.ndarray:
        """The thrust along the plan (N, 3) [N]: at the planned depth and the commanded feed, against the axis (the
        force a plan must push; the lateral force turns with the bit, :meth:`bounded`, and the draw is random)."""
        d, v, _ = self.task.profile(t)
        thrust = np.array([self.task.thrust(float(x), float(y)) for x, y in zip(d, v, strict=True)])
        return -thrust[:, None] * self._a

    def bounded(self, t: np.ndarray) -> np.ndarray:
        """The lateral force's amplitude along the plan (N,) [N]: ``lateral_ratio`` times the planned thrust, of
        a direction that turns with the bit."""
        return self.task.lateral_ratio * np.abs(self.expected(t) @ self._a)

    def statistics(self) -> ForceStatistics:
        """The uniform draw's variance ``eta^2 / 3`` per axis, and the thrust vanishing at breakthrough along the
        axis: a controller that does not model the plate does not see it coming (the whole thrust), one that knows
        the depth at which the cap fractures knows it to within a period and hedges over that period (half). The
        thrust and the lateral force follow the plan and the depth: a controller that knows them predicts them, and
        the bound leaves them out."""
        task = self.task
        drop = task.thrust(task.breakthrough_depth - 1e-9 if task.cap > 0 else task.thickness, task.feed_rate)
        return ForceStatistics(white_variance=(task.eta**2 / 3.0,) * 3, step=drop, step_known=0.5 * drop,
                               step_direction=tuple(self._a), step_name="the thrust vanishing at breakthrough")


def frame_along(axis: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose third column is the unit vector ``axis`` (the first two span the plane across it)."""
    e1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 = e1 / la.norm(e1)
    return np.column_stack((e1, np.cross(axis, e1), axis))

