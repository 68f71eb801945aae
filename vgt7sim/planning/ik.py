"""Position-level inverse kinematics with joint-limit avoidance (paper eq 12).

For a tip position r, solve

    minimise   Phi(q) = 1/n sum_i ((q_i - q_i*) / (q_iM - q_im))^2
    subject to P(q) = r   and   q_m <= q <= q_M,

with q_i* the mid-range values (n = 7). The paper used MATLAB's fmincon; here an exact
active-set Newton method on the KKT conditions, with the analytic tip Jacobian and the exact
tip Hessian (:func:`vgt7sim.model.kinematics.tip_hessian`), converges quadratically to machine
precision. Never imports MuJoCo.

KKT conditions: ``grad Phi + J^T lam + mu_up - mu_lo = 0``, ``P(q) = r``, ``mu >= 0`` on the
active bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares, minimize

import vgt7sim.libm as libm
import vgt7sim.linalg as la
from vgt7sim.errors import ParameterError, UnreachableError, check_finite_array
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.params import ACTUATED_NAMES, Params
from vgt7sim.planning.kkt import KKT_TOL, TIP_TOL, joint_limit_cost, kkt_matrix, least_squares_multipliers, stationarity
from vgt7sim.planning.tool_axis import axis_angles, axis_from_tilt, task_hessian, task_jets, tilt_azimuth, tool_axis


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`ik_solve`.

    Attributes:
        q: optimal actuated coordinates (7,) [m, rad].
        multipliers: Lagrange multipliers of the task constraints (3,) (tip) or (5,) (tip and axis).
        phi: joint-limit cost at q (eq 12) [-].
        at_limit: (7,) bool, joints sitting on a limit (valid, but flagged).
        iterations: Newton iterations used.
        tip_error: |P(q) - r| [m].
        kkt_residual: norm of the stationarity residual on the free joints.
        axis_error: angle between the tool axis at q and the one asked [rad] (0 without an axis task).
    """

    q: np.ndarray
    multipliers: np.ndarray
    phi: float
    at_limit: np.ndarray
    iterations: int
    tip_error: float
    kkt_residual: float
    axis_error: float = 0.0

    @property
    def limited_joints(self) -> tuple[str, ...]:
        """Names of the joints on a limit."""
        return tuple(n for n, a in zip(ACTUATED_NAMES, self.at_limit, strict=True) if a)


def _merit(q: np.ndarray, r: np.ndarray, params: Params, rho: float) -> float:
    value = task_jets(q, np.zeros(7), params, with_axis=len(r) == 5, strict=False).value
    if not np.all(np.isfinite(value)):
        return np.inf
    return float(joint_limit_cost(q, params)[0] + rho * np.abs(value - r).sum())



#: Largest tip displacement of one continuation stage of a far start [m].
CONTINUATION_STEP = 5e-3
#: Length that turns an angle residual into one comparable with the tip's in the least-squares fallback [m/rad].
ANGLE_SCALE = 0.1
#: Largest constraint residual of a configuration called feasible [m, rad].
FEASIBLE_TOL = 1e-9


def max_reach(params: Params) -> float:
    """A bound on the tip's distance from the origin of {0} [m]: the base half-width, both modules' longest legs and
    platforms, and the tool, end to end (every reachable tip lies within it)."""
    legs = float(np.max(params.upper[:6]))
    return float(params.module1.b + params.module2.b + 2 * legs + params.module1.d + params.module2.d + params.h1)


def ik_solve(r, params: Params, *, axis=None, q0=None, active=None, max_iter: int = 60,
             rng: np.random.Generator | None = None) -> IKSolution:
    """Solve the inverse kinematics of one tip position (and optionally the tool axis), with full diagnostics.

    Far from the start (more than 5 mm), the target is approached by continuation: a
    sequence of intermediate targets on the straight line, each solved exactly and used as
    the next warm start. Newton failures fall back to SLSQP from the closest configuration.

    Args:
        r: tip position in {0} (3,) [m].
        params: parameter set.
        axis: the unit vector in {0} the tool axis (u3 of {3}) must hold (3,), or None for the tip alone
            (:mod:`vgt7sim.planning.tool_axis`).
        q0: starting configuration (7,) [m, rad]; ``home`` if None. Must be assemblable.
        active: joints to start as held at their limits (7,) bool (warm start of the active set).
        max_iter: Newton iterations per stage.
        rng: random source of the fallback's multistart (used only when Newton fails); a generator seeded
            with 0 if None, so that a solve is deterministic.

    Raises:
        UnreachableError: r cannot be reached within the joint limits (the message says how far
            the closest reachable point is and which limits or triangles stop it), or the axis cannot be held
            there (the message gives the tilt asked and the largest tilt reachable along its azimuth).
    """
    if not isinstance(params, Params):
        raise ParameterError(f"ik_solve() needs the Params of the kinematics (e.g. Params.nominal()), got {params!r}")
    r = check_finite_array("r", r, (3,))
    reach, scale = max_reach(params), float(np.max(np.abs(r)))
    if scale > reach:  # far beyond the workspace: say so at once (continuation would crawl there)
        dist = scale * float(la.norm(r / scale))  # without overflow for huge coordinates
        raise UnreachableError(f"tip position r = ({', '.join(f'{x:.6g}' for x in r)}) m is {dist:.4g} m from the "
                               f"base, beyond any reach of the manipulator (at most {reach:.3g} m)")
    target = r if axis is None else np.concatenate((r, axis_angles(check_finite_array("axis", axis, (3,)))))
    with_axis = axis is not None
    lo, hi = params.lower, params.upper
    q = params.q_home.copy() if q0 is None else np.clip(check_finite_array("q0", q0, (7,)), lo, hi)
    act = np.zeros(7, bool) if active is None else np.asarray(active, bool).copy()
    if with_axis:  # psi3 moves neither the tip nor the axis: eq 12 puts it mid-range
        q[6], act[6] = 0.5 * (lo[6] + hi[6]), False
    sol, q, act = _continuation(target, params, q, act, max_iter)
    if sol is not None:
        return sol
    x = _fallback(target, params, q, np.random.default_rng(0) if rng is None else rng)
    act = (x <= lo + 1e-10) | (x >= hi - 1e-10)
    sol = _newton(target, params, x, act, max_iter)
    if sol is None:
        raise UnreachableError(_unreachable_message(target, x, None, params))
    return sol


def _continuation(target: np.ndarray, params: Params, q: np.ndarray, act: np.ndarray,
                  max_iter: int) -> tuple[IKSolution | None, np.ndarray, np.ndarray]:
    """Newton on a sequence of targets on the straight line from q's to ``target``, each stage warm-starting the
    next; returns the solution (None if the last stage fails) and the last configuration and active set reached."""
    lo, hi = params.lower, params.upper
    start = task_jets(q, np.zeros(7), params, with_axis=len(target) == 5, strict=False).value
    if np.all(np.isfinite(start)):
        dist = float(la.norm(target[:3] - start[:3]) + ANGLE_SCALE * la.norm(target[3:] - start[3:]))
        stages = int(np.ceil(dist / CONTINUATION_STEP))
        for k in range(1, stages):
            sol = _newton(start + (target - start) * k / stages, params, q, act, max_iter)
            if sol is None:
                break
            q, act = sol.q, sol.at_limit & ((sol.q <= lo) | (sol.q >= hi))
    return _newton(target, params, q, act, max_iter), q, act


def _newton(r: np.ndarray, params: Params, q: np.ndarray, act: np.ndarray, max_iter: int) -> IKSolution | None:
    """Active-set Newton iterations on the KKT conditions (target ``r``: (3,) tip or (5,) tip and platform
    angles); None when they do not converge."""
    lo, hi = params.lower, params.upper
    with_axis = len(r) == 5
    q = q.copy()
    act = act.copy()
    q = np.where(act & (np.abs(q - hi) < np.abs(q - lo)), hi, np.where(act, lo, q))
    _, _, w_diag = joint_limit_cost(q, params)
    lam = None
    it = 0
    for it in range(1, max_iter + 1):
        jets = task_jets(q, np.zeros(7), params, with_axis=with_axis, strict=False)
        if not np.all(np.isfinite(jets.jac)):
            break
        _, grad, _ = joint_limit_cost(q, params)
        c = jets.value - r
        free = ~act
        if lam is None:
            lam = least_squares_multipliers(jets.jac, grad, free)
        stat = stationarity(grad, jets.jac, lam) * free
        if la.norm(c) < TIP_TOL and la.norm(stat) < KKT_TOL:
            # Release any active bound whose multiplier has the wrong sign.
            mu = -stationarity(grad, jets.jac, lam)  # mu_up - mu_lo on active joints
            wrong = act & (((q >= hi) & (mu < -KKT_TOL)) | ((q <= lo) & (mu > KKT_TOL)))
            if not np.any(wrong):
                return _solution(q, lam, act, it, r, params)
            act &= ~wrong
            continue
        hess = task_hessian(q, params, with_axis=with_axis, strict=False)
        k = kkt_matrix(w_diag, hess, lam, jets.jac, act)
        rhs = np.concatenate((-grad * free, -c))
        try:
            sol = la.solve(k, rhs)
        except np.linalg.LinAlgError:
            break
        dq, lam_new = sol[:7] * free, sol[7:]
        # Bound handling: shorten the step at the first limit and freeze that joint.
        alpha, block = la.step_to_bounds(q, dq, lo, hi, np.flatnonzero(free))
        # Close to the solution take the full Newton step; further away, backtrack on an
        # exact-penalty merit function (keeps far starts safe).
        step = alpha
        if la.norm(c) > 1e-5:
            rho = 2.0 * max(1.0, float(np.abs(lam_new).max()))
            m0 = _merit(q, r, params, rho)
            while step > 1e-8:
                q_try = np.clip(q + step * dq, lo, hi)
                if _merit(q_try, r, params, rho) <= m0 - 1e-4 * step * rho * np.abs(c).sum():
                    break
                step *= 0.5
            else:
                break
        q = np.clip(q + step * dq, lo, hi)
        lam = lam + step * (lam_new - lam)
        if block >= 0 and step == alpha and alpha < 1.0:
            act[block] = True
            q[block] = hi[block] if dq[block] > 0 else lo[block]
    return None


def _solution(q: np.ndarray, lam: np.ndarray, act: np.ndarray, it: int, r: np.ndarray, params: Params) -> IKSolution:
    with_axis = len(r) == 5
    jets = task_jets(q, np.zeros(7), params, with_axis=with_axis)
    phi, grad, _ = joint_limit_cost(q, params)
    stat = stationarity(grad, jets.jac, lam) * ~act
    at_limit = act | (q <= params.lower) | (q >= params.upper)
    axis_error = 0.0
    if with_axis:
        a, b = tool_axis(jets.value[3:]), tool_axis(r[3:])
        axis_error = libm.arctan2(la.norm(np.cross(a, b)), la.dot(a, b))
    return IKSolution(q=q.copy(), multipliers=np.asarray(lam).copy(), phi=float(phi), at_limit=at_limit,
                      iterations=it, tip_error=float(la.norm(jets.value[:3] - r[:3])),
                      kkt_residual=float(la.norm(stat)), axis_error=axis_error)


def _fallback(r: np.ndarray, params: Params, q_start: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A starting point for Newton when it cannot make progress: SLSQP with analytic gradients
    from the configuration closest to the target ``r`` ((3,) tip or (5,) tip and platform angles).

    Raises:
        UnreachableError: when no configuration within the limits reaches r.
    """
    with_axis = len(r) == 5
    q_feas, gap = _closest_configuration(r, params, q_start, rng)
    if not gap < FEASIBLE_TOL:
        raise UnreachableError(_unreachable_message(r, q_feas, None, params))

    def fun(x):
        phi, grad, _ = joint_limit_cost(x, params)
        return phi, grad

    def cons(x):
        return task_jets(x, np.zeros(7), params, with_axis=with_axis, strict=False).value - r

    def cons_jac(x):
        return task_jets(x, np.zeros(7), params, with_axis=with_axis, strict=False).jac

    res = minimize(fun, q_feas, jac=True, method="SLSQP", bounds=list(zip(params.lower, params.upper, strict=True)),
                   constraints=[{"type": "eq", "fun": cons, "jac": cons_jac}], options={"ftol": 1e-15, "maxiter": 500})
    return np.clip(res.x, params.lower, params.upper)


def _triangle_margins(q: np.ndarray, params: Params) -> dict[str, float]:
    """Distance [m] of each module triangle from degenerating (positive: it exists)."""
    out = {}
    for m, mod in ((1, params.module1), (2, params.module2)):
        s, v, p = q[3 * (m - 1): 3 * m]
        for label, (x, y, z) in ((f"(2b, v{m}, p{m})", (2 * mod.b, v, p)), (f"(s{m}, 2d, p{m})", (s, 2 * mod.d, p))):
            out[label] = min(x + y - z, x + z - y, y + z - x)
    return out


def _closest_configuration(r: np.ndarray, params: Params, q_start: np.ndarray, rng: np.random.Generator,
                           *, starts: int = 6) -> tuple[np.ndarray, float]:
    """The configuration within the limits closest to the target ``r`` (tip, and platform angles if (5,)), from
    a few starts, with its largest residual [m, rad]."""
    with_axis = len(r) == 5
    lo, hi = params.lower[:6], params.upper[:6]
    x_starts = [np.clip(q_start[:6], lo, hi), params.q_home[:6]] + [rng.uniform(lo, hi) for _ in range(starts)]
    scale = np.array([1.0, 1.0, 1.0, ANGLE_SCALE, ANGLE_SCALE])[: len(r)]
    best, best_cost = None, np.inf

    def resid(x):
        out = (task_jets(np.append(x, 0.0), np.zeros(7), params, with_axis=with_axis, strict=False).value - r) * scale
        return np.where(np.isfinite(out), out, 1.0)

    def jac(x):
        j = task_jets(np.append(x, 0.0), np.zeros(7), params, with_axis=with_axis, strict=False).jac[:, :6]
        return np.where(np.isfinite(j), j, 0.0) * scale[:, None]

    for x0 in x_starts:
        if not np.all(np.isfinite(tip_jets(np.append(x0, 0.0), np.zeros(7), params, check=False, strict=False).pos)):
            continue
        res = least_squares(resid, x0, jac=jac, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200)
        if res.cost < best_cost:
            best, best_cost = res.x, res.cost
        if best_cost < 1e-22:
            break
    if best is None:
        best = params.q_home[:6]
    q = np.append(best, 0.0)
    value = task_jets(q, np.zeros(7), params, with_axis=with_axis, strict=False).value
    gap = float(np.max(np.abs(value - r))) if np.all(np.isfinite(value)) else np.inf
    return q, gap


def reachable_tilt(r, azimuth: float, params: Params, *, upper: float = np.radians(60.0),
                   step: float = np.radians(1.0), tol: float = np.radians(0.01)) -> float:
    """The largest tilt [rad] (up to ``upper``) of a tool axis leaning towards ``azimuth`` [rad] that can be held
    with the tip at ``r`` (3,) [m] within the joint limits; 0 when not even the vertical axis can.

    Continuation in the tilt: from the vertical axis, tilted by ``step`` at a time, each exact solve (the
    active-set Newton of eq 12 with the axis held) warm-starting the next, then bisection to ``tol`` between the
    last tilt held and the first that fails.

    Raises:
        UnreachableError: r itself cannot be reached.
    """
    r = check_finite_array("r", r, (3,))
    plain = ik_solve(r, params)
    q, act = plain.q.copy(), plain.at_limit & ((plain.q <= params.lower) | (plain.q >= params.upper))
    q[6], act[6] = 0.5 * (params.lower[6] + params.upper[6]), False

    def target(tilt: float) -> np.ndarray:
        return np.concatenate((r, axis_angles(axis_from_tilt(tilt, azimuth))))

    sol, _, _ = _continuation(target(0.0), params, q, act, 60)
    if sol is None:
        return 0.0
    good, bad = 0.0, None
    while good < upper:
        tilt = min(upper, good + step)
        nxt = _newton(target(tilt), params, sol.q, sol.at_limit & ((sol.q <= params.lower) | (sol.q >= params.upper)),
                      60)
        if nxt is None:
            bad = tilt
            break
        good, sol = tilt, nxt
    while bad is not None and bad - good > tol:
        mid = 0.5 * (good + bad)
        nxt = _newton(target(mid), params, sol.q, sol.at_limit & ((sol.q <= params.lower) | (sol.q >= params.upper)),
                      60)
        if nxt is None:
            bad = mid
        else:
            good, sol = mid, nxt
    return good


def _unreachable_message(r: np.ndarray, q: np.ndarray, gap: float | None, params: Params) -> str:
    if len(r) == 5:
        return _axis_message(r, params)
    if gap is None:
        gap = la.norm(tip_jets(q, np.zeros(7), params, check=False, strict=False).pos - r)
    reasons = []
    for name, x, lo, hi in zip(ACTUATED_NAMES[:6], q[:6], params.lower[:6], params.upper[:6], strict=True):
        if x <= lo + 1e-9:
            reasons.append(f"{name} at its lower limit {lo:g} m")
        elif x >= hi - 1e-9:
            reasons.append(f"{name} at its upper limit {hi:g} m")
    for tri, margin in _triangle_margins(q, params).items():
        if margin < 1e-6:
            reasons.append(f"the triangle {tri} degenerate")
    why = "; ".join(reasons) if reasons else "no configuration reaches it"
    where = (f"the closest reachable point is {gap * 1e3:.4g} mm away" if np.isfinite(gap) and gap > 1e-9
             else "it is reached only where a module degenerates")
    return (f"tip position r = ({r[0]:.6g}, {r[1]:.6g}, {r[2]:.6g}) m cannot be reached within the joint "
            f"limits: {where}, with {why}")


def _axis_message(target: np.ndarray, params: Params) -> str:
    """Why a tool axis cannot be held at a point: the tilt asked and the largest tilt reachable along its azimuth."""
    r, axis = target[:3], tool_axis(target[3:])
    tilt, azimuth = (float(x) for x in tilt_azimuth(axis))
    where = f"r = ({r[0]:.6g}, {r[1]:.6g}, {r[2]:.6g}) m"
    best = reachable_tilt(r, azimuth, params)
    if best <= 0.0:
        try:
            plain = ik_solve(r, params)
        except UnreachableError as exc:
            return str(exc)
        t0, a0 = (np.degrees(float(x)) for x in tilt_azimuth(tool_axis(_angles(plain.q, params))))
        return (f"the tool axis ({axis[0]:.6g}, {axis[1]:.6g}, {axis[2]:.6g}) (tilt {np.degrees(tilt):.3f} deg towards "
                f"azimuth {np.degrees(azimuth):.1f} deg) cannot be held at {where}: no axis leaning towards that "
                f"azimuth can be held there; eq 12 alone reaches it with the axis tilted {t0:.3f} deg towards "
                f"azimuth {a0:.1f} deg")
    return (f"the tool axis ({axis[0]:.6g}, {axis[1]:.6g}, {axis[2]:.6g}) cannot be held at {where}: a tilt of "
            f"{np.degrees(tilt):.3f} deg towards azimuth {np.degrees(azimuth):.1f} deg was asked, and at most "
            f"{np.degrees(best):.3f} deg along that azimuth is reachable there within the joint limits")


def _angles(q: np.ndarray, params: Params) -> np.ndarray:
    """The platform angles (theta1, theta2) [rad] at q (2,)."""
    return task_jets(q, np.zeros(7), params, with_axis=True, strict=False).value[3:]
