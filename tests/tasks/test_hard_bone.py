"""Drilling as a surgeon drills: the feed plan (thrust cap, breakthrough window), the thrust's law in the feed, the
supervisor that stops the feed at breakthrough (its estimate held to a known tip force, its stop in a short run),
and the shipped hard_bone file."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import vgt7sim.linalg as la
from vgt7sim import RunSpec, run
from vgt7sim.errors import ParameterError
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.params import Params
from vgt7sim.tasks.drilling import DrillingTask, Layer
from vgt7sim.tasks.drilling.supervisor import BreakthroughStop
from vgt7sim.tasks.registry import load_task

HARD = (Layer("cortical", 1.5e-3, 1.5e5), Layer("cancellous", 2.5e-3, 2.0e4), Layer("cortical", 1.5e-3, 1.5e5))


def test_the_shipped_task_keeps_one_constant_feed() -> None:
    task = DrillingTask()
    assert task.feed_zones() == ((-task.standoff, task.feed_rate),)
    assert task.phases["feed"][1] == pytest.approx(1.0 + 7.0e-3 / 1.0e-3 + 0.2, abs=1e-12)
    assert task.thrust(1.0e-3, 1.0e-3) == 20.0  # the law is the proportional one, bit for bit


def test_the_feed_plan_keeps_the_thrust_within_its_cap_and_the_breakthrough_step_within_the_plunge() -> None:
    task = replace(DrillingTask(), layers=HARD, thrust_allowed=70.0, plunge_allowed=45e-6, plunge_per_newton=2.1e-6,
                   breakthrough_uncertainty=0.2e-3, feed_exponent=0.82)
    t = np.linspace(*task.phases["feed"], 40001)
    d, v, a = task.profile(t)
    # the rates are the depth's derivatives (the ramps are smooth), and the feed ends at the planned depth at rest
    assert np.abs(np.gradient(d, t) - v).max() < 1e-8
    assert np.abs(np.gradient(v, t)[5:-5] - a[5:-5]).max() < 1e-4
    assert d[-1] == pytest.approx(task.depth, abs=1e-12) and v[-1] == pytest.approx(0.0, abs=1e-12)
    thrust = np.array([task.thrust(x, y) for x, y in zip(d, v, strict=True)])
    assert thrust.max() == pytest.approx(70.0, rel=1e-9)  # the cap binds, and is never passed
    # over the window the step lost at once is what plunges plunge_allowed at plunge_per_newton
    lo, hi = task.breakthrough_window
    assert (lo, hi) == pytest.approx((5.05e-3, 5.45e-3), abs=1e-12)
    near = (d > task.breakthrough_depth - 1e-5) & (d < task.breakthrough_depth)
    assert thrust[near].max() * 2.1e-6 == pytest.approx(45e-6, rel=1e-3)
    # the feed law: 150 N at the reference feed, 0.82 the exponent
    assert task.thrust(1.0e-3, 1.0e-3) == pytest.approx(150.0, rel=1e-12)
    assert task.thrust(1.0e-3, 0.5e-3) == pytest.approx(150.0 * 0.5**0.82, rel=1e-12)
    assert task.feed_for(task.thrust(1.0e-3, 0.3e-3), 1.5e5) == pytest.approx(0.3e-3, rel=1e-12)


def test_a_slower_task_scales_every_feed() -> None:
    task = load_task("hard_bone")
    slow = task.slower(0.5)
    lo, hi = task.breakthrough_window
    for (d0, v0), (d1, v1) in zip(task.feed_zones(), slow.feed_zones(), strict=True):
        assert d0 == pytest.approx(d1)
        # every feed at half, but the window's: its plunge sets it, unless half the feed rate is slower still
        expected = min(task.breakthrough_feed, 0.5 * task.feed_rate) if lo <= d0 < hi else 0.5 * v0
        assert v1 == pytest.approx(expected, rel=1e-9)
    with pytest.raises(ParameterError, match="share"):
        task.slower(1.5)


def test_the_shipped_hard_bone_costs_at_most_twice_the_constant_feeds_time() -> None:
    task = load_task("hard_bone")
    assert task.stop_on_breakthrough and task.breakthrough_window is not None
    constant_total = task.phases["retract"][1] - (task.phases["feed"][1] - task.phases["feed"][0]) \
        + task.constant_feed_time
    assert task.phases["retract"][1] <= 2.0 * constant_total


@pytest.mark.parametrize("bad, match", [({"feed_exponent": 3.0}, "feed_exponent"),
                                        ({"plunge_allowed": 4e-5}, "go together"),
                                        ({"detection_drop": 1.0}, "detection_drop"),
                                        ({"stop_on_breakthrough": 1}, "true or false")])
def test_a_bad_feed_plan_is_named(bad, match) -> None:
    with pytest.raises(ParameterError, match=match):
        replace(DrillingTask(), **bad)


def test_the_supervisors_thrust_estimate_is_the_tip_force_along_the_axis() -> None:
    """A disturbance estimate that is exactly a tool force's acceleration, d = M^-1 J^T f: the estimate converges to
    the force's component against the axis, and its loss in the window is called within the filter's time."""
    task = load_task("hard_bone")
    params = Params.nominal()
    model = DynamicsModel(params)
    sup = BreakthroughStop(task, model, 1e-3)
    q = params.q_home
    terms = model.terms(q, np.zeros(7))
    f = -60.0 * task.axis_vector + np.array([3.0, -2.0, 0.0])  # 60 N of thrust and a lateral force
    d = la.solve(terms.mass_matrix, la.matmul(terms.tip_jacobian.T, f))
    t_window = next(t for t in np.arange(0.0, 30.0, 1e-3) if task.planned_depth(t) >= task.breakthrough_window[0])
    for k in range(200):
        assert not sup.update(k * 1e-3, t_window + k * 1e-3, q, {"disturbance": d})
    assert sup.estimate == pytest.approx(60.0 + 3.0 * 0 + float(-np.array([3.0, -2.0, 0.0]) @ task.axis_vector),
                                         rel=1e-6)
    k = 200
    while not sup.update(k * 1e-3, t_window + k * 1e-3, q, {"disturbance": np.zeros(7)}):
        k += 1
    # a first-order low pass at 50 Hz falls to half in ln 2 / (2 pi 50) = 2.2 ms
    assert 1 <= k - 200 <= 4
    blind = BreakthroughStop(task, model, 1e-3)
    assert not blind.update(0.0, t_window, q, {}) and blind.blind


THIN = dict(name="thin", start_distance=1.0e-3, standoff=0.2e-3, approach_time=0.3, ramp_time=0.05,
            layers=(Layer("cortical", 0.6e-3, 1.0e5), Layer("cancellous", 0.4e-3, 1.0e4), Layer("cortical", 0.6e-3, 1.0e5)),
            point_length=0.3e-3, cap=0.1e-3, depth=2.2e-3, dwell=0.1, retract_time=0.3, lateral_ratio=0.0, eta=0.0,
            plunge_allowed=5e-6, plunge_per_newton=1e-6, breakthrough_uncertainty=0.1e-3)


@pytest.fixture(scope="module")
def thin_runs():
    task = replace(DrillingTask(), **THIN)
    return {stop: run(RunSpec(task=replace(task, stop_on_breakthrough=stop, name=f"thin{stop}"), controller="dob",
                              forces=True)) for stop in (True, False)}


def test_the_supervisor_stops_the_feed_at_breakthrough_and_ends_the_run(thin_runs) -> None:
    from vgt7sim.sim.metrics import summarize

    stopped, planned = (summarize(thin_runs[s])["task_metrics"] for s in (True, False))
    assert stopped["detected_s"] is not None and planned.get("detected_s") is None
    assert 0.0 < stopped["detection_latency_ms"] < 10.0
    task = replace(DrillingTask(), **THIN)
    # the run ends a stop and a hold after the call; the plan would have gone on to the retract
    assert stopped["ended_s"] == pytest.approx(stopped["detected_s"] + 1e-3 + task.ramp_time + task.dwell, abs=2e-3)
    assert thin_runs[False].t[-1] == pytest.approx(task.phases["retract"][1], abs=1e-3)
    # stopped, the tip holds short of the planned depth; without the stop it reaches it
    reached = {k: float(((r.series["r_tip"] - np.array(task.entry)) @ task.axis_vector).max()) for k, r in
               thin_runs.items()}
    assert stopped["past_breakthrough_um"] == pytest.approx((reached[True] - task.breakthrough_depth) * 1e6)
    assert reached[False] == pytest.approx(task.depth, abs=5e-6)
    assert reached[True] < task.depth - 100e-6
    s = thin_runs[True].series
    # the reference slows along the plan without a jump: its steps stay within the feed's per period
    after = s["t"][1:] >= stopped["detected_s"] - 0.05
    assert np.abs(np.diff(s["r_des"], axis=0)[after]).max() < 1.01 * task.feed_rate * 1e-3
    assert np.all(np.diff(s["plan_time"]) >= -1e-15) and np.diff(s["plan_time"])[-5:].max() < 1e-12


def test_a_controller_without_a_disturbance_estimate_is_warned_of_and_its_plan_runs_on() -> None:
    task = replace(DrillingTask(), **THIN, stop_on_breakthrough=True)
    with pytest.warns(UserWarning, match="supervisor reads the controller's 'disturbance' diagnostic"):
        r = run(RunSpec(task=task, controller="cfc", forces=True, duration=0.05))
    assert not r.series["breakthrough_detected"].any()


def test_the_stopping_reference_is_the_plan_slowed_along_its_path() -> None:
    """While the clock stops, the desired joints follow the plan's path, their rates are the clock's derivatives:
    q-dot the derivative of q, q-ddot of q-dot (finite differences of the loop's own reference)."""
    from vgt7sim.sim.loop import ClosedLoop
    from vgt7sim.sim.run import plan_run

    task = replace(DrillingTask(), **THIN, stop_on_breakthrough=True)
    spec = RunSpec(task=task, controller="dob", forces=True)
    plan = plan_run(spec)
    loop = ClosedLoop(spec, plan)
    t_stop = 1.0
    loop._stop_t = t_stop  # as the supervisor sets it
    h = 1e-5
    for u in (0.01, 0.05, 0.1, 0.15):
        t = t_stop + u
        q0, qd0, _, _ = loop.desired(0, t - h)
        q1, qd1, _, _ = loop.desired(0, t + h)
        _, qd, qdd, _ = loop.desired(0, t)
        np.testing.assert_allclose((q1 - q0) / (2 * h), qd, atol=1e-8)
        np.testing.assert_allclose((qd1 - qd0) / (2 * h), qdd, atol=2e-5)
    # held: at rest where the clock stopped, half a ramp on
    _, qd, qdd, _ = loop.desired(0, t_stop + 5 * task.ramp_time)
    assert loop.plan_time(t_stop + 5 * task.ramp_time) == pytest.approx(t_stop + task.ramp_time / 2)
    assert not qd.any() and not qdd.any()
