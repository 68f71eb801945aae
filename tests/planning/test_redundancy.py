"""Force-optimal redundancy resolution: the tip path still exact, the rates its derivatives, the cost never above
eq 12's and locally optimal, the margin kept, and a flat objective recognised as flat."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import Params, UnknownNameError
from vgt7sim.errors import ParameterError
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.planning.paths import TimeWindow, Waypoints, WithAxis
from vgt7sim.planning.planner import plan
from vgt7sim.planning.redundancy import ForceObjective, SelfMotion, SplineSelfMotion, _path_of, joint_limit_margin, optimise
from vgt7sim.tasks.cases import case_study
from vgt7sim.tasks.forces import expected_cutting_force

#: The first second of Case 2's path: short enough to optimise to convergence in a test.
SHORT = TimeWindow(case_study(2).path, 1.0)


@pytest.fixture(scope="module")
def plans(params: Params):
    objective = ForceObjective(expected_force=expected_cutting_force(case_study(2).forces))
    return plan(SHORT, params), plan(SHORT, params, redundancy="forces", objective=objective), objective


def test_the_tip_path_holds_and_the_rates_are_its_derivatives(plans, params: Params) -> None:
    _, jt, _ = plans
    jets = tip_jets(jt.q, jt.qd, params, check=False)
    assert np.abs(jets.pos - jt.r).max() <= 1e-9
    assert np.abs(jets.vel - jt.rd).max() <= 1e-9
    acc = np.einsum("nij,nj->ni", jets.jac, jt.qdd) + jets.bias
    assert np.abs(acc - jt.rdd).max() <= 1e-6
    dt = 1.0 / jt.rate_hz
    np.testing.assert_allclose((jt.q[2:] - jt.q[:-2]) / (2 * dt), jt.qd[1:-1], atol=1e-6)
    np.testing.assert_allclose((jt.qd[2:] - jt.qd[:-2]) / (2 * dt), jt.qdd[1:-1], atol=3e-3)  # z''' jumps at knots


def test_the_forces_fall_and_the_plan_stays_in_its_margin(plans, params: Params) -> None:
    jt12, jt, objective = plans
    st = jt.stats
    assert st["redundancy"] == "forces" and st["cost"] <= st["cost_eq12"]
    assert st["rms_force_N"] < 0.95 * st["rms_force_eq12_N"]       # a real reduction, not noise
    assert joint_limit_margin(jt.q, params) >= objective.margin  # the soft penalty starts inside the margin
    assert st["max_joint_velocity"] < 10 * st["max_joint_velocity_eq12"]
    np.testing.assert_allclose(jt.qd[0], jt12.qd[0], atol=1e-12)      # it starts as eq 12 does (the plant at rest)


def test_the_optimum_is_local_random_self_motions_never_lower_it(params: Params) -> None:
    """Converged on a short path, a random feasible perturbation of the spline (the self-motion, the tip held)
    never lowers the objective."""
    jt12 = plan(TimeWindow(case_study(2).path, 0.6), params)
    objective = ForceObjective(expected_force=expected_cutting_force(case_study(2).forces))
    idx = np.arange(0, len(jt12), 20)
    path = _path_of(jt12, idx, objective)
    _, spline, c, stats = optimise(path, params, objective, max_nfev=300)
    assert stats["status"] > 0, "the optimiser did not converge"
    best = float(np.sum(spline.fun(c) ** 2))
    rng = np.random.default_rng(5)
    for scale in (1e-4, 1e-3, 1e-2):
        for _ in range(8):
            d = rng.normal(size=c.shape)
            trial = float(np.sum(spline.fun(c + scale * d / np.linalg.norm(d)) ** 2))
            assert trial >= best * (1 - 1e-9)
    assert best < float(np.sum(spline.fun(np.zeros_like(c)) ** 2))


def test_a_flat_objective_returns_the_joint_limit_plan(params: Params) -> None:
    """Gravity off and the tip held still: every configuration needs F = 0, so the planner says so and keeps eq 12."""
    weightless = params.replace(gravity=0.0)
    hold = Waypoints(points=((0.0, 0.0, 0.60), (0.0, 0.0, 0.60)), durations=(0.3,))
    said: list[str] = []
    jt12 = plan(hold, weightless)
    jt = plan(hold, weightless, redundancy="forces", progress=said.append)
    assert jt.stats["force_objective"] == "flat" and jt.stats["redundancy"] == "joint-limits"
    assert np.array_equal(jt.q, jt12.q) and np.array_equal(jt.qd, jt12.qd)
    assert any("flat" in s for s in said)


def test_bad_redundancy_input_is_named(params: Params) -> None:
    with pytest.raises(UnknownNameError, match="unknown redundancy 'torque'; valid: joint-limits, forces"):
        plan(SHORT, params, redundancy="torque")
    with pytest.raises(ParameterError, match="force weights must be 7 finite numbers >= 0"):
        plan(SHORT, params, redundancy="forces", objective=ForceObjective(weights=(1.0,) * 6 + (-1.0,)))
    with pytest.raises(ParameterError, match="margin must be a fraction"):
        plan(SHORT, params, redundancy="forces", objective=ForceObjective(margin=0.7))
    with pytest.raises(ParameterError, match="plans the tip alone"):
        plan(WithAxis(SHORT, (0.0, 0.0, 1.0)), params, redundancy="forces")


def test_the_self_motion_solves_the_tip_and_the_selection_exactly(params: Params) -> None:
    jt12 = plan(SHORT, params)
    objective = ForceObjective()
    path = _path_of(jt12, np.arange(0, len(jt12), 50), objective)
    motion = SelfMotion(path, params, objective, np.linalg.qr(np.random.default_rng(1).normal(size=(6, 3)))[0].T)
    y, yd, ydd = motion.y12()
    q, qd, _ = motion.motion(y + 1e-3, yd, ydd)
    np.testing.assert_allclose(q[:, :6] @ motion.S.T, y + 1e-3, atol=1e-12)
    assert np.abs(tip_jets(q, qd, params, check=False).pos - path.r).max() <= 1e-12
    spline = SplineSelfMotion(motion)
    np.testing.assert_allclose(spline.y(np.zeros(3 * spline.free))[0], y, atol=0)


def test_the_expected_cutting_force_opposes_the_planned_velocity() -> None:
    forces = case_study(2).forces
    rd = np.array([[0.01, 0.0, 0.0], [0.0, -0.02, 0.01], [0.0, 0.0, 0.0], [1e-5, 0.0, 0.0]])
    f = expected_cutting_force(forces)(np.zeros(4), rd)
    speed = np.linalg.norm(rd, axis=1)
    np.testing.assert_allclose(np.einsum("ij,ij->i", f, rd)[:2], -forces.f0 * speed[:2], rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(f[:2], axis=1), forces.f0, rtol=1e-12)
    assert np.all(f[2:] == 0.0)  # at rest, and below v_min: no cutting force expected
