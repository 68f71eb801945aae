"""The time scaling against its known optimum (one joint under a force limit: bang-bang), against toppra on a robot
path with our model's inverse dynamics, and a path file whose timing is fitted to its drives: feasible at the
stated slack, and not when any faster."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vgt7sim import RunSpec
from vgt7sim.errors import ParameterError
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.params import Params
from vgt7sim.planning.feasibility import DriveLimits
from vgt7sim.planning.time_scaling import path_time_scaling, time_optimal
from vgt7sim.sim.feasibility import TIMING_RESERVE, check_plan
from vgt7sim.sim.run import plan_run


@pytest.mark.parametrize("n", [50, 400])
def test_one_joint_under_a_force_limit_moves_bang_bang_in_the_known_least_time(n: int) -> None:
    m, length, f_max = 1.5, 0.1, 2.0  # rest to rest: accelerate at F/m for half the way, brake for the other
    s = np.linspace(0.0, 1.0, n + 1)
    ones = np.ones((n + 1, 1))
    r = time_optimal(s, m * length * ones, 0 * ones, 0 * ones, -f_max * ones, f_max * ones)
    assert r.duration == pytest.approx(2.0 * math.sqrt(length * m / f_max), rel=1e-7)
    force = m * length * r.u
    assert np.abs(force).max() <= f_max * (1 + 1e-9)
    half = n // 2
    np.testing.assert_allclose(force[:half], f_max, rtol=1e-6)
    np.testing.assert_allclose(force[half:], -f_max, rtol=1e-6)


def test_a_load_no_force_holds_is_named() -> None:
    s = np.linspace(0.0, 1.0, 11)
    ones = np.ones((11, 1))
    # a 3 N load on a 2 N drive: only a joint already moving could coast through; from rest it cannot start
    with pytest.raises(ParameterError, match="start speed s-dot\\^2 = 0 is not controllable"):
        time_optimal(s, ones, 0 * ones, 3.0 * ones, -2.0 * ones, 2.0 * ones)
    # a second joint that holds 3 N on a 2 N drive wherever the first moves: no speed helps
    a = np.hstack((ones, 0 * ones))
    with pytest.raises(ParameterError, match="no speed keeps the limits"):
        time_optimal(s, a, 0 * a, np.hstack((0 * ones, 3 * ones)), -2.0 + 0 * a, 2.0 + 0 * a)


def _case1_path(stride: int = 20):
    plan = plan_run(RunSpec(case=1))
    span = plan.t[-1] - plan.t[0]
    idx = np.arange(0, len(plan), stride)
    return (plan.t[idx] - plan.t[0]) / span, plan.q[idx], plan.qd[idx] * span, plan.qdd[idx] * span**2


def test_the_time_scaling_agrees_with_toppra_on_a_robot_path() -> None:
    toppra = pytest.importorskip("toppra")
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    s, q, dq, ddq = _case1_path()
    model = DynamicsModel(Params.nominal().replace(friction=0.0))  # toppra's constraints are quadratic in speed
    limits = DriveLimits(force_limit=np.array([100.0] * 6 + [10.0]))
    ours = path_time_scaling(model, s, q, dq, ddq, limits)
    torque = constraint.JointTorqueConstraint(lambda qq, v, a: model.inverse(qq, v, a, check=False),
                                              np.stack((-limits.force_limit, limits.force_limit), axis=1), np.zeros(7),
                                              discretization_scheme=constraint.DiscretizationType.Interpolation)
    theirs = algo.TOPPRA([torque], toppra.SplineInterpolator(s, q), gridpoints=s,
                         parametrizer="ParametrizeConstAccel").compute_trajectory(0, 0)
    # the same problem but toppra's cubic spline of the path for our exact derivatives
    assert ours.duration == pytest.approx(theirs.duration, rel=5e-3)


def test_the_drives_friction_is_paid_at_the_speed_it_gives() -> None:
    s, q, dq, ddq = _case1_path()
    limits = DriveLimits(force_limit=np.array([100.0] * 6 + [10.0]))
    model = DynamicsModel(Params.nominal())
    fast = path_time_scaling(DynamicsModel(Params.nominal().replace(friction=0.0)), s, q, dq, ddq, limits)
    slow = path_time_scaling(model, s, q, dq, ddq, limits)
    assert slow.duration > 1.02 * fast.duration  # 200 N s/m on the legs costs time
    # at the profile's own speed, every grid point's force is within the limits (to the settling tolerance)
    sd = slow.sd[:, None]
    u = np.concatenate((slow.u, [0.0]))[:, None]
    force = model.inverse(q, dq * sd, ddq * sd**2 + dq * u, check=False)
    assert np.abs(force).max(axis=0)[:6].max() <= 100.0 * (1 + 1e-4)


PATH = """
[path]
scaling = "quintic"
waypoints = [[-0.04, -0.04, 0.58], [0.04, 0.0, 0.63], [0.0, 0.05, 0.60]]
durations = [2.0, 2.0]
timing = "fit"
"""


def test_a_path_whose_timing_may_change_takes_the_fastest_that_keeps_the_headroom(tmp_path) -> None:
    from dataclasses import replace

    from vgt7sim.planning.time_scaling import retime_plan
    from vgt7sim.sim.spec import controller_model

    f = tmp_path / "fit.toml"
    f.write_text(PATH)
    spec = RunSpec(case=1, path=str(f), hardware="budget", controller="dob-hw")
    plan = plan_run(spec)
    assert plan.stats["timing"] == "fit" and plan.stats["stretches"] == 2  # it rests at the middle waypoint
    assert plan.stats["duration_s"] < 0.5 * plan.stats["planned_duration_s"]
    report = check_plan(spec, plan)
    assert report.feasible
    assert report.share.min() == pytest.approx(TIMING_RESERVE, abs=2e-3)  # the reserve is all that is left
    # any faster is beyond: the file's own timing fitted without the reserve
    ideal = plan_run(replace(spec, hardware="ideal"))
    assert "timing" not in ideal.stats and ideal.t[-1] == pytest.approx(4.0)  # on ideal hardware it stands
    on_file = check_plan(spec, ideal)
    limits = DriveLimits.of(spec.resolved.hardware.info())
    same = retime_plan(ideal, controller_model(spec), limits, on_file.margin + TIMING_RESERVE * on_file.scale)
    assert same.stats["duration_s"] == plan.stats["duration_s"]
    tight = retime_plan(ideal, controller_model(spec), limits, on_file.margin)  # no slack: the limits touched
    assert tight.stats["duration_s"] < plan.stats["duration_s"]
    assert abs(check_plan(spec, tight).share.min()) < 3e-3
    # and 2 % faster all along (every speed x 1.02, every acceleration x 1.02^2) is beyond them
    k = 1.02
    faster = replace(tight, qd=tight.qd * k, qdd=tight.qdd * k**2)
    assert not check_plan(spec, faster).feasible
