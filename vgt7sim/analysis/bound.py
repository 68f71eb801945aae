"""The floor under a run's tip error: the minimum-variance (H2) lower bound on the RMS tip error of a task on a
hardware profile, and an estimate of its largest error.

**The model.** At each of ``points`` instants along the task's planned path, the plant is linearised as the loop's
analysis sees it (:mod:`vgt7sim.analysis.stability`), but all seven joints together and with the plant's own
inertia (its drive's included): each joint ``q'' = f - M^-1 C_f q' + d``, the force ``f`` the command through the
hardware's actuator stages, each by its own linear model (``linearize``: the delay's queue, the drive's lag in every
sub-step, a user's stage; composed by :func:`vgt7sim.lti.compose.open_plant`, as ``vgt7sim analyze`` composes the
loop), each period integrated as MuJoCo integrates it. ``C_f`` is the legs' viscous friction and the drives',
plus, while the task cruises, its cutting force's damping ``J^T (F0 / |V|) (I - u u^T) J`` across the path. The
disturbance ``d = M^-1 J^T w`` is the task's white force ``w`` (:class:`~vgt7sim.tasks.base.ForceStatistics`),
redrawn every period; the encoders read ``q`` with a count's uniform error (``res^2 / 12``) and their noise as
white noise; the cost is the tip's position error ``|J dq|^2`` at the samples, as the run's RMS is taken.

**The bound.** Any causal controller, linear or not, that sees the encoders and knows everything else (the plan,
the deterministic forces, the model) leaves at least this error. The least error with no limit on the force is
reached only with forces of tens of kN (the coupled plant lets a controller play the legs against each other
through the friction), so the bound holds the force to what the actuators give: a force held within ``+-L`` about a
nominal of at most ``F_n`` varies about it by at most ``L + F_n``, and so ``sum_i E[dF_i^2] / (L_i + F_n,i)^2 <= 7``.
By weak duality, for every ``lambda >= 0`` the bound is at least ``min E|J dq|^2 + lambda (sum_i E[dF_i^2] / b_i -
7)`` over all controllers, a cheap-control LQG problem whose value the Riccati equations give exactly; the bound is
its largest value over ``lambda``, each value checked by a Lyapunov equation of the closed loop. Its parts are the
same bound with the hardware's elements added one by one: sampling alone (exact joints, no stage), the stages that
act in the plant's sub-steps (``lag``: the drive's lag, a motor), those that act once a period (``delay``: the
computation delay), the sensor's noise.

**The largest error.** A force step that no one foresees moves the tip before any correction acts: seen at the next
sample, acted on D periods after, ``t_b = (1 + D) T``, over which the tip moves ``0.5 (dF / m) t_b^2`` (``m`` the
tip's apparent mass along the step). The task declares the step (a controller that does not model the force law,
one that does); this is an estimate, not a bound: a run's largest error has the white force's tail on top.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from vgt7sim.analysis.bound_inputs import (
    MAX_POINTS,
    budget_squared,
    check_hardware,
    check_plan_within_limits,
    warn_beyond_linear_range,
)
from vgt7sim.errors import ParameterError
from vgt7sim.lti import (
    HardwareModel,
    Sampled,
    composed_plant,
    dare,
    filter_covariance,
    hardware_model,
    sampled_plant,
)
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.params import Params
from vgt7sim.sim.run import shared_plan
from vgt7sim.sim.spec import RunSpec, statistics_of

#: What the bound rests on (each a line of its report).
ASSUMPTIONS = (
    "the plant linearised along the plan: seven joints coupled through the viscous friction, the plant's inertia and "
    "drive, the drive lag, the delay, each period integrated as MuJoCo does (semi-implicit Euler in the run's "
    "sub-steps; the loops' constraint compliance left out)",
    "the task's white force unpredictable, redrawn every period; its deterministic forces (the plan's, the cutting "
    "force's direction, the thrust) known to the controller; the cutting force a damping while cruising, left out "
    "near stops",
    "the encoders' counts as white noise of a count's variance; dry friction left out; the joints the tip does not "
    "see held with 1e-12 of the tip's weight (it raises the bound by about 1e-4 of itself)",
    "the force varies about its nominal by no more than the actuator's limit plus that nominal (RMS, by duality)",
    "each instant's loop stationary (the bound's square is the mean over the path of each instant's)",
)
#: The parts of the bound, in the order the hardware's elements are added.
PARTS = ("sampling", "lag", "delay", "sensor")


def lqg_cost(sys: Sampled, w: np.ndarray, filt, r: np.ndarray, hold: float = 1e-12,
             ) -> tuple[float, np.ndarray, np.ndarray]:
    """The LQG loop of control weight ``r`` (7, 7, on the commanded acceleration): its tip variance [m^2], the
    force's covariance (7, 7) [N^2] and its gain K (the command ``-K x_hat``), from the Riccati and Lyapunov
    equations. ``hold``: the weight, relative to the tip's, that holds the joints the tip does not see.

    Raises:
        np.linalg.LinAlgError: the Riccati solution and the closed loop's covariance disagree (the equation is too
            ill conditioned at this weight: the caller drops it).
    """
    q = sys.Cz.T @ sys.Cz
    held = hold * np.trace(q)
    q[:7, :7] += held * np.eye(7)  # the joints the tip does not see, held (:data:`HOLDS`)
    p = dare(sys.A, sys.B, q, r, method="schur")
    k = np.linalg.solve(sys.B.T @ p @ sys.B + r, sys.B.T @ p @ sys.A)
    sigma_f, gain, omega = filt
    phi = sys.A - sys.B @ k
    if np.max(np.abs(np.linalg.eigvals(phi))) >= 1.0:
        raise np.linalg.LinAlgError("the LQR loop is not stable")
    drive = sys.G @ w @ sys.G.T if not np.any(omega) else gain @ omega @ gain.T
    est = solve_discrete_lyapunov(phi, drive)
    tip = float(np.trace(sys.Cz @ (est + sigma_f) @ sys.Cz.T))
    force = sys.mass @ k @ est @ k.T @ sys.mass.T
    if not np.any(omega):  # full information: the Riccati's own value, a second computation of the same number
        riccati = float(np.trace(p @ drive)) - float(np.trace(r @ k @ est @ k.T))
        if not math.isclose(riccati, tip + held * np.trace(est[:7, :7]), rel_tol=1e-5):
            raise np.linalg.LinAlgError(f"Riccati {riccati:.6g} against Lyapunov {tip:.6g}")
    return tip, force, k


@dataclass(frozen=True)
class Instant:
    """The plant at one instant of the plan, each part's model (:data:`PARTS`) and its filter, for the dual, and
    the share of the plan's time it stands for."""

    t: float
    systems: dict
    w: np.ndarray
    filters: dict
    weight: float = 1.0


def _dual(instants: list[Instant], part: str, budget: np.ndarray, lam: float,
          hold: float = 1e-12) -> tuple[float, float, float]:
    """``(dual value, mean tip variance, mean force use)`` at ``lam`` [m^2] (module docstring)."""
    tips, uses = [], []
    for inst in instants:
        sys = inst.systems[part]
        r = lam * sys.mass.T @ np.diag(1.0 / budget) @ sys.mass if lam > 0 else np.zeros((7, 7))
        tip, force, _ = lqg_cost(sys, inst.w, inst.filters[part], r, hold)
        tips.append(tip)
        uses.append(float(np.sum(np.diag(force) / budget)))
    weights = np.array([inst.weight for inst in instants])
    tip, use = float(np.average(tips, weights=weights)), float(np.average(uses, weights=weights))
    return tip + lam * (use - 7.0), tip, use


def markov_bound(instants: list[Instant], part: str) -> float:
    """The part of the tip variance no command can reach, whatever the force [m^2]: the first ``D + 1`` terms of
    the white force's response (a command computed after a period's force first moves the tip ``D + 1`` periods
    later), averaged over the instants. It is the cheap-control value where the sampled plant has no zero outside
    the unit circle (no lag: the double integrator's sampling zero at -1 or inside), and a weaker bound otherwise."""
    out = []
    for inst in instants:
        sys = inst.systems[part]
        x, total = sys.G, 0.0
        for _ in range(sys.delay + 1):
            total += float(np.trace(sys.Cz @ x @ inst.w @ x.T @ sys.Cz.T))
            x = sys.A @ x
        out.append(total)
    return float(np.average(out, weights=[inst.weight for inst in instants]))


#: The weights, relative to the tip's, that hold the joints the tip does not see (the twist, the legs' self-motion),
#: tried in turn: without one the Riccati equation is ill posed. The first raises the bound by about 1e-4 of itself
#: (4.4991 against 4.5041 um with the second under ``industrial``); the second solves a plant without friction.
HOLDS = (1e-12, 1e-9)


def dual_bound(instants: list[Instant], part: str, budget: np.ndarray) -> tuple[float, float, float]:
    """The largest dual value over ``lambda`` (a scan of ``log10 lambda`` from -26 to -2, then a golden search
    about its best: the dual is concave in ``lambda``): ``(bound [m^2], lambda, the force use at it)``. Weights at
    which the equations are too ill conditioned to trust (:func:`lqg_cost`) are passed over; where none is left, the
    next of :data:`HOLDS`. An unbounded force (``budget`` inf): the cheap-control value, lambda 0, or where that has
    no solution (a zero on the unit circle: no lag) the :func:`markov_bound`, which it then equals."""
    if not np.isfinite(budget).any():
        try:
            return _dual(instants, part, np.ones(7), 0.0)[0], 0.0, math.nan
        except (np.linalg.LinAlgError, ValueError):
            return markov_bound(instants, part), 0.0, math.nan
    budget = np.where(np.isfinite(budget), budget, 1e300)
    for hold in HOLDS:
        best = _golden(lambda lam, h=hold: _dual(instants, part, budget, lam, h))
        if math.isfinite(best[0]) and best[0] > 0:
            return best
    raise ParameterError("the bound's dual has no positive value: the loop cannot be solved at any force weight")


def _golden(dual) -> tuple[float, float, float]:
    """The largest of ``dual(lambda) -> (value, tip, use)`` over ``lambda`` (:func:`dual_bound`)."""
    best = (-math.inf, 0.0, math.nan)

    def value(log_lam: float) -> float:
        nonlocal best
        try:
            v, _, use = dual(10.0**log_lam)
        except (np.linalg.LinAlgError, ValueError):
            return -math.inf
        if v > best[0]:
            best = (v, 10.0**log_lam, use)
        return v

    grid = np.arange(-26.0, -1.0, 1.0)
    i = int(np.argmax([value(x) for x in grid]))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = value(a), value(b)
    while hi - lo > 0.05:
        if fa > fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = value(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = value(b)
    return best


@dataclass(frozen=True)
class Bound:
    """The bound of a task on a hardware profile (:func:`bound`).

    Attributes:
        task, hardware: names.
        rms_um: the lower bound on the RMS tip error [um].
        parts_um: the bound with the hardware's elements added one by one (:data:`PARTS`) [um], the last the bound.
        exact_um: the bound of the plant sampled exactly, as its time step goes to 0 (the plant integrates each
            period in sub-steps of semi-implicit Euler, which moves a joint about 10 % more under a held force).
        force_budget_N: the RMS force variation the bound allows each actuator, ``L + F_n`` [N, N m] (inf: none).
        force_use: the force use at the bound's weight, ``sum_i E[dF_i^2] / b_i`` (7 at most; nan: unlimited).
        lateral_rms_um: the bound on the RMS error across the step's direction (a hole's lateral) [um], or None.
        blind_time_s: ``(1 + D) T`` [s].
        apparent_mass_kg: the tip's apparent mass along the step (its least along the path) [kg].
        step_name, step_N, step_known_N: the task's declared step, without and with the force law [N].
        max_estimate_um, max_estimate_known_um: ``0.5 (dF / m) t_b^2`` for each [um].
        points: the instants the bound averages over (:func:`instants_of`).
        assumptions: what it rests on.
    """

    task: str
    hardware: str
    rms_um: float
    parts_um: dict
    exact_um: float
    force_budget_N: tuple
    force_use: float
    lateral_rms_um: float | None
    blind_time_s: float
    apparent_mass_kg: float
    step_name: str
    step_N: float
    step_known_N: float
    max_estimate_um: float
    max_estimate_known_um: float
    points: int
    assumptions: tuple = field(default=ASSUMPTIONS)

    def as_dict(self) -> dict:
        return asdict(self)


def plant_model(spec: RunSpec) -> DynamicsModel:
    """The plant's own dynamics, as the bound sees it: the plant's parameters and its hardware's drive (what the
    plant is, not what the controller believes)."""
    drive = spec.resolved.hardware.info().transmission
    truth = None if drive is None else drive.model_terms()
    return DynamicsModel(spec.plant_params or Params.nominal(), spec.body_set, drive=truth)


def instant_at(model: DynamicsModel, plan, k: int, stats, info, period: float, substeps: int) -> Instant:
    """The plant at sample ``k`` of the plan, each part's model (:data:`PARTS`, integrated in the plant's
    ``substeps``, and ``exact``: the whole of it sampled exactly) and its filter."""
    terms = model.terms(plan.q[k], np.zeros(7), check=False)
    mass, jac = terms.mass_matrix, terms.tip_jacobian
    viscous = model.params.joint_viscous
    if model.drive is not None:
        viscous = viscous + model.drive.viscous
    friction = np.diag(viscous)
    speed = float(np.linalg.norm(plan.rd[k]))
    if stats.cutting_force > 0 and speed >= max(stats.cruise_speed, 1e-9):
        u = plan.rd[k] / speed
        friction = friction + jac.T @ (stats.cutting_force / speed * (np.eye(3) - np.outer(u, u))) @ jac
    inv = np.linalg.inv(mass)
    w = inv @ jac.T @ np.diag(stats.white_variance) @ jac @ inv
    lag = np.asarray(info.lag_time_constant, dtype=float)
    delay = info.delay_periods
    v = np.diag(info.position_variance) / period**4
    hw = hardware_model(info, period, substeps)  # the parts' own linear models (every one has one: check_hardware)
    systems = {"sampling": composed_plant(mass, jac, friction, HardwareModel(None, (), ()), period, substeps),
               "lag": composed_plant(mass, jac, friction, HardwareModel(None, (), hw.substep_stages), period, substeps),
               "delay": composed_plant(mass, jac, friction, HardwareModel(None, hw.period_stages, hw.substep_stages),
                                       period, substeps, delay),
               "exact": sampled_plant(mass, jac, friction, lag, period, delay)}
    systems["sensor"] = systems["delay"]
    zero = np.zeros((7, 7))
    try:
        filters = {p: filter_covariance(systems[p], w, v if p in ("sensor", "exact") else zero) for p in systems}
    except np.linalg.LinAlgError as exc:
        raise ParameterError(f"the bound's filter of the plant at t = {plan.t[k]:.3f} s cannot be solved ({exc}): "
                             f"encoder resolution {list(info.resolution)}, noise {list(info.noise)}") from None
    return Instant(float(plan.t[k]), systems, w, filters)


def instants_of(plan, stats, points: int) -> list[tuple[int, float]]:
    """The plan's samples the bound averages over, with the share of the time each stands for: ``points`` at the
    midpoints of equal shares of the time the task cruises (its cutting force a damping) and a quarter as many (at least 2) over
    the time near its stops, each group weighted by its share of the plan (the cutting force's damping jumps at the
    cruising speed: samples evenly spread in time alone converge slowly)."""
    speed = np.linalg.norm(plan.rd, axis=1)
    near = speed < stats.cruise_speed if stats.cutting_force > 0 else np.zeros(len(speed), dtype=bool)
    out = []
    for mask, n in ((~near, points), (near, max(2, points // 4))):
        idx = np.flatnonzero(mask)
        if len(idx) == 0:
            continue
        n = min(n, len(idx))
        pick = np.unique(idx[((np.arange(n) + 0.5) / n * len(idx)).astype(int)])  # the midpoints of n equal shares
        out += [(int(k), len(idx) / len(speed) / len(pick)) for k in pick]
    return out


def problem(spec: RunSpec, points: int, force_budget) -> tuple:
    """What :func:`bound` solves: ``(resolved spec, force statistics, hardware info, plan, plant model, the
    instants' samples, the :class:`Instant` s, the force budget squared)``; :func:`dual_bound` of the instants
    and budget gives one part (its checks and errors are :func:`bound`'s)."""
    res = spec.validate()
    stats = statistics_of(spec)
    if stats is None:
        raise ParameterError(f"task {res.task.name}{' without forces' if not spec.forces else ''} declares no force "
                             "statistics (its force model's statistics()): there is no bound to compute")
    info = res.hardware.info()
    period = spec.settings.control_period
    check_hardware(res.hardware.name, info, period, spec.settings.substeps)
    plan = shared_plan(spec)
    model = plant_model(spec)
    picks = instants_of(plan, stats, points)
    instants = [dataclasses.replace(instant_at(model, plan, k, stats, info, period, spec.settings.substeps), weight=w)
                for k, w in picks]
    nominal = np.abs(model.inverse(plan.q, plan.qd, plan.qdd, check=False)).max(axis=0)
    limit = np.asarray(info.force_limit, dtype=float)
    check_plan_within_limits(res.hardware.name, res.task.name, nominal, limit)
    return res, stats, info, plan, model, [k for k, _ in picks], instants, budget_squared(force_budget, limit, nominal)


def bound(spec: RunSpec, points: int = 11, force_budget=None, progress=None) -> Bound:
    """The minimum-variance bound of a run's task on its hardware (module docstring), over ``points`` instants
    evenly spread along its plan. ``force_budget``: the RMS force variation each actuator may spend (7,) or one
    number [N, N m] (None: ``L + F_n`` from the limits, inf where there is none): the bound of controllers that
    spend no more (a tighter bound for a gentler controller).
    ``progress``: called with one line as each part is done (about 2 s per point on 2 cores).

    Raises:
        ParameterError: the run has no forces, its task's force model declares no statistics, or ``points`` < 2.
    """
    if not isinstance(spec, RunSpec):
        raise ParameterError(f"bound() needs a RunSpec, got {spec!r}")
    if not (isinstance(points, int) and 2 <= points <= MAX_POINTS):
        raise ParameterError(f"bound points must be an integer in [2, {MAX_POINTS}] (each costs about 2 s on 2 cores), "
                             f"got {points!r}")
    res, stats, info, plan, model, ks, instants, budget = problem(spec, points, force_budget)
    period = spec.settings.control_period
    parts, use, exact, lateral = dict.fromkeys(PARTS, 0.0), math.nan, 0.0, None
    if any(stats.white_variance):  # else nothing unpredictable: the plan is followed exactly, the bound is 0
        for i, part in enumerate(PARTS):
            value, _, use = dual_bound(instants, part, budget)
            parts[part] = math.sqrt(value) * 1e6
            if progress is not None:
                progress(f"{part}: {parts[part]:.4g} um ({i + 1} of {len(PARTS) + 1})")
        exact = math.sqrt(dual_bound(instants, "exact", budget)[0]) * 1e6
    if stats.step_direction is not None:
        lateral = _lateral(instants, np.array(stats.step_direction), budget) if any(stats.white_variance) else 0.0
    warn_beyond_linear_range(parts["sensor"], res.hardware.name, budget)
    return Bound(task=res.task.name, hardware=res.hardware.name, rms_um=parts["sensor"], parts_um=parts, exact_um=exact,
                 force_budget_N=tuple(float(x) for x in np.sqrt(budget)), force_use=use, lateral_rms_um=lateral,
                 points=len(instants), **_largest(model, plan, ks, stats, info.delay_periods, period))


def _lateral(instants: list[Instant], axis: np.ndarray, budget: np.ndarray) -> float:
    """The bound on the RMS error across ``axis`` [um]: the tip error projected on the plane across it."""
    across = np.eye(3) - np.outer(axis, axis)
    moved = [dataclasses.replace(i, systems={**i.systems, "sensor": dataclasses.replace(
        i.systems["sensor"], Cz=across @ i.systems["sensor"].Cz)}) for i in instants]
    return math.sqrt(dual_bound(moved, "sensor", budget)[0]) * 1e6


def _largest(model: DynamicsModel, plan, ks, stats, delay: int, period: float) -> dict:
    """The estimate of the largest error from the task's step (module docstring)."""
    blind = (1 + delay) * period
    masses = []
    for k in ks:
        terms = model.terms(plan.q[k], np.zeros(7), check=False)
        jac = terms.tip_jacobian
        mobility = jac @ np.linalg.solve(terms.mass_matrix, jac.T)
        if stats.step_direction is None:
            masses.append(1.0 / float(np.linalg.eigvalsh(mobility)[-1]))
        else:
            u = np.asarray(stats.step_direction)
            masses.append(1.0 / float(u @ mobility @ u))
    m = min(masses)
    return {"blind_time_s": blind, "apparent_mass_kg": m, "step_name": stats.step_name, "step_N": stats.step,
            "step_known_N": stats.step_known, "max_estimate_um": 0.5 * stats.step / m * blind**2 * 1e6,
            "max_estimate_known_um": 0.5 * stats.step_known / m * blind**2 * 1e6}

