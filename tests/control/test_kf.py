"""dob-kf, dob-hw with a Kalman filter designed from the task's declared forces: its noise model is the task's white
force and tool-force drift through M^-1 J^T, its gain is the steady-state Kalman gain (python-control's dlqe the
reference), it carries the declared cutting force, and in a run its estimate beats the counts and their difference
while its command stays off its limit where dob-hw's does not."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import DynamicsModel, Params, RunSpec, run, summarize
from vgt7sim.control.base import TaskForces
from vgt7sim.control.kf import TaskNoiseObserverControl
from vgt7sim.lti import joint_plant
from vgt7sim.sim.spec import controller_model, make_controller

PERIOD = 1e-3


def _controller(hardware: str = "budget", forces: bool = True, **options) -> TaskNoiseObserverControl:
    spec = RunSpec(case=2, controller="dob-kf", hardware=hardware, forces=forces, controller_options=options)
    return make_controller(spec, controller_model(spec), np.random.default_rng(0))


def test_it_is_told_the_tasks_declared_forces() -> None:
    ctl = _controller()
    assert ctl.setup.task_forces == TaskForces((25.0 / 3,) * 3, 20.0)  # eq 16: eta = 5 N, F0 = 20 N
    assert _controller(forces=False).setup.task_forces is None


def test_its_noise_model_is_the_tasks_force_through_the_mass() -> None:
    ctl = _controller(acceleration_noise=0.1, disturbance_drift=0.02, tool_force_drift=3.0)
    model = DynamicsModel(Params.nominal())
    q = Params.nominal().q_home
    mj = np.linalg.solve(model.mass_matrix(q), model.tip_force_map(q))  # M^-1 J^T (7, 3)
    white = np.sqrt(np.diag(mj @ np.diag([25.0 / 3] * 3) @ mj.T) + 0.1**2)
    drift = np.sqrt(np.diag(9.0 * mj @ mj.T) + 0.02**2)
    got_white, got_drift = ctl.joint_noise()
    np.testing.assert_allclose(got_white, white, rtol=1e-12)
    np.testing.assert_allclose(got_drift, drift, rtol=1e-12)
    # the legs of module 2 are lighter at the tip than module 1's: more of the white force's acceleration
    assert got_white[3] > 3 * got_white[0]
    # no declared force: the floors alone
    w0, d0 = _controller(forces=False, acceleration_noise=0.1, disturbance_drift=0.02).joint_noise()
    np.testing.assert_allclose(w0, 0.1, rtol=1e-15)
    np.testing.assert_allclose(d0, 0.02, rtol=1e-15)


def test_its_filter_is_the_steady_state_kalman_filter_of_python_control() -> None:
    control = pytest.importorskip("control")
    ctl = _controller()
    hw = ctl.setup.hardware
    white, drift = ctl.joint_noise()
    for g in ctl.groups:
        j = int(g.joints[0])
        a, _ = joint_plant(float(hw.lag_time_constant[j]), PERIOD, disturbance=True)
        n = a.shape[0]
        gw = np.zeros(n)
        gw[:2] = [PERIOD**2 / 2, PERIOD]  # one period of white acceleration
        gd = np.zeros(n)
        gd[-1] = 1.0  # the disturbance's drift
        qn = white[j] ** 2 * np.outer(gw, gw) + drift[j] ** 2 * np.outer(gd, gd)
        rn = np.array([[max(hw.position_variance[j], 1e-14)]])
        c = np.eye(n)[:1]
        gain, _, _ = control.dlqe(a, np.eye(n), c, qn, rn)  # predictor form: A times the current form's gain
        np.testing.assert_allclose(a @ g.L, gain, rtol=1e-9, atol=1e-9 * np.abs(gain).max())


def test_it_carries_the_declared_cutting_force() -> None:
    ctl = _controller()
    model = DynamicsModel(Params.nominal())
    q = Params.nominal().q_home
    jac = np.swapaxes(model.tip_force_map(q), 0, 1)  # J (3, 7)
    qd = np.linalg.pinv(jac) @ np.array([0.02, -0.01, 0.005])  # a planned tip speed of 23 mm/s
    obs = type("Obs", (), {"qd_des": qd})()
    v = jac @ qd
    f_tool = -20.0 * v / np.linalg.norm(v)
    # the force the actuators add to carry the tool's -F0 V/|V|: the inverse dynamics' part of it
    carried = model.inverse(q, np.zeros(7), np.zeros(7), f_tool) - model.inverse(q, np.zeros(7), np.zeros(7))
    np.testing.assert_allclose(ctl.expected_tool_force(obs, q), carried, rtol=1e-10, atol=1e-10)
    # ramped in from rest: at a fifth of the cutting speed, a fifth of it
    slow = type("Obs", (), {"qd_des": qd * (0.2 * 5e-3 / np.linalg.norm(v))})()
    np.testing.assert_allclose(ctl.expected_tool_force(slow, q), 0.2 * carried, rtol=1e-9, atol=1e-10)
    assert _controller(cutting_speed=0.0).expected_tool_force(obs, q) is None


def test_in_a_run_it_estimates_better_than_it_measures_and_stays_off_its_limit() -> None:
    spec = RunSpec(case=2, controller="dob-kf", forces=True, hardware="budget", duration=1.0)
    r = run(spec)
    s = r.series
    k = slice(5, -1)  # past the first periods (the filter starts from the first count); the last row is no period
    q, qd = s["q"][k], s["qd"][k]
    pos_err = np.abs(s["position_estimate"][k] - q)[:, :6]
    assert pos_err.max() < 1e-6  # within a count of the legs' 1 um encoders (measured 0.83 um)
    est = np.sqrt(((s["velocity_estimate"][k] - qd) ** 2).mean(axis=0))
    diff = np.sqrt(((s["qd_meas"][k] - qd) ** 2).mean(axis=0))
    # the legs: better than the differenced counts on the whole (measured 0.40-0.99 against 0.49-1.06 mm/s), none
    # more than 10 % worse (leg 6: 0.59 against 0.55): the white force's kick each period bounds any estimate
    assert est[:6].mean() < 0.95 * diff[:6].mean() and (est[:6] < 1.1 * diff[:6]).all(), (est, diff)
    assert est[6] < 0.2 * diff[6]  # the twist's coarse counts: measured 3.2 against 28 mrad/s
    clip = summarize(r)["hardware"]["command_clip_fraction_any"]
    hw = summarize(run(RunSpec(case=2, controller="dob-hw", forces=True, hardware="budget", duration=1.0)))
    assert clip < 0.3 * hw["hardware"]["command_clip_fraction_any"]  # measured 9.9 % against 52.8 %
    assert summarize(r)["max_error_mm"] < hw["max_error_mm"]  # measured 30.8 against 47.9 um


def test_it_saturates_for_a_stretch_and_recovers_without_winding_up() -> None:
    # legs limited to 90 N: Case 2 with forces asks for more at its start; the command is clipped at the limit the
    # controller is told of, and the clipped acceleration is what its filter remembers as applied
    from vgt7sim import ActuatorChain, ComputationDelay, ForceLag, ForceLimit, Hardware

    tight = Hardware(name="tight", actuator=ActuatorChain((ComputationDelay(1), ForceLimit(np.array([90.0] * 6 + [20.0])),
                                                           ForceLag(300.0))))
    s = run(RunSpec(case=2, controller="dob-kf", forces=True, hardware=tight, duration=0.6)).series
    assert np.abs(s["force_cmd"][:, :6]).max() <= 90.0 + 1e-9
    sat = s["saturated"][:-1]
    assert sat[s["t"][:-1] < 0.1].mean() > 0.1  # a stretch at the limit at the start (measured 54 % of its first 0.1 s)
    late = s["t"] > 0.3
    assert s["err"][late].max() < 30e-6, s["err"][late].max()  # and it recovers without an overshoot (measured 19 um)
