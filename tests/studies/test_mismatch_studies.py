"""Mismatch studies: factors, zero mismatch, Dask equals the local pool, kill and resume, bad files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vgt7sim import Params, RunSpec, UnknownNameError, run
from vgt7sim.errors import DivergenceError, ParameterError, StudyFileError
from vgt7sim.sim.metrics import summarize
from vgt7sim.studies.factors import FACTORS, factor, perturb
from vgt7sim.studies.report import table_rows
from vgt7sim.studies.runner import run_study, run_trial
from vgt7sim.studies.spec import Study, load_study, parse_levels

SHORT = 0.15  # seconds simulated per trial in these tests


def _sweep(levels=(-20.0, 0.0, 20.0), controllers=("cfc",), factor_name="platform_mass") -> Study:
    return Study(kind="sweep", case=1, controllers=controllers, factor=factor_name, levels=levels, duration=SHORT,
                 name="test")


def test_every_factor_is_exact_at_zero_and_changes_what_it_says() -> None:
    p = Params.nominal()
    from vgt7sim.hardware import PROFILES
    from vgt7sim.sim.mjcf import robot_xml

    for name, f in FACTORS.items():
        if f.target == "hardware":  # level 0: the feature absent (checked in the hardware factors' test)
            continue
        q = f(p, 0.0)
        assert robot_xml(q) == robot_xml(p), name  # level 0: the very same plant
    assert PROFILES  # (imported for the hardware factors' test below)
    assert factor("platform_mass")(p, 20.0).platform1.mass == pytest.approx(3.3)
    assert factor("friction")(p, -50.0).friction == pytest.approx(100.0)
    assert factor("b1")(p, 1.0).module1.b == pytest.approx(0.101) and factor("b1")(p, 1.0).module2.b == 0.1
    heavy = perturb(p, {"payload_mass": 0.5})
    assert heavy.end_effector_total().mass == pytest.approx(1.25)
    with pytest.raises(ParameterError, match=r"level 500.0 of factor friction is outside its range \[-100, 300\] %"):
        factor("friction")(p, 500.0)


def test_zero_mismatch_reproduces_the_nominal_run_exactly() -> None:
    """Self-consistency by design: a trial at level 0 is the nominal run (test_mismatch_prediction checks that
    a non-zero level moves the error as MuJoCo's inverse dynamics predicts)."""
    study = _sweep(levels=(0.0,), controllers=("cfc", "scm"))
    for t in study.trials():
        row = run_trial(study.as_dict(), t.__dict__)
        ref = summarize(run(RunSpec(case=1, controller=t.controller, duration=SHORT)))
        for m in ("max_error_mm", "rms_error_mm", "max_leg_force_N", "scm_active_steps", "max_loop_violation_um"):
            assert row[m] == ref[m], m


def test_a_failed_trial_is_recorded_and_the_rest_go_on(tmp_path, monkeypatch) -> None:
    import vgt7sim.studies.runner as st

    real = st.perturb

    def flaky(params, levels):
        if levels.get("platform_mass") == 20.0:
            raise DivergenceError("simulated blow-up", time=0.123)
        return real(params, levels)

    monkeypatch.setattr(st, "perturb", flaky)
    res = run_study(_sweep(), tmp_path)
    status = {r["level_platform_mass"]: r["status"] for r in res.rows}
    assert status == {-20.0: "ok", 0.0: "ok", 20.0: "failed"}
    failed = next(r for r in res.rows if r["status"] == "failed")
    assert "diverged at t = 0.123000 s" in failed["failure"]
    assert "failed" in (tmp_path / "results.csv").read_text()


def test_dask_cluster_gives_the_same_table_as_the_local_pool(tmp_path) -> None:
    """Self-consistency by design: the executor does not change the results."""
    distributed = pytest.importorskip("distributed")
    study = _sweep(levels=(-30.0, 0.0, 30.0))
    local = run_study(study, tmp_path / "local", workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = run_study(study, tmp_path / "dask", scheduler=client)
    assert table_rows(local.rows) == table_rows(remote.rows)
    assert len(local.rows) == 3 and all(r["status"] == "ok" for r in local.rows)
    a = (tmp_path / "local" / "results.csv").read_text().splitlines()
    b = (tmp_path / "dask" / "results.csv").read_text().splitlines()
    strip = lambda lines: [",".join(x.split(",")[:-1]) for x in lines]  # noqa: E731 - drop wall_s
    assert strip(a) == strip(b)


def test_killed_study_resumes_to_the_same_table(tmp_path) -> None:
    args = [sys.executable, "-m", "vgt7sim", "mismatch", "--factor", "friction", "--levels=-50:50:6", "--case", "1",
            "--controllers", "cfc", "--duration", str(SHORT)]
    ref = subprocess.run(args + ["--out", str(tmp_path / "ref")], capture_output=True, text=True)
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "killed"
    proc = subprocess.Popen(args + ["--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "trials").glob("*.json"))) < 2:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = len(list((out / "trials").glob("*.json")))
    assert 2 <= done_before < 6, "the kill must land part-way"
    assert not (out / "results.csv").exists()
    resumed = subprocess.run(args + ["--out", str(out)], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{6 - done_before} trials run, {done_before} resumed" in resumed.stdout
    rows = json.loads((out / "results.json").read_text())["rows"]
    ref_rows = json.loads((tmp_path / "ref" / "results.json").read_text())["rows"]
    assert table_rows(rows) == table_rows(ref_rows)
    assert [r["trial"] for r in rows] == [f"{i:05d}_cfc" for i in range(6)]  # none missing, none twice
    assert not list(out.glob("trials/.*.tmp"))


def test_monte_carlo_is_seeded(tmp_path) -> None:
    text = """
[study]
kind = "montecarlo"
case = 1
controllers = ["cfc"]
seed = 3
duration = 0.1
[montecarlo]
samples = 3
[montecarlo.factors.platform_mass]
distribution = "normal"
mean = 0.0
std = 10.0
[montecarlo.factors.friction]
distribution = "uniform"
low = -20.0
high = 20.0
"""
    path = tmp_path / "mc.toml"
    path.write_text(text)
    a, b = load_study(path).trials(), load_study(path).trials()
    assert [t.levels for t in a] == [t.levels for t in b]
    assert len({t.levels["friction"] for t in a}) == 3
    assert all(-20 <= t.levels["friction"] <= 20 for t in a)
    res = run_study(load_study(path), tmp_path / "out")
    assert len(res.rows) == 3 and (tmp_path / "out" / "plot.png").stat().st_size > 10_000


@pytest.mark.parametrize(("text", "message"), [
    ("[study]\nkind = 'sweep'\n[sweep]\nfactor = 'platform_masss'\nlevels = [0]\n",
     "unknown factor 'platform_masss'; valid: platform_mass, platform1_mass"),
    ("[study]\nkind = 'sweep'\ncolour = 'red'\n", "[study] has no key 'colour'; valid: case, controllers"),
    ("[study]\nkind = 'sweep'\n[sweep]\nfactor = 'friction'\nlevels = [0]\nstep = 2\n",
     "[sweep] has no key 'step'; valid: factor, levels"),
    ("[study]\nkind = 'grid'\n", "[study] kind = 'grid' is not one of sweep, montecarlo"),
    ("[study]\ncontrollers = ['pid']\n[sweep]\nfactor = 'friction'\nlevels = [0]\n",
     "unknown controller 'pid'; valid: cfc, scm"),
    ("[study]\n[sweep]\nfactor = 'friction'\nlevels = [900]\n", "level 900.0 of friction is outside"),
    ("[study\n", "not valid TOML"),
    ("[study]\nkind = 'montecarlo'\n[montecarlo]\nsamples = 4\n[montecarlo.factors.friction]\ndistribution = 'beta'\n",
     "[montecarlo.factors.friction] distribution = 'beta' is not one of normal, uniform"),
    ("[plan]\n", "has no key 'plan'; valid: montecarlo, study, sweep"),
])
def test_malformed_study_files_are_named(tmp_path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises((StudyFileError, UnknownNameError)) as err:
        load_study(path)
    assert message in str(err.value)


def test_cli_levels_and_errors(tmp_path, capsys) -> None:
    assert parse_levels("-30:30:7") == (-30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0)
    assert parse_levels("0,5") == (0.0, 5.0)
    with pytest.raises(StudyFileError, match="START:STOP:COUNT"):
        parse_levels("1:2")
    from vgt7sim.cli import main

    assert main(["mismatch", "--factor", "nope", "--levels", "0", "--out", str(tmp_path)]) == 2
    assert "unknown factor 'nope'; valid: platform_mass" in capsys.readouterr().err
    # a results directory belongs to one study
    run_study(_sweep(levels=(0.0,)), tmp_path / "x")
    with pytest.raises(StudyFileError, match="holds the results of a different study"):
        run_study(_sweep(levels=(10.0,)), tmp_path / "x")
    assert np.isfinite(json.loads((tmp_path / "x" / "results.json").read_text())["rows"][0]["max_error_mm"])


def test_example_study_files_parse() -> None:
    paths = sorted(Path(__file__).resolve().parents[2].glob("experiments/studies/*.toml"))
    assert len(paths) >= 2, "the example study files were not found"
    for path in paths:
        assert load_study(path).trials()


def test_failed_trials_are_kept_on_resume_and_rerun_on_request(tmp_path, monkeypatch) -> None:
    import vgt7sim.studies.runner as st

    real = st.perturb
    broken = {"on": True}

    def flaky(params, levels):
        if broken["on"] and levels.get("platform_mass") == 20.0:
            raise DivergenceError("simulated blow-up", time=0.123)
        return real(params, levels)

    monkeypatch.setattr(st, "perturb", flaky)
    first = run_study(_sweep(), tmp_path)
    assert [r["status"] for r in first.rows].count("failed") == 1
    assert "1 trial failed** (1 DivergenceError" in (tmp_path / "summary.md").read_text()
    broken["on"] = False
    kept = run_study(_sweep(), tmp_path)
    assert kept.ran == 0 and [r["status"] for r in kept.rows].count("failed") == 1
    retried = run_study(_sweep(), tmp_path, retry_failed=True)
    assert retried.ran == 1 and all(r["status"] == "ok" for r in retried.rows)
    assert "failed**" not in (tmp_path / "summary.md").read_text()


def test_a_bad_seed_is_refused_before_any_trial(tmp_path) -> None:
    with pytest.raises(StudyFileError, match="seed must be a non-negative integer, got -1"):
        run_study(Study(kind="sweep", case=1, controllers=("cfc",), factor="friction", levels=(0.0,), seed=-1), tmp_path)
    assert not (tmp_path / "trials").exists()


def test_monte_carlo_samples_follow_their_distributions() -> None:
    """400 samples: the sample mean and spread of each factor within their sampling error (5 sigma), and the bounds
    of a uniform; a normal that would reach outside the factor's range (to 4 sigma) is refused, not clipped."""
    from vgt7sim.studies.spec import Distribution

    n = 400
    study = Study(kind="montecarlo", case=1, controllers=("cfc",), samples=n, seed=11, distributions={
        "platform_mass": Distribution.normal(5.0, 10.0), "friction": Distribution.uniform(-50.0, 50.0)})
    levels = np.array([[t.levels["platform_mass"], t.levels["friction"]] for t in study.trials()])
    pm, fr = levels[:, 0], levels[:, 1]
    assert abs(pm.mean() - 5.0) < 5 * 10.0 / np.sqrt(n)
    assert abs(pm.std() - 10.0) < 5 * 10.0 / np.sqrt(2 * n)
    assert fr.min() >= -50.0 and fr.max() <= 50.0
    assert abs(fr.mean()) < 5 * (100 / np.sqrt(12)) / np.sqrt(n)
    assert abs(fr.std() - 100 / np.sqrt(12)) < 0.1 * 100 / np.sqrt(12)
    assert abs(np.corrcoef(pm, fr)[0, 1]) < 5 / np.sqrt(n)  # drawn independently
    wide = Study(kind="montecarlo", case=1, controllers=("cfc",), samples=200, seed=1,
                 distributions={"platform_mass": Distribution.normal(0.0, 1000.0)})
    with pytest.raises(StudyFileError, match=r"platform_mass: the normal \(mean 0, std 1000: its draws reach "
                                             r"\[-4000, 4000\] to 4 std\) reaches outside the factor's range"):
        wide.trials()
    edge = Study(kind="montecarlo", case=1, controllers=("cfc",), samples=2, seed=1,
                 distributions={"platform_mass": Distribution.normal(210.0, 22.0)})  # 298 %: just inside
    assert len(edge.trials()) == 2


def test_the_hardware_factors_change_what_they_say() -> None:
    from vgt7sim.hardware import PROFILES
    from vgt7sim.studies.factors import HARDWARE_FACTORS, perturb_hardware

    ind = PROFILES["industrial"]
    assert set(HARDWARE_FACTORS) == {"encoder_resolution", "computation_delay", "force_lag_bandwidth", "force_limit",
                                     "velocity_filter", "twist_offset", "drive_inertia", "drive_friction",
                                     "screw_stiffness", *(f"leg{i}_offset" for i in range(1, 7))}
    off = perturb_hardware(ind, {"leg2_offset": 0.5, "twist_offset": -1.0}).encoder_offset
    assert off == pytest.approx((0.0, 5e-4, 0.0, 0.0, 0.0, 0.0, -1e-3))
    assert factor("encoder_resolution")(ind, 0.5).info().resolution[:6] == (5e-7,) * 6
    assert factor("encoder_resolution")(ind, 0.0).info().resolution == (0.0,) * 7
    assert factor("computation_delay")(ind, 3).info().delay_periods == 3
    assert factor("computation_delay")(ind, 0).info().delay_periods == 0
    assert factor("force_lag_bandwidth")(ind, 100.0).info().lag_time_constant[0] == pytest.approx(1 / (200 * 3.14159265))
    assert factor("force_lag_bandwidth")(ind, 0.0).info().lag_time_constant == (0.0,) * 7
    assert factor("force_limit")(ind, 80.0).info().force_limit[:6] == (80.0,) * 6
    assert factor("velocity_filter")(ind, 150.0).info().velocity_cutoff_hz == 150.0
    assert factor("velocity_filter")(ind, 0.0).info().velocity == "difference"
    # every other field unchanged
    changed = factor("computation_delay")(ind, 2).info()
    assert [p for p in changed.parts if p.kind != "computation-delay"] == \
        [p for p in ind.info().parts if p.kind != "computation-delay"]
    assert perturb_hardware(ind, {"friction": 10.0}) is ind  # a parameter factor leaves the hardware alone
    assert perturb(p := Params.nominal(), {"computation_delay": 1.0}) is p  # and a hardware factor the parameters
    with pytest.raises(ParameterError, match="must be a whole number"):
        factor("computation_delay")(ind, 1.5)


def test_a_hardware_sweep_tells_the_controller_as_the_target_says() -> None:
    """perturb = plant: the robot's hardware changes, the controller is told the study's; model: the reverse;
    both: the robot changes and the controller knows."""
    from vgt7sim.studies.spec import Study

    rows = {}
    for target in ("plant", "model", "both"):
        study = Study(kind="sweep", case=2, controllers=("dob-hw",), forces=False, perturb=target, seed=0,
                      duration=0.3, factor="computation_delay", levels=(2.0,), name="delay sweep")
        rows[target] = run_trial(study.as_dict(), next(iter(study.trials())).__dict__)
    # told of no delay where there are two periods, the observer diverges; told of the two, it holds
    assert rows["plant"]["status"] == "failed" and "DivergenceError" in rows["plant"]["failure"]
    assert rows["both"]["status"] == "ok" and rows["both"]["max_error_mm"] < 0.01
    # told of two periods where there are none, it predicts a motion that does not come
    assert rows["model"]["status"] == "failed" or rows["model"]["max_error_mm"] > rows["both"]["max_error_mm"]


def test_a_monte_carlo_over_whole_levels_says_its_draws_are_rounded() -> None:
    from vgt7sim.studies.report import summary_markdown
    from vgt7sim.studies.spec import Distribution

    study = Study(kind="montecarlo", case=1, controllers=("cfc",), samples=20, seed=3,
                  distributions={"computation_delay": Distribution.uniform(0.0, 3.0)})
    levels = [t.levels["computation_delay"] for t in study.trials()]
    assert all(x == round(x) for x in levels) and len(set(levels)) > 1
    assert "The draws of computation_delay are rounded to whole periods" in summary_markdown(study, [])
    plain = Study(kind="montecarlo", case=1, controllers=("cfc",), samples=2, seed=3,
                  distributions={"friction": Distribution.uniform(0.0, 3.0)})
    assert "rounded" not in summary_markdown(plain, [])
