"""Desired joint trajectories: the optimal IK path with its exact velocities and accelerations.

:func:`plan` samples a Cartesian trajectory at the control rate and returns q_d, q-dot_d and
q-ddot_d. Positions are the exact optimum of eq 12 at every sample. Velocities and
accelerations are not finite differences: they come from differentiating the KKT
conditions of the optimum along the path,

    K [q-dot; lam-dot]   = [0; r-dot]
    K [q-ddot; lam-ddot] = [-(2 sum_k lam-dot_k H_k q-dot + grad_q(lam . J-dot q-dot)); r-ddot - J-dot q-dot]

with ``K = [[W, J^T], [J, 0]]``, ``W = hess Phi + sum_k lam_k H_k`` (joints on a limit held
fixed). The only numerical derivative is the gradient of the bias term, a central difference
whose accuracy the tests verify.

Speed: a sequential warm-started pass solves every 50 ms; cubic Hermite interpolation of those
solutions (with their exact velocities) seeds a batched Newton correction of all samples at
once. Samples whose active set differs are re-solved one by one.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import vgt7sim.libm as libm
import vgt7sim.linalg as la
from vgt7sim.errors import ParameterError, UnknownNameError, UnreachableError
from vgt7sim.files import atomic_write_npz
from vgt7sim.params import ACTUATED_NAMES, Params
from vgt7sim.planning.ik import ik_solve
from vgt7sim.planning.kkt import KKT_TOL, TIP_TOL, joint_limit_cost, kkt_matrix, least_squares_multipliers
from vgt7sim.planning.paths import PathSample, TipPath, sample_times
from vgt7sim.planning.redundancy import ForceObjective, force_optimal_plan
from vgt7sim.planning.tool_axis import task_hessian, task_jets, tool_axis

#: Spacing of the sequential pass [s].
COARSE_SPACING = 0.05
#: What ``plan(redundancy=...)`` spends the self-motion on.
REDUNDANCIES = ("joint-limits", "forces")
#: Step of the central difference for the gradient of the bias term [m].
BIAS_GRADIENT_STEP = 1e-5


@dataclass(frozen=True)
class LimitEvent:
    """A stretch of the path during which a joint sits on a limit."""

    joint: str
    t_start: float
    t_end: float
    value: float


@dataclass(frozen=True)
class JointPlan:
    """A desired joint trajectory sampled at ``rate_hz``.

    Attributes:
        t: sample times (N,) [s].
        q, qd, qdd: desired actuated positions, velocities, accelerations (N, 7) [m, rad, ...].
        r, rd, rdd: the Cartesian tip path it was planned for (N, 3) [m, m/s, m/s^2].
        multipliers: Lagrange multipliers of the task constraints (N, 3), or (N, 5) with the tool axis.
        at_limit: joints on a limit at each sample (N, 7) bool.
        rate_hz: sample rate [Hz].
        axis: the tool axis held at each sample (N, 3), or None when the plan holds the tip alone.
        stats: how the plan was computed (timings, fallbacks).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    rdd: np.ndarray
    multipliers: np.ndarray
    at_limit: np.ndarray
    rate_hz: float
    axis: np.ndarray | None = None
    stats: dict = field(default_factory=dict, compare=False)

    def __len__(self) -> int:
        return len(self.t)

    def window(self, start: int, stop: int) -> JointPlan:
        """The samples ``start`` to ``stop`` (exclusive) of the plan, its stats kept."""
        cut = slice(start, stop)
        return JointPlan(t=self.t[cut], q=self.q[cut], qd=self.qd[cut], qdd=self.qdd[cut], r=self.r[cut],
                         rd=self.rd[cut], rdd=self.rdd[cut], multipliers=self.multipliers[cut],
                         at_limit=self.at_limit[cut], rate_hz=self.rate_hz,
                         axis=None if self.axis is None else self.axis[cut], stats=dict(self.stats))

    @property
    def limit_events(self) -> list[LimitEvent]:
        """When and which joint sits on a limit (empty if none)."""
        events = []
        for j, name in enumerate(ACTUATED_NAMES):
            on = self.at_limit[:, j]
            if not on.any():
                continue
            edges = np.flatnonzero(np.diff(np.concatenate(([0], on.astype(int), [0]))))
            for a, b in zip(edges[::2], edges[1::2], strict=True):
                events.append(LimitEvent(name, float(self.t[a]), float(self.t[b - 1]), float(self.q[a, j])))
        return events

    def save(self, path: Path | str) -> Path:
        """Write to an ``.npz`` file (atomically)."""
        extra = {} if self.axis is None else {"axis": self.axis}
        return atomic_write_npz(path, t=self.t, q=self.q, qd=self.qd, qdd=self.qdd, r=self.r, rd=self.rd,
                                rdd=self.rdd, multipliers=self.multipliers, at_limit=self.at_limit,
                                rate_hz=np.array(self.rate_hz), **extra)

    @classmethod
    def load(cls, path: Path | str) -> JointPlan:
        """Read a file written by :meth:`save`."""
        with np.load(path) as z:
            missing = {"t", "q", "qd", "qdd", "r", "rd", "rdd", "multipliers", "at_limit", "rate_hz"} - set(z.files)
            if missing:
                raise ParameterError(f"{path}: not a joint trajectory file, missing {sorted(missing)}")
            return cls(t=z["t"], q=z["q"], qd=z["qd"], qdd=z["qdd"], r=z["r"], rd=z["rd"], rdd=z["rdd"],
                       multipliers=z["multipliers"], at_limit=z["at_limit"], rate_hz=float(z["rate_hz"]),
                       axis=z["axis"] if "axis" in z.files else None)


def _hermite(t_c: np.ndarray, q_c: np.ndarray, v_c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of (q, q-dot) knots at t_c onto t."""
    i = np.clip(np.searchsorted(t_c, t, side="right") - 1, 0, len(t_c) - 2)
    h = (t_c[i + 1] - t_c[i])[:, None]
    s = ((t - t_c[i]) / (t_c[i + 1] - t_c[i]))[:, None]
    s3 = libm.power(s, 3.0)  # libm's pow: the same on every CPU
    h00, h10 = 2 * s3 - 3 * s**2 + 1, s3 - 2 * s**2 + s
    h01, h11 = -2 * s3 + 3 * s**2, s3 - s**2
    return h00 * q_c[i] + h10 * h * v_c[i] + h01 * q_c[i + 1] + h11 * h * v_c[i + 1]


def _targets(samp: PathSample) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The task's target, velocity and acceleration (N, m): the tip, with the platform angles when the path holds
    the tool axis."""
    if samp.angles is None:
        return samp.r, samp.rd, samp.rdd
    return (np.concatenate((samp.r, samp.angles), 1), np.concatenate((samp.rd, samp.angles_d), 1),
            np.concatenate((samp.rdd, samp.angles_dd), 1))


def optimal_rates(q: np.ndarray, lam: np.ndarray, active: np.ndarray, rd: np.ndarray, rdd: np.ndarray,
                  params: Params, *, hess: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations of the optimal IK path (batched).

    Args:
        q: optimal configurations (N, 7).
        lam: their multipliers (N, m): m = 3 for the tip, 5 with the tool axis.
        active: joints on a limit (N, 7) bool (held fixed).
        rd, rdd: the task's velocity and acceleration (N, m): the tip's [m/s, m/s^2], then the platform angles'
            [rad/s, rad/s^2] with the tool axis.
        params: parameter set.
        hess: the task's Hessian at q (N, m, 7, 7), computed if None.

    Returns:
        ``(qd, qdd)``, each (N, 7).
    """
    n, m = lam.shape
    with_axis = m == 5
    jets = task_jets(q, np.zeros_like(q), params, with_axis=with_axis, strict=True)
    if hess is None:
        hess = task_hessian(q, params, with_axis=with_axis)
    _, _, w_diag = joint_limit_cost(q, params)
    k = kkt_matrix(w_diag, hess, lam, jets.jac, active)
    rhs = np.zeros((n, 7 + m))
    rhs[:, 7:] = rd
    sol = la.solve(k, rhs[..., None])[..., 0]
    qd, lam_d = sol[:, :7] * ~active, sol[:, 7:]
    bias = task_jets(q, qd, params, with_axis=with_axis).bias
    # gradient of lam . bias(q, qd) w.r.t. q, by central differences over the six legs
    grad = np.zeros((n, 7))
    h = BIAS_GRADIENT_STEP
    for i in range(6):
        e = np.zeros(7)
        e[i] = h
        bp = task_jets(q + e, qd, params, with_axis=with_axis, strict=False).bias
        bm = task_jets(q - e, qd, params, with_axis=with_axis, strict=False).bias
        grad[:, i] = np.einsum("nk,nk->n", lam, (bp - bm) / (2 * h))
    hq = np.einsum("nkij,nj->nki", hess, qd)
    rhs = np.zeros((n, 7 + m))
    rhs[:, :7] = -(2.0 * np.einsum("nk,nki->ni", lam_d, hq) + grad) * ~active
    rhs[:, 7:] = rdd - bias
    sol = la.solve(k, rhs[..., None])[..., 0]
    return qd, sol[:, :7] * ~active


def _batched_newton(q: np.ndarray, r: np.ndarray, active: np.ndarray, params: Params,
                    iterations: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Newton on the KKT conditions for all samples at once (targets ``r`` (N, m)), the active sets held fixed.

    Returns ``(q, lam, hess, ok)``; ``ok`` marks samples that converged within the limits.
    """
    with_axis = r.shape[1] == 5
    _, _, w_diag = joint_limit_cost(q, params)
    jets = task_jets(q, np.zeros_like(q), params, with_axis=with_axis, strict=False)
    good = np.all(np.isfinite(jets.jac.reshape(len(q), -1)), axis=1)
    q = np.where(good[:, None], q, 0.5 * (params.lower + params.upper))
    jets = task_jets(q, np.zeros_like(q), params, with_axis=with_axis, strict=False)
    _, grad, _ = joint_limit_cost(q, params)
    lam = least_squares_multipliers(jets.jac, grad, ~active)
    hess = task_hessian(q, params, with_axis=with_axis, strict=False)  # quasi-Newton: held over the iterations
    for _ in range(iterations):
        _, grad, _ = joint_limit_cost(q, params)
        k = kkt_matrix(w_diag, hess, lam, jets.jac, active)
        rhs = np.concatenate((-grad * ~active, r - jets.value), axis=1)
        with np.errstate(all="ignore"):
            sol = la.solve(k, rhs[..., None])[..., 0]
        q = q + sol[:, :7] * ~active
        lam = sol[:, 7:]
        jets = task_jets(q, np.zeros_like(q), params, with_axis=with_axis, strict=False)
    _, grad, _ = joint_limit_cost(q, params)
    with np.errstate(invalid="ignore"):
        stat = (grad + np.einsum("nkj,nk->nj", jets.jac, lam)) * ~active
        tip_err = np.linalg.norm(jets.value - r, axis=1)
        mu = -(grad + np.einsum("nkj,nk->nj", jets.jac, lam))
        wrong_sign = active & (((q >= params.upper) & (mu < -KKT_TOL)) | ((q <= params.lower) & (mu > KKT_TOL)))
        ok = (good & (tip_err < 10 * TIP_TOL) & (np.linalg.norm(stat, axis=1) < 10 * KKT_TOL)
              & np.all(q >= params.lower, axis=1) & np.all(q <= params.upper, axis=1) & ~wrong_sign.any(axis=1))
    hess = task_hessian(np.where(ok[:, None], q, params.q_home), params, with_axis=with_axis)
    return q, lam, hess, ok


#: The most samples a plan holds: 10 minutes at 1 kHz (a plan and a run's record take about 1.5 kB a sample, so this
#: bounds one run's memory near a gigabyte).
MAX_PLAN_SAMPLES = 600_001


def check_plan_size(t_span: tuple[float, float], rate_hz: float) -> int:
    """The number of samples of a plan of ``t_span`` at ``rate_hz``, or a :class:`ParameterError` beyond
    :data:`MAX_PLAN_SAMPLES` (before anything is allocated)."""
    t0, t1 = (float(x) for x in t_span)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 >= t0):
        raise ParameterError(f"the path's time span must be finite with t1 >= t0 [s], got ({t0!r}, {t1!r})")
    if not (isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ParameterError(f"rate_hz must be a finite number > 0 [Hz], got {rate_hz!r}")
    n = (t1 - t0) * rate_hz + 1
    if n > MAX_PLAN_SAMPLES:
        raise ParameterError(f"a path of {t1 - t0:.6g} s at {rate_hz:g} Hz needs {n:.4g} samples; a plan holds at most "
                             f"{MAX_PLAN_SAMPLES} ({(MAX_PLAN_SAMPLES - 1) / rate_hz:g} s at this rate)")
    return int(n)


def plan(trajectory: TipPath, params: Params, *, rate_hz: float = 1000.0, q0=None,
         progress: Callable[[str], None] | None = None, redundancy: str = "joint-limits",
         objective: ForceObjective | None = None) -> JointPlan:
    """The desired joint trajectory for a tip path, sampled at ``rate_hz``.

    A trajectory whose samples carry platform angles (e.g. :class:`~vgt7sim.planning.paths.WithAxis`) is planned
    with the tool axis held as well (eq 12 with five constraints); the result's ``axis`` records it.

    Args:
        trajectory: the Cartesian path (e.g. ``case_study(1).path``).
        params: parameter set (the controller's model of the kinematics).
        rate_hz: sample rate [Hz] (the control rate; default 1 kHz).
        q0: start of the first solve (7,) [m, rad]; ``home`` if None.
        progress: called with short status lines.
        redundancy: what the self-motion is spent on: ``joint-limits`` (eq 12, the default) or ``forces`` (the
            actuator forces of the controller's model over the whole path, :mod:`vgt7sim.planning.redundancy`,
            warm-started from the eq-12 plan).
        objective: the force objective with ``redundancy="forces"`` (weights, expected tool force, joint-limit
            weight, margin); :class:`~vgt7sim.planning.redundancy.ForceObjective` defaults if None.

    Raises:
        UnreachableError: a point of the path cannot be reached, or its axis cannot be held there; the message
            names its time.
        UnknownNameError: another ``redundancy``.
    """
    if not (callable(getattr(trajectory, "sample", None)) and hasattr(trajectory, "t_span")):
        raise ParameterError(f"plan() needs a tip path (a TipPath: t_span and sample(t), e.g. case_study(1).path), got "
                             f"{trajectory!r}")
    if not isinstance(params, Params):
        raise ParameterError(f"plan() needs the controller model's Params (e.g. Params.nominal()), got {params!r}")
    check_plan_size(trajectory.t_span, rate_hz)
    if redundancy not in REDUNDANCIES:
        raise UnknownNameError("redundancy", redundancy, REDUNDANCIES)
    if redundancy == "forces":
        (objective or ForceObjective()).validate()  # a bad objective fails before the eq-12 plan is made
    jt = _plan_eq12(trajectory, params, rate_hz=rate_hz, q0=q0, progress=progress)
    if redundancy == "forces":
        if jt.axis is not None:
            raise ParameterError("redundancy='forces' plans the tip alone; a path that holds the tool axis has one "
                                 "self-motion left, which stays with eq 12 (use redundancy='joint-limits')")
        return force_optimal_plan(jt, params, objective or ForceObjective(), progress=progress)
    return jt


def _plan_eq12(trajectory: TipPath, params: Params, *, rate_hz: float, q0,
               progress: Callable[[str], None] | None) -> JointPlan:
    """Eq 12's plan (see :func:`plan`)."""
    say = progress or (lambda _msg: None)
    clock = time.perf_counter()
    t = sample_times(trajectory.t_span, rate_hz)
    samp = trajectory.sample(t)
    target, target_d, target_dd = _targets(samp)
    m = target.shape[1]
    axes = None if samp.angles is None else tool_axis(samp.angles)
    n = len(t)
    stride = max(1, int(round(COARSE_SPACING * rate_hz)))
    idx_c = np.unique(np.concatenate((np.arange(0, n, stride), [n - 1])))
    # 1. sequential warm-started pass
    q_c = np.zeros((len(idx_c), 7))
    lam_c = np.zeros((len(idx_c), m))
    act_c = np.zeros((len(idx_c), 7), bool)
    q_prev, act_prev = (None if q0 is None else np.asarray(q0, float)), None
    for j, i in enumerate(idx_c):
        guess = q_prev
        if j >= 2:  # linear extrapolation of the last two knots
            a = (t[i] - t[idx_c[j - 1]]) / (t[idx_c[j - 1]] - t[idx_c[j - 2]])
            guess = np.clip(q_c[j - 1] + a * (q_c[j - 1] - q_c[j - 2]), params.lower, params.upper)
        try:
            sol = ik_solve(samp.r[i], params, axis=None if axes is None else axes[i], q0=guess, active=act_prev)
        except UnreachableError as exc:
            raise UnreachableError(f"at t = {t[i]:.4f} s: {exc}") from None
        q_c[j], lam_c[j], act_c[j] = sol.q, sol.multipliers, sol.at_limit
        q_prev, act_prev = sol.q, sol.at_limit
    t_coarse = time.perf_counter() - clock
    say(f"planned {len(idx_c)} knots sequentially in {t_coarse:.2f} s")
    # 2. Hermite seeds and a batched Newton correction
    qd_c, _ = optimal_rates(q_c, lam_c, act_c, target_d[idx_c], target_dd[idx_c], params)
    seed = _hermite(t[idx_c], q_c, qd_c, t) if len(idx_c) > 1 else np.tile(q_c[0], (n, 1))
    seg = np.clip(np.searchsorted(t[idx_c], t, side="right") - 1, 0, max(len(idx_c) - 2, 0))
    active = act_c[seg] & act_c[np.minimum(seg + 1, len(idx_c) - 1)]
    lo, hi = params.lower, params.upper
    seed = np.where(active & (np.abs(seed - hi) < np.abs(seed - lo)), hi, np.where(active, lo, seed))
    q, lam, hess, ok = _batched_newton(seed, target, active, params)
    # 3. one-by-one for the rest (active-set changes)
    redo = np.flatnonzero(~ok)
    for i in redo:
        try:
            sol = ik_solve(samp.r[i], params, axis=None if axes is None else axes[i], q0=np.clip(seed[i], lo, hi),
                           active=active[i])
        except UnreachableError as exc:
            raise UnreachableError(f"at t = {t[i]:.4f} s: {exc}") from None
        q[i], lam[i], active[i] = sol.q, sol.multipliers, sol.at_limit
        hess[i] = task_hessian(sol.q, params, with_axis=m == 5)
    at_limit = active | (q <= lo) | (q >= hi)
    qd, qdd = optimal_rates(q, lam, at_limit, target_d, target_dd, params, hess=hess)
    wall = time.perf_counter() - clock
    say(f"planned {n} samples at {rate_hz:g} Hz in {wall:.2f} s ({len(redo)} solved one by one)")
    return JointPlan(t=t, q=q, qd=qd, qdd=qdd, r=samp.r, rd=samp.rd, rdd=samp.rdd, multipliers=lam,
                           at_limit=at_limit, rate_hz=float(rate_hz), axis=axes,
                           stats={"wall_s": wall, "sequential_s": t_coarse, "knots": len(idx_c),
                                  "one_by_one": len(redo)})
