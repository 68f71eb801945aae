"""Inverse kinematics (eq 12) and the planned joint trajectories of both case studies."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from vgt7sim import Params, UnreachableError
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.planning.ik import ik_solve
from vgt7sim.planning.kkt import joint_limit_cost
from vgt7sim.planning.paths import FunctionPath, Waypoints
from vgt7sim.planning.planner import JointPlan, optimal_rates, plan
from vgt7sim.tasks.cases import case_study


@pytest.fixture(scope="module", params=[1, 2])
def planned(request) -> tuple[int, JointPlan]:
    return request.param, plan(case_study(request.param).path, Params.nominal())


def test_planned_path_is_exact(planned, params: Params) -> None:
    case, jt = planned
    assert len(jt) == {1: 6284, 2: 4001}[case]
    jets = tip_jets(jt.q, jt.qd, params)
    assert np.linalg.norm(jets.pos - jt.r, axis=1).max() <= 1e-9
    assert np.linalg.norm(np.einsum("nij,nj->ni", jets.jac, jt.qd) - jt.rd, axis=1).max() <= 1e-7
    acc = np.einsum("nij,nj->ni", jets.jac, jt.qdd) + jets.bias
    assert np.linalg.norm(acc - jt.rdd, axis=1).max() <= 1e-5
    assert np.all(jt.q >= params.lower) and np.all(jt.q <= params.upper)
    assert jt.limit_events == []  # the spec's paths stay clear of the limits


def test_planned_rates_are_the_derivatives_of_the_optimal_path(planned) -> None:
    """q-dot and q-ddot from the KKT sensitivities equal the time derivatives of the optimal q(t)."""
    case, jt = planned
    dt = 1.0 / jt.rate_hz
    qd_fd = (jt.q[2:] - jt.q[:-2]) / (2 * dt)
    qdd_fd = (jt.qd[2:] - jt.qd[:-2]) / (2 * dt)
    smooth = np.ones(len(jt) - 2, bool)
    if case == 2:  # r-ddot jumps at the corner t = 2 s
        smooth &= np.abs(jt.t[1:-1] - 2.0) > 2.5 * dt
    # central differences carry an O(dt^2) truncation error, here ~1e-6 of the scale
    assert np.abs(qd_fd - jt.qd[1:-1])[smooth].max() <= 5e-6 * np.abs(jt.qd).max()
    assert np.abs(qdd_fd - jt.qdd[1:-1])[smooth].max() <= 5e-5 * np.abs(jt.qdd).max()


def test_bias_gradient_difference_is_converged(planned, params: Params) -> None:
    """The one numerical derivative: its O(h^2) error, estimated against step 2h, is ~1e-9 m/s^2."""
    _, jt = planned
    idx = np.arange(0, len(jt), 400)
    import vgt7sim.planning.planner as pl

    a = optimal_rates(jt.q[idx], jt.multipliers[idx], jt.at_limit[idx], jt.rd[idx], jt.rdd[idx], params)[1]
    old = pl.BIAS_GRADIENT_STEP
    try:
        pl.BIAS_GRADIENT_STEP = 2 * old
        b = optimal_rates(jt.q[idx], jt.multipliers[idx], jt.at_limit[idx], jt.rd[idx], jt.rdd[idx], params)[1]
    finally:
        pl.BIAS_GRADIENT_STEP = old
    richardson_error = np.abs(a - b).max() / 3.0
    assert richardson_error <= 1e-8


def _kkt_residual(q: np.ndarray, r: np.ndarray, params: Params) -> float:
    jets = tip_jets(q, np.zeros(7), params)
    _, grad, _ = joint_limit_cost(q, params)
    lam = np.linalg.lstsq(jets.jac.T, -grad, rcond=None)[0]
    return float(np.linalg.norm(grad + jets.jac.T @ lam) + np.linalg.norm(jets.pos - r))


def _project(q: np.ndarray, r: np.ndarray, params: Params) -> np.ndarray | None:
    """Minimum-norm Gauss-Newton projection of q onto {P(q) = r}; None if it fails."""
    for _ in range(50):
        jets = tip_jets(q, np.zeros(7), params, check=False, strict=False)
        if not np.all(np.isfinite(jets.pos)):
            return None
        c = jets.pos - r
        if np.linalg.norm(c) < 1e-13:
            return q
        q = q - np.linalg.pinv(jets.jac) @ c
    return None


def test_solutions_are_optimal(planned, params: Params, rng: np.random.Generator) -> None:
    _, jt = planned
    for i in np.linspace(0, len(jt) - 1, 20).astype(int):
        q, r = jt.q[i], jt.r[i]
        assert _kkt_residual(q, r, params) <= 1e-8
        phi = joint_limit_cost(q, params)[0]
        found = 0
        for _ in range(40):
            x = _project(rng.uniform(params.lower, params.upper), r, params)
            if x is None or np.any(x < params.lower) or np.any(x > params.upper):
                continue
            found += 1
            assert joint_limit_cost(x, params)[0] >= phi - 1e-14
        assert found >= 5


def test_agrees_with_a_reference_slsqp_solve(planned, params: Params) -> None:
    _, jt = planned
    for i in np.linspace(0, len(jt) - 1, 20).astype(int):
        r = jt.r[i]
        res = minimize(lambda x: joint_limit_cost(x, params)[0], params.q_home, method="SLSQP",
                       bounds=list(zip(params.lower, params.upper, strict=True)),
                       constraints=[{"type": "eq", "fun": lambda x: tip_jets(x, np.zeros(7), params, check=False).pos - r}],
                       options={"ftol": 1e-15, "maxiter": 500, "eps": 1e-8})
        assert res.success, res.message
        assert np.abs(res.x - jt.q[i]).max() <= 1e-7


def test_solve_ik_from_home_matches_the_plan(planned, params: Params) -> None:
    _, jt = planned
    for i in (0, len(jt) // 3, len(jt) - 1):
        np.testing.assert_allclose(ik_solve(jt.r[i], params).q, jt.q[i], atol=1e-11)


def test_unreachable_point_names_time_point_and_reason(params: Params) -> None:
    with pytest.raises(UnreachableError, match=r"\(0, 0, 0\.8\) m cannot be reached.*s1 at its upper limit"):
        ik_solve(np.array([0.0, 0.0, 0.8]), params)
    path = Waypoints(points=((0.0, 0.0, 0.60), (0.0, 0.0, 0.76)), durations=(1.0,))
    with pytest.raises(UnreachableError, match=r"at t = 0\.\d+ s: tip position r = .* cannot be reached"):
        plan(path, params, rate_hz=200)


def test_a_solution_on_a_limit_is_valid_and_flagged(params: Params) -> None:
    sol = ik_solve(np.array([0.2, 0.0, 0.6]), params)
    assert sol.limited_joints == ("v2",) and sol.q[4] == params.upper[4]
    assert sol.tip_error < 1e-12 and sol.kkt_residual < 1e-10
    # The multiplier of the active bound has the right sign: Phi would drop by leaving the limit.
    jets = tip_jets(sol.q, np.zeros(7), params)
    _, grad, _ = joint_limit_cost(sol.q, params)
    mu_up = -(grad + jets.jac.T @ sol.multipliers)[4]
    assert mu_up > 0
    path = Waypoints(points=((0.16, 0.0, 0.60), (0.2, 0.0, 0.60)), durations=(1.0,))
    jt = plan(path, params, rate_hz=500)
    events = jt.limit_events
    assert [e.joint for e in events] == ["v2"]
    assert 0.0 < events[0].t_start < 1.0 and events[0].t_end == pytest.approx(1.0)
    jets = tip_jets(jt.q, jt.qd, params)
    assert np.linalg.norm(jets.pos - jt.r, axis=1).max() <= 1e-9
    assert np.linalg.norm(np.einsum("nij,nj->ni", jets.jac, jt.qd) - jt.rd, axis=1).max() <= 1e-7


def test_user_trajectory_and_npz_round_trip(params: Params, tmp_path) -> None:
    w = 2.0
    traj = FunctionPath(
        r=lambda t: np.stack([0.02 * np.sin(w * t), 0 * t, 0.6 + 0 * t], -1),
        rd=lambda t: np.stack([0.02 * w * np.cos(w * t), 0 * t, 0 * t], -1),
        rdd=lambda t: np.stack([-0.02 * w * w * np.sin(w * t), 0 * t, 0 * t], -1),
        t_span=(0.0, 1.0),
    )
    jt = plan(traj, params, rate_hz=250)
    assert len(jt) == 251
    path = jt.save(tmp_path / "plan.npz")
    back = JointPlan.load(path)
    for name in ("t", "q", "qd", "qdd", "r", "multipliers", "at_limit"):
        np.testing.assert_array_equal(getattr(back, name), getattr(jt, name))
