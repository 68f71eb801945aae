"""Dynamic identification of the drives and the payload: the regressor against the model with the drive in it, the
excitation's derivatives against finite differences, exact recovery from the model's own forces (through the delay
alignment and the filters), identifiability, the parameter file, the command line, and the plant itself."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import Params, RunSpec
from vgt7sim.calibration import load_model_drive, load_model_params, write_calibration
from vgt7sim.calibration.drive_fit import (
    PARAMETER_NAMES,
    STICTION_SPEED,
    applied_force,
    fit,
    payload_offset,
    prepare,
    regressor,
    scaled_svd,
)
from vgt7sim.calibration.drive_procedure import choose_excitation, identify_drive, random_drive_robot
from vgt7sim.calibration.excitation import MARGIN, random_excitation
from vgt7sim.errors import CalibrationError
from vgt7sim.hardware import Drive, load_hardware
from vgt7sim.model.dynamics import DriveModel, DynamicsModel
from vgt7sim.params import Payload

NOMINAL = Params.nominal()
THETA = np.concatenate(([2.0, 1.0, 3.0, 0.5, 5.0, 2.0, 4e-3], [20.0, 10.0, 30.0, 5.0, 1.0, 15.0, 0.01],
                        [10.0, 20.0, 15.0, 5.0, 25.0, 12.0, 0.05], [0.3]))


def _truth_model(theta: np.ndarray) -> DynamicsModel:
    params = NOMINAL.replace(payload=Payload(theta[21], payload_offset(NOMINAL)))
    return DynamicsModel(params, "full", drive=DriveModel(inertia=theta[:7], viscous=theta[7:14],
                                                          coulomb=theta[14:21]))


def _motion(seed: int = 1, duration: float = 8.0, rate: float = 1000.0):
    exc = random_excitation(NOMINAL, np.random.default_rng(seed), duration=duration)
    t = np.arange(int(duration * rate) + 1) / rate
    return t, *exc.sample(t)


def test_regressor_is_the_model_with_its_drive_and_payload():
    t, q, qd, qdd = _motion()
    idx = np.linspace(0, len(t) - 1, 40).astype(int)
    y, f0 = regressor(NOMINAL, q[idx], qd[idx], qdd[idx])
    expected = _truth_model(THETA).inverse(q[idx], qd[idx], qdd[idx], check=False)
    assert np.abs(np.einsum("nij,j->ni", y, THETA) + f0 - expected).max() < 1e-9 * np.abs(expected).max()
    assert np.abs(f0 - DynamicsModel(NOMINAL, "full").inverse(q[idx], qd[idx], qdd[idx], check=False)).max() < 1e-12


def test_excitation_derivatives_limits_and_rest():
    exc = random_excitation(NOMINAL, np.random.default_rng(3), duration=10.0)
    t = np.linspace(0.0, 10.0, 20001)
    q, qd, qdd = exc.sample(t)
    h = t[1] - t[0]
    # central differences, away from the ramps' ends (where the jerk steps: the acceleration is continuous there)
    inner = (np.abs(t - exc.ramp) > 2 * h) & (np.abs(t - (exc.duration - exc.ramp)) > 2 * h)
    inner[[0, -1]] = False
    assert np.abs(np.gradient(q, h, axis=0) - qd)[inner].max() < 1e-5 * np.abs(qd).max()
    assert np.abs(np.gradient(qd, h, axis=0) - qdd)[inner].max() < 1e-5 * np.abs(qdd).max()
    assert np.abs(np.diff(qdd, axis=0)).max() < 20 * h * np.abs(qdd).max() / exc.ramp  # no step in it
    assert np.allclose(q[[0, -1]], NOMINAL.q_home) and np.abs(qd[[0, -1]]).max() < 1e-12
    inner = NOMINAL.lower + MARGIN * (NOMINAL.upper - NOMINAL.lower) - 1e-12
    assert (q >= inner).all() and (q <= NOMINAL.upper - MARGIN * (NOMINAL.upper - NOMINAL.lower) + 1e-12).all()


def test_fit_recovers_the_model_through_the_delay_and_the_filters():
    t, q, qd, qdd = _motion(duration=12.0)
    applied = _truth_model(THETA).inverse(q, qd, qdd, check=False)
    delay = np.array([2.5e-3] * 6 + [1.5e-3])
    command = np.stack([np.interp(t + delay[j], t, applied[:, j]) for j in range(7)], axis=1)  # it leads
    found = fit(NOMINAL, *prepare(t, q, command, delay=delay), rate_hz=1000.0)
    rel = np.abs(found.values / THETA - 1.0)
    assert rel[:7].max() < 0.02 and rel[14:21].max() < 0.005 and rel[21] < 0.005, dict(zip(PARAMETER_NAMES, rel, strict=True))
    assert found.condition_number < 50
    wrong = fit(NOMINAL, *prepare(t, q, command, delay=0.0), rate_hz=1000.0)  # a delay not aligned biases it
    assert np.abs(wrong.values[7:14] / THETA[7:14] - 1.0).max() > 3 * rel[7:14].max()


def test_applied_force_is_what_the_plant_applies():
    """The declared actuator (industrial's delay, 300 Hz lag and 200 N limit, saturated often) as the fit models it,
    against the force the plant records in each period, the two periods about each sample averaged."""
    from conftest import loud_commands

    from vgt7sim.lti import hardware_model

    commands, applied, substeps = loud_commands("industrial")
    info = load_hardware("industrial").info()
    model = applied_force(commands, hardware_model(info, 1e-3, substeps), substeps=substeps, limit=info.force_limit)
    centred = 0.5 * (applied[:-1] + applied[1:])
    assert (np.abs(applied[:, :6]) >= 199.999).any()  # the limit binds
    np.testing.assert_allclose(model[1:], centred, rtol=0, atol=1e-9)


def test_clipped_commands_are_left_out():
    """A limit the hardware declares: where the command was beyond it the plant got the limit, not the command."""
    t, q, qd, qdd = _motion(duration=12.0)
    applied = _truth_model(THETA).inverse(q, qd, qdd, check=False)
    limit = np.percentile(np.abs(applied), 80, axis=0)
    command = applied * np.where(np.abs(applied) > limit, 1.5, 1.0)  # the controller asked for more than it got
    clipped = np.abs(command) >= limit
    found = fit(NOMINAL, *prepare(t, q, command, delay=0.0, clipped=clipped), rate_hz=1000.0)
    assert np.abs(found.values[:7] / THETA[:7] - 1.0).max() < 0.05  # a fifth of the rows (and their guards) gone
    blind = fit(NOMINAL, *prepare(t, q, command, delay=0.0), rate_hz=1000.0)
    assert np.abs(blind.values[:7] / THETA[:7] - 1.0).max() > 0.1


def test_rows_of_slow_joints_are_dropped_and_a_still_joint_is_named():
    _, q, qd, qdd = _motion()
    q[:, 2], qd[:, 2], qdd[:, 2] = q[0, 2], 0.0, 0.0
    y, _ = regressor(NOMINAL, q, qd, qdd)
    with pytest.raises(CalibrationError, match="inertia_p1"):
        scaled_svd(y.reshape(-1, 22))
    with pytest.raises(CalibrationError, match="faster than"):
        fit(NOMINAL, q[:300], qd[:300] * 0 + 0.5 * STICTION_SPEED, qdd[:300], np.zeros((300, 7)), rate_hz=1000.0)


def test_the_chosen_excitation_has_the_least_condition_number():
    exc, conds = choose_excitation(NOMINAL, np.random.default_rng(5), candidates=4, duration=6.0)
    from vgt7sim.calibration.drive_fit import condition_number

    t = np.arange(0.0, 6.0, 0.01)
    assert len(conds) == 4 and condition_number(NOMINAL, *exc.sample(t)) == pytest.approx(min(conds), rel=1e-12)


def test_parameter_file_round_trip_and_bad_drive(tmp_path):
    drive = Drive(reflected_inertia=THETA[:7], viscous=THETA[7:14], coulomb=THETA[14:21])
    params = NOMINAL.replace(payload=Payload(0.3, payload_offset(NOMINAL)))
    path = write_calibration(tmp_path / "id.toml", params, drive=drive)
    back = load_model_drive(path)
    for key in ("reflected_inertia", "viscous", "coulomb"):
        np.testing.assert_array_equal(getattr(back, key), getattr(drive, key))
    assert load_model_params(path).payload.mass == 0.3
    assert load_model_drive(write_calibration(tmp_path / "geo.toml", NOMINAL)) is None
    text = path.read_text().replace("coulomb = [10.0", "coulomb = [-10.0")
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(CalibrationError, match="coulomb"):
        load_model_drive(tmp_path / "bad.toml")


def test_identify_on_the_plant_finds_the_drive_and_payload():
    """The plant (MuJoCo's armature, frictionloss and damping behind industrial's delay, lag and encoders) against
    the truth: an excitation of 10 s."""
    hw = load_hardware("industrial")
    drive = Drive(reflected_inertia=[2.0, 1.0, 3.0, 0.5, 5.0, 2.0, 4e-3], viscous=[20, 10, 30, 5, 0, 15, 0.01],
                  coulomb=[10, 20, 15, 5, 25, 12, 0.05])
    plant = NOMINAL.replace(payload=Payload(0.3, payload_offset(NOMINAL)))
    r = identify_drive(plant, hw.with_part(None, drive), duration=10.0, candidates=2)
    assert np.abs(r.fit.field("inertia") / drive.reflected_inertia - 1.0).max() < 0.05
    assert np.abs(r.fit.field("coulomb") / drive.coulomb - 1.0).max() < 0.01
    assert np.abs(r.fit.field("viscous") - drive.viscous)[:6].max() < 1.0
    assert abs(r.fit.payload_mass - 0.3) < 0.003


def test_random_drive_robot_is_seeded_and_inside_its_draws():
    a = random_drive_robot(np.random.default_rng(4))
    b = random_drive_robot(np.random.default_rng(4))
    np.testing.assert_array_equal(a[2]["inertia"], b[2]["inertia"])
    assert (0.5 <= a[2]["inertia"][:6]).all() and (a[2]["inertia"][:6] <= 10).all()
    np.testing.assert_array_equal(a[1].find(Drive).coulomb, a[2]["coulomb"])
    assert a[0].payload.mass == a[2]["payload_mass"]


def test_model_params_with_a_drive_tells_the_controller(tmp_path):
    from argparse import Namespace

    from vgt7sim.cli.robot import robot_fields
    from vgt7sim.sim.spec import controller_model

    drive = Drive(reflected_inertia=THETA[:7], viscous=THETA[7:14], coulomb=THETA[14:21])
    path = write_calibration(tmp_path / "id.toml", NOMINAL, drive=drive)
    fields = robot_fields(Namespace(model_params=str(path), plant=["drive_inertia=2"], hardware="industrial"))
    model = controller_model(RunSpec(case=2, **fields))
    np.testing.assert_array_equal(model.drive.inertia, THETA[:7])
    told = robot_fields(Namespace(model_params=None, plant=["drive_inertia=2"], hardware="industrial"))
    assert controller_model(RunSpec(case=2, **told)).drive is None  # the robot as built is not what it is told


def test_identify_cli_errors(capsys, tmp_path):
    from tests.conftest import cli_error
    from vgt7sim.cli import main

    assert "--duration" in cli_error(main, ["identify", "--duration", "2", "--out", str(tmp_path / "a.toml")], capsys)
    assert "not both" in cli_error(main, ["identify", "--random-robot", "1", "--plant", "drive_inertia=1", "--out",
                                          str(tmp_path / "a.toml")], capsys)
    assert "--cutoff" in cli_error(main, ["identify", "--cutoff", "nan", "--out", str(tmp_path / "a.toml")], capsys)
    assert "--candidates" in cli_error(main, ["identify", "--candidates", "0", "--out", str(tmp_path / "a.toml")],
                                       capsys)
    assert "drive_inertia" in cli_error(main, ["identify", "--plant", "drive_inertia=-1", "--out",
                                               str(tmp_path / "a.toml")], capsys)
    assert "--random-robot" in cli_error(main, ["identify", "--random-robot", "-1", "--out", str(tmp_path / "a.toml")],
                                         capsys)
    assert not (tmp_path / "a.toml").exists()


def test_a_study_tells_its_trials_the_drive_of_its_model_file(tmp_path) -> None:
    """A study file's model_params with a [drive] (vgt7sim identify): each trial's controller is told that drive, as
    vgt7sim run --model-params tells it."""
    from vgt7sim import run as run_spec
    from vgt7sim import summarize
    from vgt7sim.studies.runner import run_trial
    from vgt7sim.studies.spec import Study

    drive = Drive(reflected_inertia=[1.5] * 6 + [0.0])
    path = write_calibration(tmp_path / "id.toml", NOMINAL, drive=drive)
    study = Study(kind="sweep", case=2, controllers=("dob-hw",), forces=True, perturb="plant", seed=0, duration=0.3,
                  factor="drive_inertia", levels=(1.5,), name="told", hardware="industrial", model_params=str(path))
    row = run_trial(study.as_dict(), next(iter(study.trials())).__dict__)
    hw = load_hardware("industrial")
    plant = hw.with_part(None, Drive(reflected_inertia=[1.5] * 6 + [0.0]))
    direct = summarize(run_spec(RunSpec(case=2, controller="dob-hw", forces=True, duration=0.3, hardware=plant,
                                        controller_hardware=hw.with_part(None, drive))))
    blind = summarize(run_spec(RunSpec(case=2, controller="dob-hw", forces=True, duration=0.3, hardware=plant,
                                       controller_hardware=hw)))
    assert row["status"] == "ok" and row["max_error_mm"] == direct["max_error_mm"] != blind["max_error_mm"]


def test_the_correlation_time_of_an_ar1_series_is_its_known_value() -> None:
    """AR(1) residuals of coefficient phi: integrated correlation time (1 + phi) / (1 - phi) (19 at 0.9)."""
    from vgt7sim.calibration.drive_fit import correlation_time

    rng = np.random.default_rng(0)
    phi, n = 0.9, 200000
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    for k in range(1, n):
        x[k] = phi * x[k - 1] + e[k]
    assert correlation_time(x, np.zeros(n, dtype=int)) == pytest.approx((1 + phi) / (1 - phi), rel=0.1)
    assert correlation_time(rng.standard_normal(n), np.zeros(n, dtype=int)) == pytest.approx(1.0, abs=0.05)


def test_standard_deviations_scaled_by_the_correlation_time_match_the_spread_of_estimates() -> None:
    """Least squares on low-passed (correlated) residuals: the naive standard deviation is sqrt(tau) too small; the
    scaled one matches the spread of 300 repeated fits (the identification's +-1 sd, fit())."""
    from scipy.signal import butter, sosfiltfilt

    from vgt7sim.calibration.drive_fit import correlation_time

    rng = np.random.default_rng(1)
    n = 4000
    t = np.arange(n) * 1e-3
    a = np.stack([np.sin(2 * np.pi * 0.7 * t), np.cos(2 * np.pi * 1.3 * t), np.ones(n)], axis=1)
    sos = butter(4, 8.0, fs=1000.0, output="sos")
    estimates, predicted = [], []
    for _ in range(300):
        noise = sosfiltfilt(sos, rng.standard_normal(n))
        y = a @ np.array([1.0, -2.0, 0.5]) + noise
        x, *_ = np.linalg.lstsq(a, y, rcond=None)
        resid = y - a @ x
        s2 = np.mean(resid**2)
        cov = np.linalg.inv(a.T @ a) * s2 * correlation_time(resid, np.zeros(n, dtype=int))
        estimates.append(x)
        predicted.append(np.sqrt(np.diag(cov)))
    spread, sd = np.std(estimates, axis=0), np.mean(predicted, axis=0)
    np.testing.assert_allclose(sd, spread, rtol=0.3)


def test_a_stage_the_identification_does_not_model_is_refused() -> None:
    """A user's DC motor clips the force by a rule the fit does not model: identify says so instead of fitting its
    clipping as hundreds of kilograms of inertia."""
    from pathlib import Path

    from vgt7sim.calibration.drive_procedure import identify_drive
    from vgt7sim.errors import CalibrationError

    toml = Path(__file__).resolve().parents[2] / "examples" / "hardware" / "dc_motor.toml"
    with pytest.raises(CalibrationError, match="dc-motor changes the force applied"):
        identify_drive(None, str(toml), duration=2.0, candidates=1)


def test_a_sensor_the_fit_does_not_model_is_refused() -> None:
    """Hostile round 5: the backlash encoders were accepted and their dead band fitted as the drive's dynamics."""
    from pathlib import Path

    from vgt7sim.calibration.drive_procedure import identify_drive
    from vgt7sim.errors import CalibrationError

    toml = Path(__file__).resolve().parents[2] / "examples" / "hardware" / "backlash.toml"
    with pytest.raises(CalibrationError, match="sensor backlash-encoders reads the joints in a way the identification"):
        identify_drive(None, str(toml), duration=2.0, candidates=1)
