"""Kinematic calibration: the parameter Jacobian against finite differences, exact identification from an exact
tracker, identifiability, pose selection, the plant-side measurement, the calibrated file and the loop's offsets."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest

from vgt7sim import Params, RunSpec, run
from vgt7sim.calibration import (
    PARAMETER_NAMES,
    calibrate,
    candidate_poses,
    identify,
    load_model_params,
    measure_poses,
    measurement_jacobian,
    model_tip_error,
    observability,
    pack,
    predict,
    random_robot,
    select_poses,
    write_calibration,
)
from vgt7sim.calibration.model import module_geometry_rates
from vgt7sim.errors import CalibrationError, ParameterError
from vgt7sim.hardware import Hardware
from vgt7sim.hardware.sensors import Encoders
from vgt7sim.model.rotations import exp_so3, log_so3
from vgt7sim.params import Module
from vgt7sim.sim.tracker import Tracker, rotation_from_vector

NOMINAL = Params.nominal()
TRUTH = NOMINAL.replace(module1=Module(b=0.1011, d=0.0742), module2=Module(b=0.0993, d=0.0761), h1=0.1008,
                        encoder_offset=(4e-4, -3e-4, 6e-4, -2e-4, 5e-4, 1e-4, 1e-3))
TRACKER_R = rotation_from_vector(np.array([0.03, -0.04, 0.05]))
TRACKER_T = np.array([0.02, -0.03, 0.04])
X_TRUE = pack(TRUTH, TRACKER_R.T, -TRACKER_R.T @ TRACKER_T)


@pytest.fixture(scope="module")
def poses() -> np.ndarray:
    return candidate_poses(NOMINAL, 60, np.random.default_rng(3))


def test_the_parameter_jacobian_equals_central_differences(poses) -> None:
    """Every column of the analytic Jacobian (geometry by implicit differentiation of the loops, offsets, the SO(3)
    right Jacobian of the registration) against central differences, rel. 1e-6 of the column's size."""
    x = X_TRUE.copy()
    _, jac = measurement_jacobian(x, poses, NOMINAL)
    for j, name in enumerate(PARAMETER_NAMES):
        h = 1e-6 * max(abs(x[j]), 1e-2)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (predict(xp, poses, NOMINAL) - predict(xm, poses, NOMINAL)) / (2 * h)
        scale = max(np.abs(jac[:, :, j]).max(), 1e-3)
        assert np.abs(fd - jac[:, :, j]).max() <= 1e-6 * scale, name
    assert np.abs(jac[:, :, PARAMETER_NAMES.index("psi3_offset")]).max() == 0.0  # the tip is on the twist axis


def test_module_geometry_rates_against_differences_of_the_closed_form() -> None:
    s, v, p = np.array([0.26]), np.array([0.25]), np.array([0.33])
    base = module_geometry_rates(s, v, p, 0.1, 0.075)
    for k, (db, dd) in enumerate(((1e-7, 0.0), (0.0, 1e-7))):
        plus = module_geometry_rates(s, v, p, 0.1 + db, 0.075 + dd)
        minus = module_geometry_rates(s, v, p, 0.1 - db, 0.075 - dd)
        for i in range(2):  # alpha, theta
            fd = (plus[i] - minus[i]) / 2e-7
            np.testing.assert_allclose(base[2 + 2 * k + i], fd, rtol=1e-6)


def test_rotation_vectors_round_trip_and_equal_scipys() -> None:
    from scipy.spatial.transform import Rotation

    for rv in (np.array([0.3, -0.2, 0.1]), np.array([1e-9, 0, 0]), np.zeros(3), np.array([2.5, 1.0, -0.5])):
        np.testing.assert_allclose(log_so3(exp_so3(rv)), rv, atol=1e-12)
        np.testing.assert_allclose(exp_so3(rv), Rotation.from_rotvec(rv).as_matrix(), atol=1e-15)


def test_an_exact_tracker_gives_the_plants_parameters_to_1e9(poses) -> None:
    """With noise-free readings of the closed-form truth, every identifiable parameter equals the plant's to 1e-9
    relative (the offsets relative to their own size); the twist's offset, which no tip sees, is fixed and named."""
    readings = poses[:50]
    meas = predict(X_TRUE, readings, NOMINAL)
    ident = identify(readings, meas, NOMINAL, noise=0.0)
    twist = PARAMETER_NAMES.index("psi3_offset")
    for i, name in enumerate(PARAMETER_NAMES):
        if i == twist:
            assert ident.x[i] == pytest.approx(0.0, abs=1e-15)  # held at the nominal zero
            continue
        assert abs(ident.x[i] - X_TRUE[i]) <= 1e-9 * abs(X_TRUE[i]), name
    assert ident.identifiability.rank == 17
    assert len(ident.identifiability.fixed) == 1 and "psi3_offset" in ident.identifiability.fixed[0]
    assert "twist axis" in ident.identifiability.fixed[0]
    assert ident.residual_rms < 1e-12


def test_the_weakest_direction_is_a_modules_common_leg_offset(poses) -> None:
    ident = identify(poses[:50], predict(X_TRUE, poses[:50], NOMINAL), NOMINAL, noise=10e-6)
    weakest = ident.identifiability.weakest
    assert all(n in weakest for n in ("s1_offset", "v1_offset", "p1_offset")) or \
        all(n in weakest for n in ("s2_offset", "v2_offset", "p2_offset")), weakest
    assert 50 < ident.identifiability.condition_number < 5000


def test_the_fit_std_matches_the_spread_over_noise_draws(poses) -> None:
    """The standard deviation the fit reports is what the estimates actually scatter by over noise draws (20 draws:
    within a factor 1.6 for b1 and h1)."""
    readings = poses[:50]
    exact = predict(X_TRUE, readings, NOMINAL)
    rng = np.random.default_rng(0)
    fits = [identify(readings, exact + rng.normal(0, 10e-6, exact.shape), NOMINAL, noise=10e-6) for _ in range(20)]
    for name in ("b1", "h1"):
        i = PARAMETER_NAMES.index(name)
        spread = np.std([f.x[i] for f in fits], ddof=1)
        reported = np.mean([f.std[i] for f in fits])
        assert reported / 1.6 < spread < reported * 1.6, (name, spread, reported)


def test_d_optimal_poses_see_more_than_random_ones() -> None:
    cand = candidate_poses(NOMINAL, 600, np.random.default_rng(1))
    best = select_poses(cand, 30, NOMINAL, selection="d-optimal")
    rand = select_poses(cand, 30, NOMINAL, selection="random", rng=np.random.default_rng(2))
    assert len(set(best.tolist())) == 30
    ob, orand = observability(cand[best], NOMINAL), observability(cand[rand], NOMINAL)
    assert ob["d_index"] > 1.3 * orand["d_index"]
    assert ob["smallest_singular_value"] > orand["smallest_singular_value"]


def test_measuring_the_plant_reads_its_tip_within_the_loops_give() -> None:
    """The statically settled plant: the tracker reads MuJoCo's tip, which is the closed-form tip of the true joints
    within 0.5 um (the loops give under gravity: 0.14 um at these poses); the encoders read the true joints plus their offsets."""
    off = np.array(TRUTH.encoder_offset)
    hw = Hardware(name="off", sensor=Encoders(offset=off))
    plant = TRUTH.replace(encoder_offset=(0.0,) * 7)
    targets = candidate_poses(NOMINAL, 5, np.random.default_rng(4))
    tracker = Tracker(rotation=TRACKER_R, position=TRACKER_T, noise=0.0)
    m = measure_poses(targets, plant, hw, tracker, np.random.default_rng(0))
    np.testing.assert_allclose(m.readings, m.q_true + off, atol=1e-12)
    np.testing.assert_allclose(m.q_true, targets - off, atol=2e-7)
    exact = predict(X_TRUE, m.readings, NOMINAL)
    assert np.abs(m.tracker - exact).max() < 5e-7


def test_calibration_on_the_plant_removes_the_millimetres() -> None:
    """A robot as built (b, d, h1 off by 1 mm, offsets 0.5 mm and 1 mrad), 10 um tracker, 40 poses: the calibrated
    model's tip error along Case 2's joints is tens of micrometres, the nominal model's millimetres."""
    plant, hw, _ = random_robot(np.random.default_rng(7))
    cal = calibrate(plant, hw, poses=40, validation_poses=10, candidates=600, seed=0)
    joints = candidate_poses(NOMINAL, 200, np.random.default_rng(9))
    off = hw.encoder_offset
    before = model_tip_error(NOMINAL, plant, off, joints).max()
    after = model_tip_error(cal.params, plant, off, joints).max()
    assert before > 1e-3 and after < 40e-6, (before, after)
    assert np.sqrt(np.mean(cal.validation_residual**2)) < 3 * np.sqrt(3) * 10e-6
    errors = {r["parameter"]: r for r in cal.table()}
    assert abs(errors["b1"]["error"]) < 4 * errors["b1"]["std"] + 1e-3  # [mm]: the error within the stated std
    assert "psi3_offset" in cal.report()


def test_the_calibrated_file_round_trips_and_a_run_takes_it(tmp_path) -> None:
    model = TRUTH
    path = write_calibration(tmp_path / "cal.toml", model, plant_levels={"b1": 1.1})
    assert load_model_params(path) == model
    other = tmp_path / "other.toml"
    other.write_text('format = "vgt7sim-study/1"\n[model]\nb1 = 0.1\n')
    with pytest.raises(CalibrationError, match="another format"):
        load_model_params(other)
    bad = tmp_path / "bad.toml"
    bad.write_text('format = "vgt7sim-calibration/1"\n[model]\nb3 = 0.1\n')
    with pytest.raises(CalibrationError, match="no key 'b3'"):
        load_model_params(bad)


def test_a_model_that_knows_the_offsets_runs_as_if_there_were_none() -> None:
    """The loop subtracts the model's encoder offsets: a plant whose encoders are offset, run with a model that
    believes exactly those offsets, follows the run without offsets (1e-12); with a nominal model the true joints
    sit the offsets away."""
    off = np.array([3e-4, -2e-4, 1e-4, 0.0, 5e-4, -1e-4, 1e-3])
    hw = Hardware(name="off", sensor=Encoders(offset=off))
    ref = run(RunSpec(case=2, controller="dob", duration=0.2)).series
    known = run(RunSpec(case=2, controller="dob", duration=0.2, hardware=hw,
                        model_params=NOMINAL.replace(encoder_offset=tuple(off)))).series
    np.testing.assert_allclose(known["q"], ref["q"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(known["r_tip"], ref["r_tip"], rtol=0, atol=1e-12)
    unknown = run(RunSpec(case=2, controller="dob", duration=0.2, hardware=hw)).series
    np.testing.assert_allclose(unknown["q"][-1] - ref["q"][-1], -off, atol=2e-6)


def test_a_plants_params_may_not_carry_encoder_offsets() -> None:
    with pytest.raises(ParameterError, match="belong to its hardware"):
        RunSpec(plant_params=NOMINAL.replace(encoder_offset=(1e-4,) + (0.0,) * 6)).validate()


@pytest.mark.parametrize(("call", "match"), [
    (lambda p: identify(p[:1], np.zeros((1, 3))), "even the registration alone needs 6"),
    (lambda p: identify(p[:4], predict(X_TRUE, p[:4], NOMINAL)), "4 poses give 12 equations for the 17 parameters"),
    (lambda p: identify(p[:50], predict(X_TRUE, p[:50], NOMINAL), noise=0.02), "meaningless: the scaled "
                                                                                  "identification Jacobian's "
                                                                                  "condition number"),
    (lambda p: identify(p[:10], np.zeros((9, 3))), r"shape \(10, 3\)"),
    (lambda p: identify(np.vstack([p[:9], [[0.2, 0.2, 0.45, 0.3, 0.3, 0.3, 0]]]), np.zeros((10, 3))),
     "pose 9 .* cannot be assembled"),
    (lambda p: identify(p[:10], predict(X_TRUE, p[:10], NOMINAL), fix=("b9",)), "cannot fix 'b9'"),
    (lambda p: measure_poses(np.array([[0.5, 0.25, 0.3, 0.25, 0.25, 0.3, 0.0]]), None, "ideal",
                             Tracker(), np.random.default_rng(0)), "pose 0 is out of reach"),
    (lambda p: calibrate(poses=1), "1 poses give 3 equations for the 17 parameters a tip can see; use at least 6"),
    (lambda p: calibrate(poses=60, candidates=50), r"poses must be an integer in \[1, 50\] \(at most the 50 candidate "
                                                   r"poses they are chosen from\), got 60"),
    (lambda p: calibrate(samples=0), r"samples must be an integer in \[1, 10000\]"),
    (lambda p: measure_poses(p[:1], None, "ideal", Tracker(rate_hz=1e-3), np.random.default_rng(0), samples=2),
     r"needs 2e\+03 s of holding per pose"),
    (lambda p: select_poses(p, 5, NOMINAL, selection="best"), "pose selection"),
])
def test_bad_calibration_input_is_a_named_error(poses, call, match) -> None:
    with pytest.raises((CalibrationError, Exception), match=match) as info:
        call(poses)
    assert "Traceback" not in str(info.value)


def test_a_tracker_with_a_rate_and_a_latency_reads_the_resting_pose_all_the_same() -> None:
    targets = candidate_poses(NOMINAL, 3, np.random.default_rng(5))
    quick = measure_poses(targets, None, "ideal", Tracker(noise=0.0), np.random.default_rng(0))
    slow = measure_poses(targets, None, "ideal", Tracker(noise=0.0, rate_hz=100.0, latency_s=0.015),
                         np.random.default_rng(0))
    np.testing.assert_allclose(slow.tracker, quick.tracker, atol=1e-9)  # at rest, a late sample is the same point


def test_a_mismatch_study_starts_its_models_from_a_calibrated_file(tmp_path) -> None:
    """A sweep of b1 on the plant with the model from a file that knows b1 + 2 mm: at the 2 mm level the error is
    the nominal model's at level 0, and at level 0 about what the nominal model makes at -2 mm."""
    from vgt7sim.studies.runner import run_trial
    from vgt7sim.studies.spec import Study

    path = write_calibration(tmp_path / "cal.toml", NOMINAL.replace(module1=Module(b=0.102, d=0.075)))
    study = Study(kind="sweep", case=1, controllers=("cfc",), factor="b1", levels=(0.0, 2.0), duration=0.05,
                  model_params=str(path)).validate()
    plain = Study(kind="sweep", case=1, controllers=("cfc",), factor="b1", levels=(0.0, -2.0), duration=0.05)
    rows = [run_trial(study.as_dict(), asdict(t)) for t in study.trials()]
    ref = [run_trial(plain.as_dict(), asdict(t)) for t in plain.trials()]
    assert all(r["status"] == "ok" for r in rows + ref), rows + ref
    by = {r["level_b1"]: r["max_error_mm"] for r in rows}
    ref_by = {r["level_b1"]: r["max_error_mm"] for r in ref}
    assert by[2.0] == pytest.approx(ref_by[0.0], rel=0.05, abs=2e-3)
    assert by[0.0] == pytest.approx(ref_by[-2.0], rel=0.15)  # not exactly: the plans differ by the 2 mm
    assert by[0.0] > 0.5  # a 2 mm model error costs the tip millimetres


def test_i_optimal_poses_predict_the_task_tip_best() -> None:
    """The I-optimal choice for a set of task joints has a lower predicted tip variance there, computed directly
    as trace(W (J^T J)^-1), than the D-optimal and the random choice of as many poses (the greedy's Woodbury
    update held to the direct inverse)."""
    from vgt7sim.calibration.identify import identifiability
    from vgt7sim.calibration.poses import _scaled_rows

    cand = candidate_poses(NOMINAL, 500, np.random.default_rng(21))
    task = candidate_poses(NOMINAL, 40, np.random.default_rng(22)) * 0.98 + 0.02 * NOMINAL.q_home
    x0 = pack(NOMINAL, np.eye(3), np.zeros(3))
    basis = identifiability(cand, x0, NOMINAL, noise=1.0).basis
    tips = _scaled_rows(task, NOMINAL, basis, robot_only=True)
    weight = np.einsum("mij,mik->jk", tips, tips) / len(tips)

    def predicted(idx):
        rows = _scaled_rows(cand[idx], NOMINAL, basis)
        return float(np.trace(weight @ np.linalg.inv(np.einsum("nij,nik->jk", rows, rows))))

    best = select_poses(cand, 30, NOMINAL, selection="i-optimal", task_joints=task)
    dopt = select_poses(cand, 30, NOMINAL, selection="d-optimal")
    rand = select_poses(cand, 30, NOMINAL, selection="random", rng=np.random.default_rng(3))
    assert predicted(best) < predicted(dopt) < predicted(rand)
