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
surgical-drilling measurements (feed about 1 mm/s, thrust 10-40 N in cortical bone; see the README,
"Drilling bone along an axis", for the sources). A user's own task is a TOML file of the same fields (:func:`load_task`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from vgt7sim.errors import ParameterError, TaskFileError, UnknownNameError, Vgt7Error
from vgt7sim.planning.paths import PathSample, WithAxis, _times
from vgt7sim.planning.tool_axis import axis_from_tilt, check_axis

#: The shipped task files (``vgt7sim run --task NAME``).
SHIPPED = {"drilling": Path(__file__).with_name("data") / "drilling.toml"}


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
class DrillingTask:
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
    """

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
    _phase_times: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "axis", tuple(float(x) for x in check_axis(self.axis, "drilling axis")))
        for name in ("start_distance", "standoff", "approach_time", "feed_rate", "ramp_time", "depth", "dwell",
                     "retract_time", "point_length", "cap", "lateral_ratio", "spindle_speed", "eta"):
            x = getattr(self, name)
            positive = name not in ("dwell", "lateral_ratio", "eta", "standoff", "cap")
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
        t2 = t1 + feed / self.feed_rate + self.ramp_time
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
    def a(self) -> np.ndarray:
        """The drill axis (3,)."""
        return np.array(self.axis)

    def profile(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Planned depth d(t) [m], feed rate [m/s] and acceleration [m/s^2] along the axis, each (N,)."""
        t = _times(t)
        t0, t1, t2, t3, t4 = self._phase_times
        s0, s1 = -self.start_distance, -self.standoff
        d, v, a = np.full_like(t, s0), np.zeros_like(t), np.zeros_like(t)  # at rest at the start before and after
        for lo, hi, x0, x1 in ((t0, t1, s0, s1), (t3, t4, self.depth, s0)):  # quintic rest-to-rest moves
            m = (t >= lo) & (t <= hi)
            T = hi - lo
            tau = (t[m] - lo) / T
            d[m] = x0 + (x1 - x0) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
            v[m] = (x1 - x0) * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
            a[m] = (x1 - x0) * (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
        vf, tr = self.feed_rate, self.ramp_time
        m = (t > t1) & (t < t2)
        u = t[m] - t1
        x_up = np.clip(u / tr, 0.0, 1.0)
        x_dn = np.clip((u - (t2 - t1 - tr)) / tr, 0.0, 1.0)
        # velocity vf (S(x_up) - S(x_dn)) with S(x) = 3x^2 - 2x^3; distance of a ramp vf tr (x^3 - x^4/2)
        # d = s1 + vf (G(u; 0) - G(u; Tf - tr)), G(u; c) the integral of S((w - c) / tr) clipped to [0, 1]
        ramps = vf * tr * ((x_up**3 - 0.5 * x_up**4) - (x_dn**3 - 0.5 * x_dn**4))
        d[m] = s1 + ramps + vf * (np.clip(u - tr, 0.0, None) - np.clip(u - (t2 - t1), 0.0, None))
        v[m] = vf * ((3 * x_up**2 - 2 * x_up**3) - (3 * x_dn**2 - 2 * x_dn**3))
        a[m] = vf / tr * ((6 * x_up - 6 * x_up**2) - (6 * x_dn - 6 * x_dn**2))
        d[(t >= t2) & (t < t3)] = self.depth
        return d, v, a

    @property
    def trajectory(self) -> WithAxis:
        """The tip path with the axis held: what the planner follows."""
        return WithAxis(_AxialPath(self), self.axis)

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
        return feed * total / self.point_length


@dataclass(frozen=True)
class _AxialPath:
    """The tip path of a drilling task, ``P(t) = entry + d(t) a``."""

    task: DrillingTask

    @property
    def t_span(self) -> tuple[float, float]:
        return (0.0, self.task.phases["retract"][1])

    def sample(self, t) -> PathSample:
        t = _times(t)
        d, v, a = self.task.profile(t)
        e, ax = np.array(self.task.entry), self.task.a
        return PathSample(t=t, r=e + d[:, None] * ax, rd=v[:, None] * ax, rdd=a[:, None] * ax)


class DrillingForces:
    """The drilling task's force on the tool, drawn once per control step (plant side)."""

    def __init__(self, task: DrillingTask) -> None:
        self.task = task
        self._entry, self._a = np.array(task.entry), task.a
        e1 = np.cross(self._a, [1.0, 0.0, 0.0] if abs(self._a[0]) < 0.9 else [0.0, 1.0, 0.0])
        self._e1 = e1 / np.linalg.norm(e1)
        self._e2 = np.cross(self._a, self._e1)
        self.thrust = 0.0

    def __call__(self, t: float, tip: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Force on the tool (3,) [N] at time ``t`` [s] with the tip at ``tip`` (3,) [m]; sets :attr:`thrust` [N]."""
        task = self.task
        depth = float((tip - self._entry) @ self._a)
        feed = float(task.profile(np.array([t]))[1][0])
        thrust = task.thrust(depth, feed)
        self.thrust = thrust
        phase = 2.0 * math.pi * task.spindle_speed * t
        lateral = task.lateral_ratio * thrust * (math.cos(phase) * self._e1 + math.sin(phase) * self._e2)
        return -thrust * self._a + lateral + rng.uniform(-task.eta, task.eta, 3)


# ----------------------------------------------------------------------------- metrics
#: Time after breakthrough over which the plunge is measured [s].
PLUNGE_WINDOW = 0.3


def drilling_metrics(task: DrillingTask, series: dict[str, np.ndarray]) -> dict:
    """What a surgeon asks of a drilling run, from its recorded series (``r_tip``, ``r_des``, ``tool_axis``,
    ``thrust``, ``force``, ``t``).

    Depth ``d = (P - entry) . a`` of the measured tip, ``d_des`` of the planned one; breakthrough is the first
    sample where d reaches the plate's thickness (the apex leaves the far cortex).

    Returns the task's geometry (``entry_m``, ``axis``, ``layers_mm``, ``breakthrough_depth_mm``,
    ``planned_depth_mm``, for figures) and (None where the run never breaks through):
        ``breakthrough_s``: time of breakthrough [s]; ``through_s``: when the whole point is through [s].
        ``lag_at_breakthrough_um``: d_des - d at breakthrough [um] (the lag the thrust held).
        ``overshoot_past_plan_um``: the largest d - d_des after breakthrough [um], 0 if the tip never runs ahead
        of its plan (the plunge).
        ``overshoot_past_depth_um``: the largest d - depth after breakthrough [um], 0 if never past the planned
        depth.
        ``plunge_um``: how much further than its plan the tip moves in the :data:`PLUNGE_WINDOW` after
        breakthrough, ``max (d(t) - d(t_b)) - (d_des(t) - d_des(t_b))`` [um]: the lag the thrust held, released.
        ``plunge_speed_mm_s``: the largest axial speed of the tip in that window [mm/s] (the feed is the plan's).
        ``depth_error_at_stop_um``: mean of d - depth over the dwell [um] (negative: short of it).
        ``lateral_um``: the largest distance of the tip from the axis while in the plate (d > 0) [um].
        ``axis_error_mrad``: the largest angle between the tool axis and the drill axis while in the plate [mrad].
        ``max_thrust_N``: [N]; ``max_leg_force_N``: [N].
    """
    t, a, e = series["t"], task.a, np.array(task.entry)
    rel = series["r_tip"] - e
    d = rel @ a
    d_des = (series["r_des"] - e) @ a
    lateral = np.linalg.norm(rel - d[:, None] * a, axis=1)
    u3 = series["tool_axis"]
    angle = np.arctan2(np.linalg.norm(np.cross(u3, a), axis=1), u3 @ a)
    inside = d > 0
    t_dwell = task.phases["dwell"]
    dwell = (t >= t_dwell[0]) & (t <= t_dwell[1])
    out: dict = {
        "entry_m": list(task.entry), "axis": list(task.axis), "layers_mm": [x.thickness * 1e3 for x in task.layers],
        "breakthrough_depth_mm": task.breakthrough_depth * 1e3, "planned_depth_mm": task.depth * 1e3,
        "breakthrough_s": None, "through_s": None, "lag_at_breakthrough_um": None, "overshoot_past_plan_um": None,
        "overshoot_past_depth_um": None, "plunge_um": None, "plunge_speed_mm_s": None,
        "depth_error_at_stop_um": float(np.mean(d[dwell] - task.depth) * 1e6) if dwell.any() else None,
        "lateral_um": float(lateral[inside].max() * 1e6) if inside.any() else None,
        "axis_error_mrad": float(angle[inside].max() * 1e3) if inside.any() else None,
        "max_thrust_N": float(series["thrust"].max()),
        "max_leg_force_N": float(np.abs(series["force"][:, :6]).max()),
    }
    past = np.flatnonzero(d >= task.breakthrough_depth)
    if past.size:
        k = int(past[0])
        through = np.flatnonzero(d >= task.through_depth)
        after = slice(k, None)
        out.update(breakthrough_s=float(t[k]), through_s=float(t[through[0]]) if through.size else None,
                   lag_at_breakthrough_um=float((d_des[k] - d[k]) * 1e6),
                   overshoot_past_plan_um=float(max(0.0, np.max(d[after] - d_des[after])) * 1e6),
                   overshoot_past_depth_um=float(max(0.0, np.max(d[after]) - task.depth) * 1e6))
        w = (t >= t[k]) & (t <= t[k] + PLUNGE_WINDOW)
        speed = np.gradient(d, t)
        out.update(plunge_um=float(np.max((d[w] - d[k]) - (d_des[w] - d_des[k])) * 1e6),
                   plunge_speed_mm_s=float(np.max(speed[w]) * 1e3))
    return out


# ----------------------------------------------------------------------------- task files
_SCALARS = [f.name for f in fields(DrillingTask) if f.init and f.name not in ("layers", "axis", "entry", "name")]


def load_task(name_or_path: str | Path) -> DrillingTask:
    """A shipped task by name (``drilling``) or a user's TOML file of :class:`DrillingTask`'s fields::

        [task]
        kind = "drilling"
        entry = [0.0, 0.0, 0.60]          # [m]
        axis = [0.12, 0.12, 0.985]        # unit vector (or tilt_deg and azimuth_deg)
        feed_rate = 1.0e-3                # [m/s] ... every scalar field, in SI units
        [[task.layers]]
        name = "cortical"
        thickness = 1.5e-3                # [m]
        thrust_coefficient = 2.0e4        # [N/(m/s)]

    Raises:
        UnknownNameError: neither a shipped name nor a ``.toml`` file.
        TaskFileError: an unreadable or malformed file (names the file and the fault).
    """
    key = str(name_or_path)
    if key in SHIPPED:
        path = SHIPPED[key]
    elif key.lower().endswith(".toml"):
        path = Path(key)
    else:
        raise UnknownNameError("task", key, [*SHIPPED, "a .toml task file"])
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as exc:
        raise TaskFileError(f"task file {path} cannot be read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise TaskFileError(f"task file {path} is not valid TOML ({exc})") from None
    try:
        return _task_from(doc, path)
    except (TaskFileError, Vgt7Error) as exc:
        raise TaskFileError(f"task file {path}: {exc}") from None


def _task_from(doc: dict, path: Path) -> DrillingTask:
    table = doc.get("task")
    if not isinstance(table, dict) or set(doc) != {"task"}:
        raise TaskFileError(f"expected one [task] table; found {sorted(doc) or 'nothing'}")
    kind = table.get("kind", "drilling")
    if kind != "drilling":
        raise TaskFileError(f"kind {kind!r} is not a known task; valid: drilling")
    valid = {"kind", "name", "entry", "axis", "tilt_deg", "azimuth_deg", "layers", *_SCALARS}
    unknown = sorted(set(table) - valid)
    if unknown:
        raise TaskFileError(f"[task] has no key {unknown[0]!r}; valid: {', '.join(sorted(valid))}")
    kw: dict = {"name": str(table.get("name", path.stem))}
    for key in _SCALARS:
        if key in table:
            kw[key] = _number(table[key], key, integer=key == "case")
    for key in ("entry", "axis"):
        if key in table:
            kw[key] = _vector(table[key], key)
    if "axis" in table and ("tilt_deg" in table or "azimuth_deg" in table):
        raise TaskFileError("give the axis either as axis = [x, y, z] or as tilt_deg and azimuth_deg, not both")
    if "tilt_deg" in table or "azimuth_deg" in table:
        kw["axis"] = tuple(float(x) for x in axis_from_tilt(math.radians(_number(table.get("tilt_deg", 0.0), "tilt_deg")),
                                                            math.radians(_number(table.get("azimuth_deg", 0.0),
                                                                                 "azimuth_deg"))))
    if "layers" in table:
        if not isinstance(table["layers"], list):
            raise TaskFileError("layers must be an array of tables ([[task.layers]])")
        kw["layers"] = tuple(_layer(x, i) for i, x in enumerate(table["layers"]))
    if kw.get("case", 2) not in (1, 2):
        raise UnknownNameError("case", kw["case"], ["1", "2"])
    return replace(DrillingTask(), **kw)


def _number(x: object, key: str, *, integer: bool = False) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float) or (integer and not float(x).is_integer()):
        raise TaskFileError(f"{key} must be {'an integer' if integer else 'a number'}, got {x!r}")
    return int(x) if integer else float(x)


def _vector(x: object, key: str) -> tuple[float, float, float]:
    if not isinstance(x, list) or len(x) != 3:
        raise TaskFileError(f"{key} must be a list [x, y, z] of 3 numbers, got {x!r}")
    return tuple(_number(c, key) for c in x)  # type: ignore[return-value]


def _layer(x: object, i: int) -> Layer:
    if not isinstance(x, dict) or set(x) - {"name", "thickness", "thrust_coefficient"} or not {"thickness",
                                                                                               "thrust_coefficient"} <= set(x):
        raise TaskFileError(f"layer {i} must be a table with thickness [m] and thrust_coefficient [N/(m/s)] "
                            f"(and a name), got {x!r}")
    return Layer(name=str(x.get("name", f"layer {i}")), thickness=_number(x["thickness"], f"layer {i} thickness"),
                 thrust_coefficient=_number(x["thrust_coefficient"], f"layer {i} thrust_coefficient"))
