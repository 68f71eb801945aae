"""What a surgeon asks of a drilling run: the metrics of its summary block and the columns of its table."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

import vgt7sim.libm as libm
from vgt7sim.tasks.base import Column, Task

#: The drilling table's columns (the main job's second table, and a study's extra columns).
COLUMNS = (
    Column("lag_at_breakthrough_um", "lag at breakthrough [um]", 1),
    Column("plunge_um", "plunge [um]", 1),
    Column("plunge_speed_mm_s", "plunge speed [mm/s]", 2),
    Column("overshoot_past_plan_um", "overshoot past plan [um]", 2),
    Column("overshoot_past_depth_um", "overshoot past depth [um]", 2),
    Column("depth_error_at_stop_um", "depth error at stop [um]", 2),
    Column("lateral_um", "max lateral [um]", 2),
    Column("axis_error_mrad", "max axis error [mrad]", 4),
    Column("max_thrust_N", "max thrust [N]", 1),
    Column("max_leg_force_N", "max leg force [N]", 1),
)

#: The supervisor's columns (a task that stops its feed at breakthrough).
SUPERVISED_COLUMNS = (
    Column("detection_latency_ms", "detected after [ms]", 1),
    Column("past_breakthrough_um", "stopped past breakthrough [um]", 1),
    Column("feed_time_s", "feed time [s]", 2),
    Column("feed_time_ratio", "feed time / constant feed's", 2),
)

#: Time after breakthrough over which the plunge is measured [s].
PLUNGE_WINDOW = 0.3


def drilling_metrics(task: Task, series: Mapping[str, np.ndarray]) -> dict:
    """What a surgeon asks of a run of the :class:`~vgt7sim.tasks.drilling.task.DrillingTask` ``task``, from its
    recorded series (``r_tip``, ``r_des``, ``tool_axis``, ``thrust``, ``force``, ``t``).

    Depth ``d = (P - entry) . a`` of the measured tip, ``d_des`` of the planned one; breakthrough is the first
    sample where d reaches the task's breakthrough depth (``T - cap``, where the far cortex's cap fractures; ``T``,
    where the apex leaves the far cortex, with ``cap = 0``).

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
    t, a, e = series["t"], task.axis_vector, np.array(task.entry)
    rel = series["r_tip"] - e
    d = rel @ a
    d_des = (series["r_des"] - e) @ a
    lateral = np.linalg.norm(rel - d[:, None] * a, axis=1)
    u3 = series["tool_axis"]
    angle = libm.arctan2(np.linalg.norm(np.cross(u3, a), axis=1), u3 @ a)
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
    if "breakthrough_detected" in series:
        out.update(supervised_metrics(task, series, d, out["breakthrough_s"]))
    return out


def supervised_metrics(task, series: Mapping[str, np.ndarray], d: np.ndarray, breakthrough_s: float | None) -> dict:
    """What the breakthrough supervisor did: when it called breakthrough (``detected_s``) and how long after the
    tip reached the breakthrough depth (``detection_latency_ms``; negative: before it, a false call), how far the
    tip went past the breakthrough depth in all (``past_breakthrough_um``), when the run ended (``ended_s``), and
    what the feed's plan costs: its time to the planned depth (``feed_time_s``) against the constant feed's
    (``feed_time_ratio``), and the whole plan's (``plan_time_s``, ``plan_time_ratio``)."""
    t = series["t"]
    hit = np.flatnonzero(series["breakthrough_detected"])
    detected = float(t[hit[0]]) if hit.size else None
    feed = task.phases["feed"]
    feed_time = feed[1] - feed[0]
    constant = task.constant_feed_time
    whole = task.phases["retract"][1]
    constant_whole = whole - feed_time + constant
    return {"detected_s": detected,
            "detection_latency_ms": None if detected is None or breakthrough_s is None
            else (detected - breakthrough_s) * 1e3,
            "past_breakthrough_um": float((d.max() - task.breakthrough_depth) * 1e6),
            "ended_s": float(t[-1]), "feed_time_s": feed_time, "feed_time_ratio": feed_time / constant,
            "plan_time_s": whole, "plan_time_ratio": whole / constant_whole}


