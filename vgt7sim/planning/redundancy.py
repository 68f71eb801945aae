"""Redundancy resolution that lowers the actuator forces: a global optimum over the whole path.

The VGT-7 has six legs for a three-dimensional tip path (psi3 turns the tool and moves neither the tip nor,
for the axisymmetric tool, the load): a three-dimensional self-motion that eq 12 spends on the joint limits.
Here it is spent on the forces instead. Over the path, minimise

    J(z) = mean_t [ sum_i w_i (F_i(t) / F_ref)^2 ] + w_lim mean_t Phi(q(t)) + rho mean_t sum_i viol_i(t)^2,
    F = M(q) q-ddot + C(q, q-dot) - J_tip^T f_expected(t)         (the controller's model, eqs 15-16)

with ``Phi`` eq 12's joint-limit cost (``w_lim = 0``: forces alone), ``viol`` how far a joint is inside its
``margin`` of a limit (as a fraction of the margin), and ``F_ref`` the eq-12 plan's RMS force (for scale).

**Parameterisation of the self-motion.** Three fixed combinations of the legs, ``y = S q_legs`` (S: 3 x 6, the
directions the tip Jacobian is blindest to along the eq-12 plan), follow ``y(t) = y_12(t) + z(t)``: the eq-12
plan's own values plus a clamped cubic B-spline ``z(t)`` whose coefficients are the unknowns (C2, so q-ddot is
continuous). At each sample the legs solve ``P(q) = r(t), S q = y(t)`` exactly (Newton on the 6 x 6 system
``A = [J; S]``), and

    q-dot  = A^-1 [r-dot; y-dot],     q-ddot = A^-1 ([r-ddot; y-ddot] - [J-dot q-dot; 0]),

so the tip path holds to Newton's tolerance and q-dot, q-ddot are its exact derivatives. This is a *global*
method: the whole path's spline is optimised at once (Levenberg-Marquardt, :mod:`~vgt7sim.planning.levenberg_marquardt`), warm
started at ``z = 0``, the eq-12 plan. Each sample's residuals depend only on that sample's ``(y, y-dot,
y-ddot)``, so the Jacobian is the product of nine batched finite differences and the spline's basis.

A *local* (instantaneous) minimisation of the forces is known to run away on long paths (Hollerbach and Suh,
1987); ``experiments/force_redundancy.py`` shows it beside this one.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import BSpline

import vgt7sim.linalg as la
from vgt7sim.errors import ParameterError, UnreachableError
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.params import Params
from vgt7sim.planning.levenberg_marquardt import levenberg_marquardt

#: Spacing of the samples the objective is evaluated at [s].
OBJECTIVE_SPACING = 0.01
#: Spacing of the spline's knots [s].
KNOT_SPACING = 0.25
#: Weight of the joint-limit margin penalty.
MARGIN_PENALTY = 1.0e3
#: Weight of the penalty on a force beyond its bounds (``ForceObjective.force_bounds``), per unit of the eq-12
#: plan's RMS force: the forces' own cost is one, so an excess costs as much as a force 300 times its size.
FORCE_PENALTY = 1.0e5
#: How many times the evaluations the optimiser may take with the forces bounded.
BOUNDED_EVALUATIONS = 3
#: The penalty starts this fraction of the range further in than the margin asked, so that the penalty's own slack
#: (the optimum sits where the penalty balances the forces) stays inside the margin [-].
MARGIN_SLACK = 0.003
#: Each residual of a rejected trial step (one outside the assemblable region).
REJECTED = 1.0e3
#: Below this RMS force [N] of the eq-12 plan the force objective is called flat.
FLAT_FORCE = 1.0e-9


@dataclass(frozen=True)
class ForceObjective:
    """What ``redundancy="forces"`` minimises.

    Attributes:
        weights: weight of each actuator's squared force (7,) [-] (legs 1, the twist 1).
        expected_force: the force the task expects at the tool, ``f(t (N,), r-dot (N, 3)) -> (N, 3)`` [N], or None
            (e.g. the nominal cutting force against the planned velocity; never the random disturbance).
        limit_weight: weight of eq 12's joint-limit cost beside the forces (0: forces alone).
        margin: the joints stay this fraction of their range inside their limits [-].
        body_set: the controller's dynamics model (``lumped`` or ``full``).
        drive: the drive train the model is told of (a :class:`~vgt7sim.model.dynamics.DriveModel`), or None.
        force_bounds: the force each actuator may use, ``f(t (N,), q (N, 7), q-dot (N, 7)) -> (lo, hi)`` each
            (N, 7) [N, N m] (the drives' limits less the headroom a plan keeps:
            :func:`~vgt7sim.planning.feasibility.headroom_asked`), held as hard constraints by a penalty of
            :data:`FORCE_PENALTY` on any excess; None: unbounded.
    """

    weights: tuple[float, ...] = (1.0,) * 7
    expected_force: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    limit_weight: float = 0.0
    margin: float = 0.05
    body_set: str = "lumped"
    drive: object = None
    force_bounds: Callable | None = None

    def validate(self) -> None:
        w = np.asarray(self.weights, dtype=float)
        if w.shape != (7,) or not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
            raise ParameterError(f"force weights must be 7 finite numbers >= 0, not all 0; got {self.weights!r}")
        if not (np.isfinite(self.limit_weight) and self.limit_weight >= 0):
            raise ParameterError(f"limit_weight must be a finite number >= 0, got {self.limit_weight!r}")
        if not (np.isfinite(self.margin) and 0 <= self.margin < 0.5):
            raise ParameterError(f"margin must be a fraction of the joint range in [0, 0.5), got {self.margin!r}")


@dataclass(frozen=True)
class _Path:
    """The tip path and the eq-12 plan at the samples the objective reads."""

    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    rdd: np.ndarray
    q12: np.ndarray
    qd12: np.ndarray
    qdd12: np.ndarray
    f_exp: np.ndarray


def blind_directions(jac_legs: np.ndarray) -> np.ndarray:
    """The 3 x 6 selection S: the orthonormal directions of the legs that the tip Jacobians (N, 3, 6) are
    blindest to, together (the smallest right-singular vectors of the stacked, normalised Jacobians)."""
    stacked = (jac_legs / np.linalg.norm(jac_legs, axis=(1, 2), keepdims=True)).reshape(-1, 6)
    return la.right_singular(stacked)[1][3:]


class SelfMotion:
    """Configurations, rates and residuals of the self-motion ``y = S q_legs`` along a path (batched)."""

    def __init__(self, path: _Path, params: Params, objective: ForceObjective, selection: np.ndarray) -> None:
        self.path, self.params, self.obj, self.S = path, params, objective, selection
        self.model = DynamicsModel(params, objective.body_set, drive=objective.drive)
        self.w = np.sqrt(np.asarray(objective.weights, dtype=float))
        self.mid = 0.5 * (params.lower + params.upper)
        self.span = params.upper - params.lower
        self.q_guess = path.q12.copy()
        self.f_ref = max(float(np.sqrt(np.mean(self.forces(*self.motion(*self.y12())) ** 2))), 1e-12)

    def y12(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The eq-12 plan's (y, y-dot, y-ddot) at the samples, each (N, 3)."""
        p, s = self.path, self.S
        return la.matmul(p.q12[:, :6], s.T), la.matmul(p.qd12[:, :6], s.T), la.matmul(p.qdd12[:, :6], s.T)

    def motion(self, y: np.ndarray, yd: np.ndarray, ydd: np.ndarray, *, tol: float = 1e-13,
               remember: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q-dot, q-ddot (N, 7) with the tip on the path and ``S q_legs = y`` (psi3 held at the eq-12 plan's).

        Raises:
            UnreachableError: Newton does not converge at some sample (names its time).
        """
        p, params = self.path, self.params
        q, bad = self._newton(self.q_guess.copy(), y, tol)
        if bad.any():  # start over from the eq-12 plan, moving y there from its own values in stages
            y12 = self.y12()[0]
            qb = p.q12[bad].copy()
            for frac in np.linspace(0.125, 1.0, 8):
                qb, still = self._newton(qb, y12[bad] + frac * (y[bad] - y12[bad]), tol, rows=np.flatnonzero(bad))
                if still.any():
                    k = int(np.flatnonzero(bad)[np.argmax(still)])
                    raise UnreachableError(f"at t = {p.t[k]:.4f} s the self-motion leaves the assemblable region; "
                                           "try a larger limit_weight or margin")
            q[bad] = qb
        if remember:
            self.q_guess = q.copy()
        _, a = self._system(q, strict=True)
        qd = np.zeros_like(q)
        qd[:, :6] = la.solve(a, np.concatenate((p.rd, yd), axis=1)[..., None])[..., 0]
        qd[:, 6] = p.qd12[:, 6]
        bias = tip_jets(q, qd, params, check=False).bias
        qdd = np.zeros_like(q)
        qdd[:, :6] = la.solve(a, np.concatenate((p.rdd - bias, ydd), axis=1)[..., None])[..., 0]
        qdd[:, 6] = p.qdd12[:, 6]
        return q, qd, qdd

    def _newton(self, q: np.ndarray, y: np.ndarray, tol: float, rows: np.ndarray | None = None,
                iterations: int = 30) -> tuple[np.ndarray, np.ndarray]:
        """Newton on ``P(q) = r, S q_legs = y`` for the samples ``rows`` (all if None); returns q and the samples
        that did not converge."""
        r = self.path.r if rows is None else self.path.r[rows]
        target = np.concatenate((r, y), axis=1)
        for _ in range(iterations):
            g, a = self._system(q, strict=False)
            g = g - target
            done = np.all(np.abs(g) < tol, axis=1)
            if done.all():
                break
            with np.errstate(all="ignore"):
                step = la.solve(a, g[..., None])[..., 0]
            q[:, :6] -= np.where(done[:, None], 0.0, step)
        g = self._system(q, strict=False)[0] - target
        with np.errstate(invalid="ignore"):
            bad = ~np.all(np.abs(g) < 1e3 * tol, axis=1)
        return q, bad

    def _system(self, q: np.ndarray, *, strict: bool) -> tuple[np.ndarray, np.ndarray]:
        """The values ``(P(q), S q_legs)`` (N, 6) and their Jacobian ``A = [J; S]`` over the legs (N, 6, 6)."""
        jets = tip_jets(q, np.zeros_like(q), self.params, check=False, strict=strict)
        value = np.concatenate((jets.pos, la.matmul(q[:, :6], self.S.T)), axis=1)
        return value, np.concatenate((jets.jac[:, :, :6], np.broadcast_to(self.S, (len(q), 3, 6))), axis=1)

    def forces(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """The controller model's actuator forces F = M q-ddot + C - J^T f_expected (N, 7) [N, N m]."""
        return self.model.inverse(q, qd, qdd, self.path.f_exp, check=False)

    def residuals(self, y: np.ndarray, yd: np.ndarray, ydd: np.ndarray, *, remember: bool = False) -> np.ndarray:
        """Each sample's residuals (N, 21): weighted forces, joint-limit cost, margin violations (see the module)."""
        q, qd, qdd = self.motion(y, yd, ydd, remember=remember)
        n = len(q)
        force = self.w * self.forces(q, qd, qdd) / self.f_ref
        limit = np.sqrt(self.obj.limit_weight / 7.0) * (q - self.mid) / self.span
        m = (self.obj.margin + MARGIN_SLACK) * self.span
        inside = np.maximum(0.0, (self.params.lower + m) - q) + np.maximum(0.0, q - (self.params.upper - m))
        viol = np.sqrt(MARGIN_PENALTY) * inside / m
        if self.obj.force_bounds is None:
            return np.concatenate((force, limit, viol), axis=1) / np.sqrt(n)
        f = self.forces(q, qd, qdd)
        lo, hi = self.obj.force_bounds(self.path.t, q, qd)
        excess = np.sqrt(FORCE_PENALTY) * (np.maximum(0.0, f - hi) + np.maximum(0.0, lo - f)) / self.f_ref
        return np.concatenate((force, limit, viol, excess), axis=1) / np.sqrt(n)


def basis_matrix(knots: np.ndarray, t: np.ndarray, nu: int) -> np.ndarray:
    """The cubic B-spline basis on ``knots`` (its ``nu``-th derivative) at times ``t``: shape (N, k)."""
    k = len(knots) - 4
    eye = np.eye(k)
    return np.stack([BSpline(knots, eye[i], 3)(t, nu) for i in range(k)], axis=1)


class SplineSelfMotion:
    """``z(t)``: a clamped cubic B-spline per coordinate of the self-motion, and the objective of its coefficients."""

    def __init__(self, motion: SelfMotion, knot_spacing: float = KNOT_SPACING) -> None:
        self.m = motion
        t = motion.path.t
        t0, t1 = float(t[0]), float(t[-1])
        inner = max(1, int(np.ceil((t1 - t0) / knot_spacing)))
        knots = np.concatenate(([t0] * 3, np.linspace(t0, t1, inner + 1), [t1] * 3))
        self.knots = knots
        self.k = len(knots) - 4                              # basis functions per coordinate
        # the first three coefficients equal: z-dot = z-ddot = 0 at the start, so that the plan starts with the
        # eq-12 plan's velocity and acceleration (the plant starts where the plan does, at rest)
        self.lift = np.eye(self.k)[:, 2:].copy()
        self.lift[:2, 0] = 1.0
        self.basis = [la.matmul(basis_matrix(knots, t, nu), self.lift) for nu in range(3)]
        self.free = self.k - 2                               # free coefficients per coordinate
        self.base = motion.y12()
        self.size = 0

    def y(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(y, y-dot, y-ddot) at the samples for coefficients ``c`` (3 k,)."""
        coef = c.reshape(3, self.free).T                      # (free, 3)
        return tuple(b + la.matmul(basis, coef) for b, basis in zip(self.base, self.basis, strict=True))  # type: ignore[return-value]

    def fun(self, c: np.ndarray) -> np.ndarray:
        """The residuals at coefficients ``c``; a trial step that leaves the assemblable region gets residuals so
        large that the trust region rejects it."""
        try:
            out = self.m.residuals(*self.y(c), remember=True).ravel()
        except UnreachableError:
            return np.full(self.size, REJECTED)
        self.size = out.size
        return out

    def jac(self, c: np.ndarray) -> np.ndarray:
        """d residuals / d c: nine batched differences (one per coordinate and derivative order) times the basis."""
        parts = list(self.y(c))
        r0 = self.m.residuals(*parts)
        n, nr = r0.shape
        out = np.zeros((n, nr, 3, self.free))
        for order in range(3):
            for j in range(3):
                h = 1e-7 * max(1.0, float(np.abs(parts[order][:, j]).max()))
                shifted = [p.copy() for p in parts]
                shifted[order][:, j] += h
                d = (self.m.residuals(*shifted) - r0) / h          # (n, nr)
                out[:, :, j, :] += d[:, :, None] * self.basis[order][:, None, :]
        return out.reshape(n * nr, 3 * self.free)


def optimise(path: _Path, params: Params, objective: ForceObjective, *, max_nfev: int = 40,
             progress: Callable[[str], None] | None = None) -> tuple[SelfMotion, SplineSelfMotion, np.ndarray, dict]:
    """The force-optimal spline of the self-motion along ``path`` (see the module docstring).

    Returns ``(motion, spline, coefficients, stats)``; the coefficients are zero (the eq-12 plan) when the force
    objective is flat (``stats["flat"]``).
    """
    objective.validate()
    jac_legs = tip_jets(path.q12, np.zeros_like(path.q12), params, check=False).jac[:, :, :6]
    motion = SelfMotion(path, params, objective, blind_directions(jac_legs))
    spline = SplineSelfMotion(motion)
    c0 = np.zeros(3 * spline.free)
    f12 = motion.forces(path.q12, path.qd12, path.qdd12)
    stats: dict = {"flat": bool(np.sqrt(np.mean(f12[:, :6] ** 2)) < FLAT_FORCE), "coefficients": int(c0.size)}
    if stats["flat"]:
        return motion, spline, c0, stats
    cost0 = 0.5 * float(np.sum(spline.fun(c0) ** 2))  # also sizes the residual vector
    if objective.force_bounds is not None:  # the bounds' penalty is stiff: it takes the trust region longer
        max_nfev = BOUNDED_EVALUATIONS * max_nfev
    res = levenberg_marquardt(spline.fun, spline.jac, c0, max_nfev=max_nfev, ftol=1e-10, xtol=1e-10, gtol=1e-10)
    stats.update(cost_eq12=cost0, cost=float(res.cost), evaluations=int(res.nfev), status=int(res.status))
    if progress is not None:
        progress(f"force-optimal self-motion: cost {cost0:.4g} -> {res.cost:.4g} in {res.nfev} evaluations "
                 f"({3 * spline.free} spline coefficients)")
    best = c0 if res.cost > cost0 else res.x  # never worse than the warm start
    spline.fun(best)  # the configurations of the optimum, the warm start of what follows
    return motion, spline, best, stats


def joint_limit_margin(q: np.ndarray, params: Params) -> float:
    """The smallest distance of any joint from a limit over a trajectory, as a fraction of its range [-]."""
    span = params.upper - params.lower
    return float(np.min(np.minimum(q - params.lower, params.upper - q) / span))


def force_optimal_plan(jt, params: Params, objective: ForceObjective, *,
                       progress: Callable[[str], None] | None = None):
    """The force-optimal version of an eq-12 plan ``jt`` (a :class:`~vgt7sim.planning.planner.JointPlan`):
    the same tip path and samples, the self-motion spent on the forces (see the module docstring).

    The objective is evaluated every :data:`OBJECTIVE_SPACING`; the optimum is then written at every sample of
    ``jt``. ``stats`` gains ``redundancy``, the costs, the smallest margin to a limit and the largest joint
    velocity. When the eq-12 plan needs no force at all (gravity off and the tip held still, say) every
    self-motion is as good as another: the objective is flat, and the eq-12 plan is returned, saying so.

    Raises:
        ParameterError: a bad objective.
        UnreachableError: the optimum leaves the assemblable region (names the time).
    """
    say = progress or (lambda _m: None)
    clock = time.perf_counter()
    rate = jt.rate_hz
    n = len(jt)
    stride = max(1, int(round(OBJECTIVE_SPACING * rate)))
    idx = np.unique(np.concatenate((np.arange(0, n, stride), [n - 1])))
    coarse = _path_of(jt, idx, objective)
    motion, spline, c, stats = optimise(coarse, params, objective, progress=say)
    if stats["flat"]:
        say("the force objective is flat along this path (the eq-12 plan needs no force): keeping the eq-12 plan")
        return replace(jt, stats={**jt.stats, "redundancy": "joint-limits", "force_objective": "flat"})
    full = _path_of(jt, np.arange(n), objective)
    whole = SelfMotion(full, params, objective, motion.S)
    coef = c.reshape(3, spline.free).T
    base = whole.y12()
    ys = [b + la.matmul(la.matmul(basis_matrix(spline.knots, jt.t, nu), spline.lift), coef) for nu, b in enumerate(base)]
    shift = motion.q_guess - coarse.q12                                   # the coarse optimum, as a warm start
    whole.q_guess = jt.q + np.stack([np.interp(jt.t, coarse.t, shift[:, j]) for j in range(7)], axis=1)
    q, qd, qdd = whole.motion(*ys)
    if np.any(q < params.lower) or np.any(q > params.upper):  # the penalty's slack keeps this from happening
        k, j = np.argwhere((q < params.lower) | (q > params.upper))[0]
        raise UnreachableError(f"the force-optimal plan leaves the joint limits at t = {jt.t[k]:.4f} s (joint {j}: "
                               f"{q[k, j]:.6g}); give a larger margin")
    f12, f = whole.forces(jt.q, jt.qd, jt.qdd), whole.forces(q, qd, qdd)
    at_limit = (q <= params.lower) | (q >= params.upper)
    wall = time.perf_counter() - clock
    stats.update(redundancy="forces", force_plan_s=wall, selection=motion.S.tolist(),
                 rms_force_eq12_N=float(np.sqrt(np.mean(f12[:, :6] ** 2))), rms_force_N=float(np.sqrt(np.mean(f[:, :6] ** 2))),
                 max_force_eq12_N=float(np.abs(f12[:, :6]).max()), max_force_N=float(np.abs(f[:, :6]).max()),
                 margin=joint_limit_margin(q, params), margin_eq12=joint_limit_margin(jt.q, params),
                 max_joint_velocity=float(np.abs(qd[:, :6]).max()),
                 max_joint_velocity_eq12=float(np.abs(jt.qd[:, :6]).max()))
    say(f"force-optimal plan in {wall:.1f} s: model RMS leg force {stats['rms_force_eq12_N']:.1f} -> "
        f"{stats['rms_force_N']:.1f} N, largest {stats['max_force_eq12_N']:.1f} -> {stats['max_force_N']:.1f} N, "
        f"smallest margin to a limit {stats['margin']:.3f} of the range")
    return replace(jt, q=q, qd=qd, qdd=qdd, multipliers=np.zeros_like(jt.multipliers), at_limit=at_limit,
                   stats={**jt.stats, **stats})


def _path_of(jt, idx: np.ndarray, objective: ForceObjective) -> _Path:
    t = jt.t[idx]
    f = np.zeros((len(idx), 3)) if objective.expected_force is None else np.asarray(
        objective.expected_force(t, jt.rd[idx]), dtype=float)
    if f.shape != (len(idx), 3) or not np.all(np.isfinite(f)):
        raise ParameterError(f"expected_force must return finite forces of shape ({len(idx)}, 3) [N], got {f.shape}")
    return _Path(t=t, r=jt.r[idx], rd=jt.rd[idx], rdd=jt.rdd[idx], q12=jt.q[idx], qd12=jt.qd[idx], qdd12=jt.qdd[idx],
                 f_exp=f)
