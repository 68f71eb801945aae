"""Closed loop: CFC against linear theory, the SCM fitness against the plant, determinism, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import DivergenceError, ParameterError, Params, PlantSettings, RunSpec, UnknownNameError, UnreachableError, run
from vgt7sim.cli import main as cli
from vgt7sim.control.base import Observation, Setup
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.output.run_dir import write_run
from vgt7sim.sim.plant import Plant
from vgt7sim.studies.case_runs import run_all
from vgt7sim.validation.scm_fitness import validate_fitness


@pytest.mark.parametrize(("kp", "kv"), [(5e3, 3e2), (4e2, 4e1)])
def test_cfc_error_follows_the_linear_error_dynamics(params: Params, kp: float, kv: float) -> None:
    """Model = plant (full body set): from an initial error, the measured joint error follows
    e_{k+1} = A e_k, the exact zero-order-hold map of e-ddot = -Kp e - Kv e-dot, within 5 %."""
    settings = PlantSettings()
    plant = Plant(params, settings)
    ctl = ComputedForceControl(DynamicsModel(params, "full"), settings.control_period, Setup(kp=kp, kv=kv))
    q_d = params.q_home.copy()
    e0 = np.array([1e-3, -1e-3, 0.5e-3, 1e-3, 0.8e-3, -0.5e-3, 0.01])
    plant.reset(q_d - e0)
    t = settings.control_period
    eye = np.eye(7)
    a = np.block([[eye * (1 - 0.5 * t * t * kp), eye * (t - 0.5 * t * t * kv)], [-t * kp * eye, eye * (1 - t * kv)]])
    x = np.concatenate((e0, np.zeros(7)))
    measured, predicted = [], []
    for _ in range(300):
        measured.append(q_d - plant.q)
        predicted.append(x[:7])
        obs = Observation(t=plant.time, q=plant.q, qd=plant.qd, q_des=q_d, qd_des=np.zeros(7), qdd_des=np.zeros(7),
                          r_des=np.zeros(3))
        plant.step(ctl.step(obs).force)
        x = a @ x
    measured, predicted = np.array(measured), np.array(predicted)
    deviation = np.abs(measured - predicted).max(axis=0) / np.abs(predicted).max(axis=0)
    assert deviation.max() <= 0.05
    # and it is not trivially satisfied: the error did decay by orders of magnitude
    assert np.abs(measured[-1]).max() < 0.05 * np.abs(e0).max()


def test_scm_fitness_separates_good_gains_from_bad() -> None:
    v = validate_fitness()
    finite = np.isfinite(v.actual)
    assert finite.sum() >= 10 and (~finite).sum() >= 1   # some candidates really diverge on the plant
    assert v.spearman >= 0.9
    assert np.all(v.predicted[~finite] > 10 * v.predicted[finite].max())  # diverging ones predicted worst
    best = int(np.argmin(v.predicted))
    assert np.argsort(v.actual).tolist().index(best) < 3
    spread = lambda x: x[np.isfinite(x)].max() / x[np.isfinite(x)].min()  # noqa: E731
    assert spread(v.actual) > 3 and spread(v.predicted) > 3
    assert spread(v.one_step) < 1.02  # a one-step prediction cannot tell them apart


def test_same_seed_gives_identical_files(tmp_path) -> None:
    """Self-consistency by design (determinism): the same spec twice gives the same bytes."""
    spec = RunSpec(case=2, controller="scm", forces=True, seed=5, duration=0.12)
    a = write_run(run(spec), tmp_path / "a", figures=False)
    b = write_run(run(spec), tmp_path / "b", figures=False)
    for name in ("summary.json", "timeseries.npz", "timeseries.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    other = run(RunSpec(case=2, controller="scm", forces=True, seed=6, duration=0.12))
    assert not np.array_equal(other.series["force"], run(spec).series["force"])
    assert run(spec).series["scm_active"].any()  # the GA did run in this window


def test_bad_input_is_refused_before_anything_runs(tmp_path) -> None:
    with pytest.raises(UnknownNameError, match="unknown case 3; valid: 1, 2"):
        run(RunSpec(case=3))
    with pytest.raises(UnknownNameError, match="unknown controller 'pid'; valid: cfc, scm"):
        run(RunSpec(controller="pid"))
    with pytest.raises(ParameterError, match=r"Kp\[0, 0\] = -5.0 is negative"):
        run(RunSpec(kp=-5.0))
    with pytest.raises(ParameterError, match="Kv must be finite"):
        run(RunSpec(kv=np.full(7, np.inf)))
    for thr in (0.0, -1e-4, float("nan")):
        with pytest.raises(ParameterError, match=r"controller scm: option threshold must be (> 0|finite)"):
            run(RunSpec(controller="scm", controller_options={"threshold": thr}))
    specs = [RunSpec(case=1, duration=0.01), RunSpec(case=1, controller="scm", controller_options={"threshold": 0.0})]
    with pytest.raises(ParameterError):
        run_all(specs, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_trajectory_outside_the_workspace_is_refused(params: Params) -> None:
    short = params.replace(q_max=(0.22, 0.22, 0.4, 0.22, 0.22, 0.4, params.q_max[6]))  # legs too short
    with pytest.raises(UnreachableError, match=r"at t = 0\.\d+ s: tip position r = \(0, 0\.05, 0\.6\) m cannot be "
                                               r"reached .* mm away, with s1 at its upper limit 0\.22 m"):
        run(RunSpec(case=1, model_params=short, plant_params=short))


def test_divergence_names_the_time_and_leaves_no_files(tmp_path) -> None:
    spec = RunSpec(case=1, kp=1e9, kv=1e6, duration=0.5)
    with pytest.raises(DivergenceError, match=r"diverged at t = 0\.\d+ s"):
        run(spec)
    out = tmp_path / "out"
    with pytest.raises(DivergenceError):
        run_all([RunSpec(case=2, duration=0.01), spec], out, figures=False)
    assert sorted(p.name for p in out.iterdir()) == ["case2_cfc"]  # the good run; nothing half-written


def test_short_run_summary_and_cli(tmp_path, capsys) -> None:
    assert cli(["run", "--case", "1", "--controller", "cfc", "--duration", "0.1", "--out", str(tmp_path)]) == 0
    import json

    summary = json.loads((tmp_path / "case1_cfc" / "summary.json").read_text())
    for key in ("max_error_mm", "rms_error_mm", "max_leg_force_N", "scm_activations", "max_loop_violation_um",
                "plant", "seed", "versions"):
        assert key in summary
    assert summary["max_loop_violation_um"] <= 1.0
    assert summary["plant"]["control_rate_hz"] == 1000.0
    timing = json.loads((tmp_path / "case1_cfc" / "timing.json").read_text())
    assert timing["wall_s"] > 0
    for fig in ("tracking_3d.png", "error.png", "forces.png"):
        assert (tmp_path / "case1_cfc" / fig).stat().st_size > 10_000
    assert "case1_cfc" in (tmp_path / "results.md").read_text()
    with pytest.raises(SystemExit):
        cli(["run", "--case", "3"])
    assert "invalid choice: 3" in capsys.readouterr().err


@pytest.mark.parametrize(("t_state", "seed"), [(0.3, 0), (1.2, 1), (2.6, 2)])
def test_scm_predictor_ranks_and_sizes_like_the_plant(t_state: float, seed: int) -> None:
    """Several states and seeds of Case 2 with forces: the GA's predicted error ranks the candidate gains as
    the plant does (Spearman >= 0.95) and has the plant's size (median |log(predicted / measured)| < 0.2),
    which the same predictor without its disturbance estimate misses by a factor of two."""
    v = validate_fitness(t_state=t_state, seed=seed)
    ok = np.isfinite(v.actual) & np.isfinite(v.predicted)
    assert ok.sum() >= 10 and v.spearman >= 0.95
    with_d = np.median(np.abs(np.log(v.predicted[ok] / v.actual[ok])))
    without = np.median(np.abs(np.log(v.no_disturbance[ok] / v.actual[ok])))
    assert with_d < 0.2 < 0.5 < without


def test_scm_lowers_the_error_of_case_2_with_forces() -> None:
    """The paper's claim, end to end (first 0.5 s): SCM's RMS error is well below CFC's."""
    cfc = run(RunSpec(case=2, controller="cfc", forces=True, duration=0.5))
    scm = run(RunSpec(case=2, controller="scm", forces=True, duration=0.5))
    rms = [float(np.sqrt(np.mean(r.series["err"][r.t >= 0.2] ** 2))) for r in (cfc, scm)]
    assert scm.series["scm_active"].any()
    assert rms[1] < 0.5 * rms[0]
