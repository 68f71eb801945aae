"""The drilling task: its depth profile, thrust model, metrics, task files, and closed-loop runs checked against
the linear prediction of CFC's steady lag and against the breakthrough depth the task file gives."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from vgt7sim import Params, RunSpec, run
from vgt7sim.cli import main
from vgt7sim.errors import ParameterError, TaskFileError, UnknownNameError
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kinematics import forward_kinematics
from vgt7sim.planning.planner import plan
from vgt7sim.tasks.cases import case_study
from vgt7sim.tasks.drilling import DrillingTask, Layer, drilling_metrics
from vgt7sim.tasks.registry import load_task

#: A short task for closed-loop tests: one thick layer, fast feed, no lateral force and no disturbance, so that
#: the thrust is known and constant while the whole drill point is in the layer (20 N at 2 mm/s).
SHORT_TASK = """
[task]
name = "short"
case = 2
entry = [0.0, 0.0, 0.60]
tilt_deg = 8.0
azimuth_deg = 120.0
start_distance = 1.0e-3
standoff = 0.2e-3
approach_time = 0.3
feed_rate = 2.0e-3
ramp_time = 0.05
depth = 3.4e-3
dwell = 0.1
retract_time = 0.3
point_length = 0.5e-3
cap = 0.0
lateral_ratio = 0.0
eta = 0.0

[[task.layers]]
name = "cortical"
thickness = 2.4e-3
thrust_coefficient = 1.0e4
"""


@pytest.fixture(scope="module")
def short_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("task") / "short.toml"
    path.write_text(SHORT_TASK)
    return path


@pytest.fixture(scope="module")
def short_runs(short_file: Path):
    """CFC on the short task with its thrust and without."""
    return {f: run(RunSpec(task=str(short_file), controller="cfc", forces=f)) for f in (True, False)}


def test_profile_rates_are_its_derivatives() -> None:
    task = load_task("drilling")
    t = np.linspace(0.0, task.phases["retract"][1], 400_001)
    d, v, a = task.profile(t)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(d, dt)[2:-2], v[2:-2], atol=1e-8)
    np.testing.assert_allclose(np.gradient(v, dt)[2:-2], a[2:-2], atol=1e-4)
    # continuous: no step larger than the largest rate allows (dt = 24 us)
    assert np.abs(np.diff(d)).max() <= np.abs(v).max() * dt * (1 + 1e-6)
    assert np.abs(np.diff(v)).max() <= np.abs(a).max() * dt * (1 + 1e-6)
    assert d[0] == pytest.approx(-task.start_distance) and d[-1] == pytest.approx(-task.start_distance)
    assert d.max() == pytest.approx(task.depth, abs=1e-15)
    end = task.phases["retract"][1]
    outside = task.profile(np.array([-1e-3, end + 1e-12, end + 1.0]))
    np.testing.assert_array_equal(outside[0], -task.start_distance)  # at rest where it starts, before and after
    assert np.all(outside[1] == 0.0) and np.all(outside[2] == 0.0)
    feed = (t > task.phases["feed"][0] + task.ramp_time) & (t < task.phases["feed"][1] - task.ramp_time)
    np.testing.assert_allclose(v[feed], task.feed_rate, rtol=1e-12)


def test_thrust_follows_the_drill_point_through_the_layers() -> None:
    task = DrillingTask(layers=(Layer("a", 1e-3, 2e4), Layer("b", 2e-3, 4e3)), point_length=0.5e-3, cap=0.0)
    vf = 1e-3
    assert task.thrust(-1e-4, vf) == 0.0 and task.thrust(0.5e-3, -vf) == 0.0
    assert task.thrust(0.25e-3, vf) == pytest.approx(0.5 * 20.0)           # half the point in layer a
    assert task.thrust(0.8e-3, vf) == pytest.approx(20.0)                  # all of it in a
    assert task.thrust(1.25e-3, vf) == pytest.approx(0.5 * 20.0 + 0.5 * 4.0)
    assert task.thrust(2.0e-3, vf) == pytest.approx(4.0)
    assert task.thrust(3.25e-3, vf) == pytest.approx(0.5 * 4.0)            # breakthrough: half the point out
    assert task.thrust(3.5e-3, vf) == 0.0 and task.through_depth == pytest.approx(3.5e-3)
    assert task.thrust(0.8e-3, 2 * vf) == pytest.approx(40.0)              # proportional to the feed rate


def test_the_cap_fracture_drops_the_thrust_at_once() -> None:
    task = DrillingTask(layers=(Layer("a", 1e-3, 2e4), Layer("b", 2e-3, 4e3)), point_length=0.5e-3, cap=0.3e-3)
    assert task.breakthrough_depth == pytest.approx(2.7e-3) and task.through_depth == pytest.approx(2.7e-3)
    assert task.thrust(2.7e-3 - 1e-9, 1e-3) == pytest.approx(4.0)
    assert task.thrust(2.7e-3, 1e-3) == 0.0 and task.thrust(3.2e-3, 1e-3) == 0.0
    with pytest.raises(ParameterError, match=r"cap .* must be thinner than the last layer"):
        replace(task, cap=2e-3)


def test_a_plunge_at_the_cap_fracture_releases_the_lag(tmp_path: Path) -> None:
    """CFC at a sudden breakthrough: the thrust falls to zero in one period at T - cap, and the tip then runs ahead
    of its own feed by the lag the thrust held (it is overdamped: it never passes the plan)."""
    path = tmp_path / "cap.toml"
    path.write_text(SHORT_TASK.replace("cap = 0.0", "cap = 0.3e-3"))
    task = load_task(path)
    s = run(RunSpec(task=str(path), controller="cfc", forces=True)).series
    depth = (s["r_tip"] - np.array(task.entry)) @ task.axis_vector
    peak = int(np.argmax(s["thrust"]))
    zero = peak + int(np.argmax(s["thrust"][peak:-1] == 0.0))
    assert s["thrust"][zero - 1] > 19.0   # full thrust the period before: a drop, not a ramp
    assert task.breakthrough_depth <= depth[zero] <= task.breakthrough_depth + task.feed_rate * 2e-3
    m = drilling_metrics(task, s)
    assert m["plunge_um"] == pytest.approx(m["lag_at_breakthrough_um"], rel=0.05)
    assert m["plunge_speed_mm_s"] > 3 * task.feed_rate * 1e3
    assert m["overshoot_past_plan_um"] < 1.0


def test_planned_axis_is_held_along_the_whole_drilling_path(params: Params) -> None:
    task = load_task("drilling")
    jt = plan(task.path, params)
    pose = forward_kinematics(jt.q, params)
    u3 = pose.rotation[:, :, 2]
    angle = np.arctan2(np.linalg.norm(np.cross(u3, task.axis_vector), axis=1), u3 @ task.axis_vector)
    assert angle.max() <= 1e-9
    assert np.abs(pose.tip - jt.r).max() <= 1e-9
    depth = (jt.r - np.array(task.entry)) @ task.axis_vector
    np.testing.assert_allclose(depth, task.profile(jt.t)[0], atol=1e-15)


def test_steady_lag_under_a_known_thrust_is_the_linear_prediction(short_runs, short_file: Path) -> None:
    """CFC: M (e'' + Kv e' + Kp e) = -J^T f, so a constant thrust F along a adds a lag a . J e = F/kp a^T J M^-1 J^T a
    (M, J of the controller's model); the run without thrust takes out the lag of the model's own errors."""
    task, kp = load_task(short_file), case_study(2).kp
    on, off = short_runs[True].series, short_runs[False].series
    e, a = np.array(task.entry), task.axis_vector
    lag = ((on["r_des"] - on["r_tip"]) - (off["r_des"] - off["r_tip"])) @ a
    depth = (on["r_tip"] - e) @ a
    full = np.flatnonzero((on["thrust"] > 19.999) & (depth > task.point_length + 0.2e-3))  # settled, whole point in
    assert len(full) > 200
    model = DynamicsModel(Params.nominal(), "lumped")
    for k in full[len(full) // 2:: 100]:
        terms = model.terms(on["q_des"][k], on["qd_des"][k])
        jac = terms.tip_jacobian
        predicted = on["thrust"][k] / kp * a @ jac @ np.linalg.solve(terms.mass_matrix, jac.T @ a)
        assert lag[k] == pytest.approx(predicted, rel=0.05)
        assert predicted > 1e-4  # a lag of the order of 0.1 mm: the check is not trivially met


def test_breakthrough_happens_at_the_depth_of_the_task_file(short_runs, short_file: Path) -> None:
    task = load_task(short_file)
    s = short_runs[True].series
    depth = (s["r_tip"] - np.array(task.entry)) @ task.axis_vector
    thrust = s["thrust"][:-1]
    peak = int(np.argmax(thrust))
    falling = peak + int(np.argmax(thrust[peak:] < thrust[peak] - 1e-9))   # the first step the thrust falls
    zero = peak + int(np.argmax(thrust[peak:] == 0.0))                      # and the first with none left
    step = task.feed_rate * 2e-3  # how far the tip moves in a period, with margin [m]
    assert task.breakthrough_depth - step <= depth[falling] <= task.breakthrough_depth + step
    assert task.through_depth <= depth[zero] <= task.through_depth + step + 0.5e-3 * 0.01
    m = drilling_metrics(task, s)
    assert m["breakthrough_s"] == pytest.approx(s["t"][np.argmax(depth >= task.breakthrough_depth)])
    assert m["lag_at_breakthrough_um"] > 50.0  # the thrust held the tip back before it broke through


def test_metrics_of_a_synthetic_run() -> None:
    """A series made by hand: the tip follows the plan except a known lag, a 30 um plunge past it after
    breakthrough, a lateral offset and a tilted tool axis."""
    task = DrillingTask(axis=(0.0, 0.0, 1.0), entry=(0.0, 0.0, 0.6))
    t = np.arange(0, task.phases["retract"][1], 1e-3)
    d_des = task.profile(t)[0]
    d = d_des - 100e-6 * ((d_des > 0) & (d_des < task.breakthrough_depth - 0.5e-3))
    bt = np.argmax(d >= task.breakthrough_depth)
    d[bt + 10: bt + 20] += 30e-6
    r_des = np.array(task.entry) + d_des[:, None] * task.axis_vector
    r_tip = np.array(task.entry) + d[:, None] * task.axis_vector + np.array([7e-6, 0.0, 0.0])
    tilt = 2e-3
    u3 = np.tile([np.sin(tilt), 0.0, np.cos(tilt)], (len(t), 1))
    series = {"t": t, "r_des": r_des, "r_tip": r_tip, "tool_axis": u3, "thrust": np.zeros(len(t)),
              "force": np.zeros((len(t), 7))}
    m = drilling_metrics(task, series)
    assert m["overshoot_past_plan_um"] == pytest.approx(30.0, abs=1e-6)
    assert m["lateral_um"] == pytest.approx(7.0, abs=1e-6)
    assert m["axis_error_mrad"] == pytest.approx(2.0, abs=1e-9)
    assert m["depth_error_at_stop_um"] == pytest.approx(0.0, abs=1e-6)
    assert m["overshoot_past_depth_um"] == pytest.approx(0.0, abs=1e-6)
    assert m["plunge_um"] == pytest.approx(30.0, abs=1e-6)


def test_a_cli_run_of_a_task_file_writes_its_metrics(short_file: Path, tmp_path: Path, capsys) -> None:
    assert main(["run", "--task", str(short_file), "--controller", "dob", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "| short_dob |" in text and "lag at breakthrough" in text
    import json

    summary = json.loads((tmp_path / "short_dob" / "summary.json").read_text())
    assert summary["task"] == str(short_file) and summary["case"] == 2
    assert summary["task_metrics"]["breakthrough_s"] is not None
    assert (tmp_path / "fig_short.png").exists()


def test_task_runs_are_deterministic(tmp_path: Path) -> None:
    path = tmp_path / "noisy.toml"
    path.write_text(SHORT_TASK.replace("eta = 0.0", "eta = 2.0").replace("lateral_ratio = 0.0", "lateral_ratio = 0.1"))
    spec = RunSpec(task=str(path), controller="cfc", forces=True, seed=3, duration=0.6)
    a, b = run(spec).series, run(spec).series
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    other = run(replace(spec, seed=4)).series
    assert not np.array_equal(other["f_ext"], a["f_ext"])
    assert np.abs(a["f_ext"]).max() > 1.0


@pytest.mark.parametrize(("text", "error", "match"), [
    ("[task]\nfeed_rate = -1.0\n", TaskFileError, "feed_rate must be a finite number > 0, got -1.0"),
    ("[task]\nfeed_rate = \"fast\"\n", TaskFileError, "\\[task\\] feed_rate must be a finite number, got 'fast'"),
    ("[task]\ncolour = 1\n", TaskFileError, "has no key 'colour'; valid:"),
    ("[task]\naxis = [0, 0, 2]\n", TaskFileError, "must be a unit vector, got one of norm 2"),
    ("[task]\nentry = [0, 0]\n", TaskFileError, "\\[task\\] entry must be a list of 3 finite numbers, got \\[0, 0\\]"),
    ("[task]\naxis = [0, 0, 1]\ntilt_deg = 3\n", TaskFileError, "gives the axis both as axis"),
    ("[task]\nkind = \"milling\"\n", TaskFileError, "\\[task\\] kind = 'milling' is not one of drilling"),
    ("[task]\n[[task.layers]]\nthickness = 1e-3\n", TaskFileError, "\\[task.layers\\[0\\]\\] needs 'thrust_coefficient'"),
    ("[task]\nramp_time = 10.0\n", TaskFileError, "shorter than its ramps"),
    ("[task]\ncase = 7\n", TaskFileError, "\\[task\\] case must be an integer in \\[1, 2\\], got 7"),
    ("[tsk]\n", TaskFileError, "has no key 'tsk'; valid: task"),
    ("[task\n", TaskFileError, "not valid TOML"),
])
def test_a_malformed_task_file_is_a_named_error(tmp_path: Path, text: str, error: type, match: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(error, match=match):
        RunSpec(task=str(path)).validate()


def test_unknown_task_lists_the_valid_ones() -> None:
    with pytest.raises(UnknownNameError, match="unknown task 'milling'; valid: drilling"):
        RunSpec(task="milling").validate()
    with pytest.raises(ParameterError, match="either a task"):
        RunSpec(task="drilling", path="x.csv").validate()


def test_a_mismatch_sweep_on_a_task_reports_its_drilling_metrics(short_file: Path, tmp_path: Path) -> None:
    import csv

    out = tmp_path / "sweep"
    assert main(["mismatch", "--factor", "platform_mass", "--levels", "0,20", "--task", str(short_file),
                 "--controllers", "cfc", "--out", str(out)]) == 0  # a task brings its forces
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    plunge = [float(r["plunge_um"]) for r in rows]
    lag = [float(r["lag_at_breakthrough_um"]) for r in rows]
    assert all(p > 50.0 for p in plunge)   # CFC releases the thrust's lag at breakthrough
    assert lag[1] > lag[0] + 20.0          # heavier platforms: the gravity the model misses adds to the lag
