"""A plan against its drives: the required force is the model's inverse dynamics, the hardware's side the force
limit and the motor's torque-speed line, the margin 3 sigma, dry friction near rest and the reserve; and the
verdicts on shipped plans (one that the runs bind on, one they do not), with --strict's fix."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import RunSpec
from vgt7sim.errors import FeasibilityError, ParameterError
from vgt7sim.hardware import load_hardware
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.params import ACTUATED_NAMES, Params
from vgt7sim.planning.feasibility import DriveLimits, ForceEnvelope, feasibility
from vgt7sim.sim.feasibility import check_plan
from vgt7sim.sim.run import plan_run, shared_plan


def _hold(n: int = 3, speed: float = 0.0):
    params = Params.nominal()
    q = np.tile(params.q_home, (n, 1))
    qd = np.full((n, 7), speed)
    return np.arange(n) * 1e-3, q, qd, np.zeros((n, 7))


def test_a_hold_needs_gravity_and_leaves_the_limit_less_the_reserve_and_dry_friction() -> None:
    info = load_hardware("budget-drive").info()
    limits = DriveLimits.of(info)
    drive = info.transmission.model_terms()
    model = DynamicsModel(Params.nominal(), drive=drive)
    t, q, qd, qdd = _hold()
    f = feasibility(model, t, q, qd, qdd, limits, reserve=0.1)
    gravity = model.inverse(q, qd, qdd)
    np.testing.assert_allclose(f.required, gravity, rtol=0, atol=1e-12)
    # at rest: the whole breakaway force on top, and 10 % of the lesser of the limit and the stall force
    stall = np.asarray(info.part("drive-motor").force_constant) * 12.0 / 2.0
    static = np.minimum(np.asarray(info.force_limit), stall)
    np.testing.assert_allclose(f.margin, np.broadcast_to(np.asarray(drive.coulomb) + 0.1 * static, (3, 7)), atol=1e-12)
    np.testing.assert_allclose(f.headroom, np.minimum(static - gravity, gravity + static) - f.margin, atol=1e-9)


def test_the_motor_line_lowers_the_force_forward_and_raises_it_backward() -> None:
    info = load_hardware("budget-drive").info()
    limits = DriveLimits.of(info)
    motor = info.part("drive-motor")
    k = np.asarray(motor.force_constant)
    qd = np.full((1, 7), 0.2)
    lo, hi, binds = limits.bounds(qd)
    # 0.2 m/s forward: k (V - k v) / R, below the 100 N limit where the motor's line falls under it
    expect_hi = np.minimum(np.asarray(info.force_limit), k * (12.0 - k * 0.2) / 2.0)
    np.testing.assert_allclose(hi[0], expect_hi, rtol=1e-12)
    np.testing.assert_allclose(lo[0, :6], -np.asarray(info.force_limit)[:6], rtol=1e-12)  # braking: the limit binds
    assert binds[1, 0, :6].all() and not binds[0, 0, :6].any()
    # a leg: k = 0.025 N m/A x 2 pi / 5 mm = 31.4 N/A; 31.4 (12 - 31.4 x 0.2) / 2 = 89.8 N
    assert hi[0, 0] == pytest.approx(89.80, abs=0.01)


def test_the_random_margin_is_three_sigma_through_the_tip_map() -> None:
    model = DynamicsModel(Params.nominal())
    t, q, qd, qdd = _hold(n=1, speed=1.0)  # fast: the model claims all the (absent) dry friction
    limits = DriveLimits(force_limit=np.full(7, np.inf))
    env = ForceEnvelope(expected=np.zeros((1, 3)), variance=(4.0, 4.0, 4.0), bounded=np.array([5.0]))
    f = feasibility(model, t, q, qd, qdd, limits, env, reserve=0.0)
    jt = model.tip_force_map(q[0])
    np.testing.assert_allclose(f.margin[0], 3.0 * 2.0 * np.linalg.norm(jt, axis=1) + 5.0 * np.linalg.norm(jt, axis=1),
                               rtol=1e-12)
    assert f.feasible  # no limit: always
    # the expected tool force enters as -J^T f
    push = ForceEnvelope(expected=np.array([[0.0, 0.0, -50.0]]))
    g = feasibility(model, t, q, qd, qdd, limits, push, reserve=0.0)
    np.testing.assert_allclose(g.required[0] - f.required[0], -jt @ np.array([0.0, 0.0, -50.0]), atol=1e-9)


@pytest.mark.parametrize("reserve", [-0.1, 1.0, float("nan"), True])
def test_a_bad_reserve_is_named(reserve) -> None:
    t, q, qd, qdd = _hold()
    with pytest.raises(ParameterError, match="reserve"):
        feasibility(DynamicsModel(Params.nominal()), t, q, qd, qdd, DriveLimits(np.full(7, 100.0)), reserve=reserve)


def test_case_two_fits_industrial_and_not_budget_where_it_names_the_place() -> None:
    spec = RunSpec(case=2, forces=True, controller="dob-hw", hardware="budget")
    plan = plan_run(spec)
    beyond = check_plan(spec, plan)
    fits = check_plan(RunSpec(case=2, forces=True, controller="dob-hw", hardware="industrial"), plan)
    assert fits.feasible and not beyond.feasible
    h, t, joint = beyond.least
    # s1 accelerates the arm out of rest: 80 N of the 100 N limit, 33 N of margin asked
    assert joint == "s1" and 0.05 < t < 0.15 and -20.0 < h < -5.0
    assert "force limit gives +100.0 N" in beyond.why
    # its forces fit the 100 N legs; its margin does not
    assert beyond.verdict == "short of headroom" and beyond.line().startswith("short of headroom: s1 needs +80.5 N")
    assert 0.2 < beyond.fraction_short < 0.4


def test_hard_bone_at_a_constant_feed_is_beyond_budgets_legs() -> None:
    spec = RunSpec(task="examples/tasks/hard_bone_constant.toml", forces=True, controller="dob-hw", hardware="budget")
    report = check_plan(spec, plan_run(spec))
    assert report.verdict == "beyond the hardware"
    _, t, joint = report.least
    # 150 N of thrust once the whole point is in the near cortex (1 s of approach, 0.5 mm of standoff, 0.75 mm of
    # point at 1 mm/s): a leg needs more than its 100 N alone
    k = int(np.argmin(np.abs(report.t - t)))
    assert abs(report.required[k, ACTUATED_NAMES.index(joint)]) > 100.0 and 2.2 < t < 2.5


def test_strict_refuses_before_any_run_and_names_the_force_optimal_plan_that_fits(tmp_path) -> None:
    from vgt7sim.studies.case_runs import run_all

    spec = RunSpec(case=2, forces=True, controller="cfc", hardware="budget", duration=0.5)
    lines: list[str] = []
    run_all([spec], tmp_path / "warned", figures=False, progress=lines.append)
    assert any(line.startswith("warning: case2_cfc_forces_budget: short of headroom") for line in lines)
    with pytest.raises(FeasibilityError, match=r"Fix: the force-optimal plan fits \(--redundancy forces\)"):
        run_all([spec], tmp_path / "strict", figures=False, strict=True)
    assert not (tmp_path / "strict" / spec.label).exists()


def test_the_force_optimal_plan_within_the_drives_keeps_the_headroom_the_free_one_does_not() -> None:
    from vgt7sim.planning.planner import plan
    from vgt7sim.planning.redundancy import ForceObjective
    from vgt7sim.sim.feasibility import drive_bounds

    spec = RunSpec(case=2, forces=True, controller="dob-hw", hardware="budget-drive", redundancy="forces",
                   duration=1.0)
    res = spec.validate()
    free = ForceObjective(expected_force=res.task.force_model().expected)
    unbounded = plan(res.path, Params.nominal(), rate_hz=1000.0, redundancy="forces", objective=free)
    bounded = plan_run(spec)
    assert drive_bounds(spec, free).force_bounds is not None and drive_bounds(spec, free).drive is not None
    first, second = check_plan(spec, unbounded), check_plan(spec, bounded)
    # the free optimum lowers the RMS force, not the peaks where the margin binds; bounded, the plan keeps the
    # margin but where Case 2's start, from rest at its fixed acceleration, leaves it no room
    assert first.headroom.min() < -5.0 and (first.headroom[first.t > 0.2] < 0).any()
    assert second.headroom.min() > first.headroom.min() + 2.0
    assert (second.headroom[second.t > 0.2] >= 0).all()


def test_strict_names_the_fastest_slower_feed_that_fits_and_it_fits() -> None:
    from dataclasses import replace

    from vgt7sim.sim.fixes import SHARES, fix_for
    from vgt7sim.tasks.drilling import DrillingTask, Layer

    hard = replace(DrillingTask(), name="thin_hard", start_distance=1.0e-3, standoff=0.2e-3, approach_time=0.3,
                   ramp_time=0.05, layers=(Layer("cortical", 1.2e-3, 2.0e5),), point_length=0.3e-3, cap=0.1e-3,
                   depth=1.4e-3, dwell=0.1, retract_time=0.3, feed_rate=1.0e-3)
    spec = RunSpec(task=hard, forces=True, controller="dob-hw", hardware="budget")
    assert check_plan(spec, plan_run(spec)).verdict == "beyond the hardware"  # 200 N of thrust, 100 N legs
    advice, fixed = fix_for(spec)
    assert fixed is not None and advice.startswith("the feed at ") and "feed_rate = " in advice
    share = fixed.task.feed_rate / hard.feed_rate
    assert share < 0.9 and check_plan(fixed, shared_plan(fixed)).feasible  # the plan fix_for made and checked
    # the fastest that fits: the next faster share does not
    faster = SHARES[SHARES.index(round(share, 2)) - 1]
    quicker = replace(spec, task=hard.slower(faster))
    assert not check_plan(quicker, plan_run(quicker)).feasible
