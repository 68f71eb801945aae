"""The fastest timing of a joint path whose forces keep their headroom: time-optimal path parameterisation by
reachability analysis (TOPP-RA; Pham and Pham, IEEE T-RO 2018), written here.

Along a path ``q(s)``, ``s`` in [0, 1], with ``x = s-dot^2`` and ``u = s-ddot``, the actuator forces are affine in
``(u, x)``: ``F = a(s) u + b(s) x + c(s)`` with

    a = M q',   b = M q'' + (the velocity-quadratic bias at q'),   c = gravity + friction (at the speed of the last pass)

(each from the model's inverse dynamics, as TOPP-RA takes any: ``c = ID(q, 0, 0)``, ``a = ID(q, 0, q') - c``,
``b = ID(q, q', q'') - c`` on the model without its drive's friction, which is not quadratic in the speed and is
added to ``c`` at the speed of the previous pass). On a grid ``s_0 .. s_N`` each stage asks
``lo_i <= a_i u + b_i x + c_i <= hi_i`` (the drive limits less the margin the feasibility check asks) and
``x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i``. A backward pass finds each stage's controllable set of ``x`` (two
two-variable linear programs per stage, solved exactly by their vertices), a forward pass takes the largest ``u``
that keeps the next ``x`` controllable: the time-optimal profile of the grid (exact as the grid is refined, to first
order in its spacing). The motor's torque-speed line and the friction depend on the speed; they are taken at the
previous pass's speed and the passes repeated, the speed they are taken at moved halfway to the profile's each time
(the map is decreasing: more friction, a slower profile), until the profile gives the speed it was computed at
(:data:`SETTLED`, within :data:`PASSES`).

Why not ``toppra`` itself: it fits (the robot is planned in the actuated joints, and its closed chains are in our
inverse dynamics), and the tests hold this module to it on a robot path; but its constraints are quadratic in the
speed, our drives' friction and motor line are not, and the project's bits must not depend on a compiled solver's
kernels. ``toppra`` stays an optional check.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

import vgt7sim.libm as libm
from vgt7sim.errors import ParameterError
from vgt7sim.model.dynamics import DynamicsModel

#: The most passes over the speed-dependent limits, and the change of the speed profile at which they stop [-].
PASSES, SETTLED = 60, 1e-5
#: Bounds that keep the stage programs bounded: the most x = s-dot^2 [1/s^2] and |u| = |s-ddot| [1/s^2].
X_MAX, U_MAX = 1e8, 1e10


@dataclass(frozen=True)
class TimeScaling:
    """A time-optimal profile on a grid of the path parameter.

    Attributes:
        s: the grid (N + 1,) [-].
        x: ``s-dot^2`` at each grid point (N + 1,) [1/s^2].
        u: ``s-ddot`` over each stage (N,) [1/s^2].
        t: the time at each grid point (N + 1,) [s].
        passes: the passes over the speed-dependent limits taken.
    """

    s: np.ndarray
    x: np.ndarray
    u: np.ndarray
    t: np.ndarray
    passes: int = 1

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def sd(self) -> np.ndarray:
        """``s-dot`` at each grid point (N + 1,) [1/s]."""
        return np.sqrt(np.maximum(self.x, 0.0))


def _rows(a, b, c, lo, hi, delta, k_lo, k_hi, nxt=None):
    """The stage's constraints as ``G [u, x] <= h`` (m, 2), (m,); with ``nxt = (a, b, c, lo, hi)`` of the stage's
    end, the forces there too (``x + 2 delta u`` the end's ``x``: the interpolation scheme of TOPP-RA, which holds
    the limits at both ends of every stage)."""
    rows = [np.stack((a, b), axis=1), -np.stack((a, b), axis=1)]
    rhs = [hi - c, c - lo]
    if nxt is not None:
        a1, b1, c1, lo1, hi1 = nxt
        end = np.stack((a1 + 2 * delta * b1, b1), axis=1)
        rows += [end, -end]
        rhs += [hi1 - c1, c1 - lo1]
    g = np.concatenate((*rows,
                        np.array([[0.0, -1.0], [0.0, 1.0], [2 * delta, 1.0], [-2 * delta, -1.0], [1.0, 0.0],
                                  [-1.0, 0.0]])))
    h = np.concatenate((*rhs, [0.0, X_MAX, k_hi, -k_lo, U_MAX, U_MAX]))
    keep = np.isfinite(h)
    return g[keep], h[keep]


def _x_range(g: np.ndarray, h: np.ndarray) -> tuple[float, float] | None:
    """The least and most ``x`` over ``{(u, x): G [u, x] <= h}`` (None: empty), from the polygon's vertices."""
    m = len(h)
    i, j = np.triu_indices(m, 1)
    det = g[i, 0] * g[j, 1] - g[i, 1] * g[j, 0]
    ok = np.abs(det) > 1e-300
    i, j, det = i[ok], j[ok], det[ok]
    u = (h[i] * g[j, 1] - h[j] * g[i, 1]) / det
    x = (g[i, 0] * h[j] - g[j, 0] * h[i]) / det
    scale = 1.0 + np.abs(h)
    lhs = g[:, :1] * u[None, :] + g[:, 1:] * x[None, :]  # elementwise, in one order: no BLAS kernel's rounding
    inside = (lhs <= (h + 1e-9 * scale)[:, None]).all(axis=0)
    if not inside.any():
        return None
    return float(x[inside].min()), float(x[inside].max())


def time_optimal(s: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray, *,
                 x_start: float = 0.0, x_end: float = 0.0) -> TimeScaling:
    """The time-optimal profile of the stage constraints ``lo <= a u + b x + c <= hi`` (each (N + 1, m)) on the grid
    ``s`` (N + 1,), from ``s-dot^2 = x_start`` to ``x_end`` (module docstring).

    Raises:
        ParameterError: a grid that does not increase, or constraints no profile meets (the path cannot be
            followed within the limits at any speed: at rest the limits do not hold its load).
    """
    s = np.asarray(s, dtype=float)
    if s.ndim != 1 or len(s) < 2 or not (np.diff(s) > 0).all():
        raise ParameterError("time_optimal: the grid s must increase, with 2 points or more")
    n = len(s) - 1
    a, b, c, lo, hi = (np.asarray(x, dtype=float) for x in (a, b, c, lo, hi))
    shapes = {x.shape for x in (a, b, c, lo, hi)}
    if len(shapes) != 1 or a.ndim != 2 or len(a) != n + 1:
        raise ParameterError(f"time_optimal: a, b, c, lo, hi must each be ({n + 1}, m) for a grid of {n + 1} points, "
                             f"got {sorted(shapes)}")
    if not (np.isfinite(a).all() and np.isfinite(b).all() and np.isfinite(c).all()):
        raise ParameterError("time_optimal: a, b and c must be finite (a path's forces)")
    if np.isnan(lo).any() or np.isnan(hi).any() or (lo > hi).any():
        i, j = np.argwhere(~(lo <= hi))[0]
        raise ParameterError(f"time_optimal: the bounds at s = {s[i]:.4g} (constraint {j}) are [{lo[i, j]:.4g}, "
                             f"{hi[i, j]:.4g}]: lo must be <= hi")
    delta = np.diff(s)
    k = np.empty((n + 1, 2))
    k[n] = (x_end, x_end)
    for i in range(n - 1, -1, -1):
        nxt = (a[i + 1], b[i + 1], c[i + 1], lo[i + 1], hi[i + 1])
        rng = _x_range(*_rows(a[i], b[i], c[i], lo[i], hi[i], delta[i], *k[i + 1], nxt))
        if rng is None:
            raise ParameterError(f"time_optimal: no speed keeps the limits at s = {s[i]:.4g} (the path is beyond them "
                                 "even at rest, or cannot stop in time)")
        k[i] = rng
    if not k[0, 0] - 1e-9 <= x_start <= k[0, 1] + 1e-9:
        held = (c > hi) | (c < lo)  # where the forces at rest alone are beyond the limits
        where = ""
        if held.any():
            i, j = np.argwhere(held)[0]
            where = (f"; the forces at rest (gravity, friction, the task's) are beyond the limits at s = {s[i]:.4g} "
                     f"(constraint {j}: {c[i, j]:.4g} outside [{lo[i, j]:.4g}, {hi[i, j]:.4g}]): only a path that "
                     "crossed there at speed could keep them, and this one starts from rest")
        raise ParameterError(f"time_optimal: the start speed s-dot^2 = {x_start:g} is not controllable (it must lie "
                             f"in [{k[0, 0]:.4g}, {k[0, 1]:.4g}]){where}")
    x = np.empty(n + 1)
    u = np.empty(n)
    x[0] = x_start
    for i in range(n):
        nxt = (a[i + 1], b[i + 1], c[i + 1], lo[i + 1], hi[i + 1])
        g, h = _rows(a[i], b[i], c[i], lo[i], hi[i], delta[i], *k[i + 1], nxt)
        rhs = h - g[:, 1] * x[i]
        up = g[:, 0] > 1e-300
        dn = g[:, 0] < -1e-300
        u_hi = np.min(rhs[up] / g[up, 0]) if up.any() else U_MAX
        u_lo = np.max(rhs[dn] / g[dn, 0]) if dn.any() else -U_MAX
        u[i] = u_hi if u_hi >= u_lo else u_lo  # rounding at a touching stage: the least that is controllable
        x[i + 1] = max(0.0, x[i] + 2 * delta[i] * u[i])
    root = np.sqrt(x)
    steps = 2 * delta / np.maximum(root[:-1] + root[1:], 1e-300)
    return TimeScaling(s=s, x=x, u=u, t=np.concatenate(([0.0], np.cumsum(steps))))


def path_time_scaling(model: DynamicsModel, s: np.ndarray, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, limits,
                      margin: np.ndarray | float = 0.0, extra: np.ndarray | None = None) -> TimeScaling:
    """The fastest timing of the joint path ``q(s)`` (N + 1, 7) with ``q'``, ``q''`` (the same) on the grid ``s``
    whose forces keep ``margin`` (N + 1, 7) [N, N m] inside the :class:`~vgt7sim.hardware.limits.DriveLimits`
    ``limits`` (module docstring), from rest to rest; ``extra`` (N + 1, 7): forces the path needs whatever its speed
    (a tool force's ``-J^T f``)."""
    bare = DynamicsModel(model.params, model.bodies, drive=None)
    drive = model.drive
    zero = np.zeros_like(q)
    c0 = bare.inverse(q, zero, zero, check=False)
    a = bare.inverse(q, zero, dq, check=False) - c0
    b = bare.inverse(q, dq, ddq, check=False) - c0
    viscous = model.params.joint_viscous
    b = b - viscous * dq  # the joints' viscous friction is linear in the speed: taken at the last pass's, in c
    if drive is not None:  # the reflected inertia is linear in the acceleration: it joins a and b
        a = a + drive.inertia * dq
        b = b + drive.inertia * ddq
    sd = np.zeros(len(s))  # the speed the friction and the motor's line are taken at
    taken_ok = sd  # the speed of the last pass that found a profile
    result = None
    change = np.inf
    passes = 0
    while passes < PASSES:
        passes += 1
        qd = dq * sd[:, None]
        c = c0 + viscous * qd + (drive.friction(qd) if drive is not None else 0.0) + (0.0 if extra is None else extra)
        lo, hi, _ = limits.bounds(qd)
        try:
            trial = time_optimal(s, a, b, c, lo + margin, hi - margin)
        except ParameterError:
            if result is None:
                raise  # beyond the limits at rest, with no friction: no timing fits
            sd = 0.5 * (sd + taken_ok)  # the friction at this speed asks too much: take it at less
            continue
        # a faster profile pays more friction, which slows it: the map is decreasing, its fixed point found by
        # taking the friction halfway between the speed it was taken at and the speed it gave
        change = np.abs(trial.sd - sd).max() / max(trial.sd.max(), 1e-300)
        result, taken_ok = trial, sd
        if change < SETTLED:
            break
        sd = 0.5 * (sd + trial.sd)
    if change >= SETTLED:
        raise ParameterError(f"path_time_scaling: the speed-dependent limits did not settle in {PASSES} passes (last "
                             f"change {change:.2g} of the top speed)")
    return TimeScaling(s=result.s, x=result.x, u=result.u, t=result.t, passes=passes)


#: The grid of a plan's time scaling: its points [-], equally spaced along the joint path, and the lever that
#: weighs the twist's angle against the legs' lengths in that length [m/rad].
GRID_POINTS, TWIST_LEVER = 400, 0.01


def _hermite(t: np.ndarray, tq: np.ndarray, y: np.ndarray, yd: np.ndarray) -> np.ndarray:
    """The cubic Hermite interpolant of samples ``(tq, y, yd)`` (uniform ``tq``) at ``t``."""
    h = tq[1] - tq[0]
    f = np.clip((t - tq[0]) / h, 0.0, len(tq) - 1.0)
    i = np.minimum(np.floor(f).astype(int), len(tq) - 2)
    x = (f - i)[:, None]
    x3 = libm.power(x, 3.0)  # libm's pow: the same on every CPU
    h00, h10, h01, h11 = 2 * x3 - 3 * x**2 + 1, x3 - 2 * x**2 + x, -2 * x3 + 3 * x**2, x3 - x**2
    return h00 * y[i] + h10 * h * yd[i] + h01 * y[i + 1] + h11 * h * yd[i + 1]


def _along(s_new: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``y`` (given at the increasing ``s``) linearly between its points at ``s_new``."""
    i = np.clip(np.searchsorted(s, s_new, side="right") - 1, 0, len(s) - 2)
    x = ((s_new - s[i]) / (s[i + 1] - s[i]))[:, None]
    return (1 - x) * y[i] + x * y[i + 1]


def retime_plan(plan, model: DynamicsModel, limits, margin: np.ndarray, tool_forces: np.ndarray | None = None, *,
                points: int = GRID_POINTS):
    """``plan`` on the fastest timing that keeps its margin (:func:`retime_segment`), each stretch between the
    places it comes to rest timed on its own: a path through waypoints stops at each, where its direction may turn
    (a corner no speed but zero can take)."""
    from vgt7sim.planning.planner import JointPlan

    speed = np.abs(plan.qd).max(axis=1)
    rest = np.flatnonzero(speed <= 1e-12 * max(speed.max(), 1e-300))
    cuts = [0] + [int(k) for k in rest if 0 < k < len(plan) - 1 and speed[k - 1] > 0] + [len(plan) - 1]
    cuts = sorted(set(cuts))
    parts = []
    for a, b in pairwise(cuts):
        piece = plan.window(a, b + 1)
        if not np.abs(piece.qd).max() > 0:
            continue  # a hold: kept at its own time
        extra = None if tool_forces is None else tool_forces[a:b + 1]
        parts.append(retime_segment(piece, model, limits, margin[a:b + 1], extra, points=points))
    if not parts:
        raise ParameterError("retime_plan: the plan does not move; there is no timing to fit")
    keys = ("q", "qd", "qdd", "r", "rd", "rdd", "multipliers", "at_limit")
    joined = {k: np.concatenate([getattr(parts[0], k)] + [getattr(p, k)[1:] for p in parts[1:]]) for k in keys}
    m = len(joined["q"])
    axis = None if plan.axis is None else np.concatenate([parts[0].axis] + [p.axis[1:] for p in parts[1:]])
    return JointPlan(t=plan.t[0] + np.arange(m) / plan.rate_hz, rate_hz=plan.rate_hz, axis=axis, **joined,
                     stats={**plan.stats, "timing": "fit", "planned_duration_s": float(plan.t[-1] - plan.t[0]),
                            "duration_s": (m - 1) / plan.rate_hz, "stretches": len(parts),
                            "time_scaling_passes": max(p.stats["time_scaling_passes"] for p in parts)})


def retime_segment(plan, model: DynamicsModel, limits, margin: np.ndarray, tool_forces: np.ndarray | None = None, *,
                   points: int = GRID_POINTS):
    """``plan`` (a :class:`~vgt7sim.planning.planner.JointPlan`) on the fastest timing whose forces keep ``margin``
    (N, 7) [N, N m] inside ``limits``, from rest to rest, sampled at its own rate: the same joint and tip path, its
    time scaled by :func:`path_time_scaling`. The path's parameter is its length in joint space (the twist weighed
    by :data:`TWIST_LEVER`), on ``points`` equally spaced points, so that ``q'`` never vanishes (a path planned
    rest to rest in its own time has ``q-dot = 0`` at its ends, where ``s-dot`` would have no bound);
    ``q'``, ``q''`` there are central differences of the plan's path, which is its cubic Hermite interpolant.
    ``tool_forces`` (N, 7): the joint forces of the task's expected tool force (``-J^T f``), taken along the path
    as they are (a force that depends on the path's direction, not on its speed).

    Raises:
        ParameterError: a plan that does not move; limits that no timing meets (named).
    """
    from vgt7sim.planning.planner import JointPlan  # the planner's type

    n = len(plan)
    w = np.array([1.0] * 6 + [TWIST_LEVER])
    step = np.sqrt((((plan.q[1:] - plan.q[:-1]) * w) ** 2).sum(axis=1))
    length = np.concatenate(([0.0], np.cumsum(step)))
    if not length[-1] > 0:
        raise ParameterError("retime_plan: the plan does not move; there is no timing to fit")
    ell = length / length[-1]  # the plan's own samples along the path
    s = np.linspace(0.0, 1.0, points + 1)
    h = s[1] - s[0]
    se = np.concatenate(([-h], s, [1.0 + h]))  # one point beyond each end for the differences
    theta_of = np.interp(np.clip(se, 0.0, 1.0), ell, plan.t)
    qe = _hermite(theta_of, plan.t, plan.q, plan.qd)
    # beyond the ends: the path continued straight (a mirror keeps the central differences one-sided-free)
    qe[0], qe[-1] = 2 * qe[1] - qe[2], 2 * qe[-2] - qe[-3]
    q, dq, ddq = qe[1:-1], (qe[2:] - qe[:-2]) / (2 * h), (qe[2:] - 2 * qe[1:-1] + qe[:-2]) / h**2
    theta = theta_of[1:-1]
    at = np.clip(np.rint((theta - plan.t[0]) * plan.rate_hz).astype(int), 0, n - 1)
    extra = None if tool_forces is None else np.asarray(tool_forces, dtype=float)[at]
    ts = path_time_scaling(model, s, q, dq, ddq, limits, np.asarray(margin, dtype=float)[at], extra)
    rate = plan.rate_hz
    m = int(np.ceil(ts.duration * rate - 1e-9)) + 1
    t_new = np.arange(m) / rate
    stage = np.clip(np.searchsorted(ts.t, t_new, side="right") - 1, 0, len(ts.u) - 1)
    tau = np.minimum(t_new - ts.t[stage], ts.t[stage + 1] - ts.t[stage])
    sd0 = ts.sd[stage]
    s_new = np.minimum(ts.s[stage] + sd0 * tau + 0.5 * ts.u[stage] * tau**2, 1.0)
    sd_new = np.maximum(sd0 + ts.u[stage] * tau, 0.0)
    sdd_new = np.where(t_new < ts.t[-1], ts.u[stage], 0.0)
    sd_new[-1], s_new[-1] = 0.0, 1.0
    th = np.interp(s_new, ell, plan.t)  # the plan's own time at each new sample
    qn = _hermite(th, plan.t, plan.q, plan.qd)
    rn = _hermite(th, plan.t, plan.r, plan.rd)
    qp, qpp = _along(s_new, s, dq), _along(s_new, s, ddq)
    # the tip's derivatives along s: r-dot / s-dot of the plan's own timing, where it moves
    sd_plan = np.gradient(ell, plan.t)
    rp_plan = plan.rd / np.maximum(sd_plan, 1e-12)[:, None]
    rp = _along(s_new, ell, rp_plan) if np.all(np.diff(ell) > 0) else np.zeros_like(rn)
    sd_c, sdd_c = sd_new[:, None], sdd_new[:, None]
    nearest = np.clip(np.rint((th - plan.t[0]) * rate).astype(int), 0, n - 1)
    rd_new = rp * sd_c
    rdd_new = np.gradient(rd_new, t_new, axis=0) if m > 2 else np.zeros_like(rn)
    return JointPlan(t=plan.t[0] + t_new, q=qn, qd=qp * sd_c, qdd=qpp * sd_c**2 + qp * sdd_c, r=rn, rd=rd_new,
                     rdd=rdd_new, multipliers=plan.multipliers[nearest], at_limit=plan.at_limit[nearest], rate_hz=rate,
                     axis=None if plan.axis is None else plan.axis[nearest],
                     stats={**plan.stats, "timing": "fit", "planned_duration_s": float(plan.t[-1] - plan.t[0]),
                            "duration_s": ts.duration, "time_scaling_passes": ts.passes})
