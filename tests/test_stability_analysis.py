"""The linear analysis of the sampled loop: each controller's linear model is what its step() computes; the loop's
matrices against a hand-built closed loop; the margins against python-control; the predictions against runs;
``vgt7sim analyze`` and the warning of ``vgt7sim run``."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from vgt7sim import DynamicsModel, Observation, Params, RunSpec, run
from vgt7sim.analysis.stability import analyze
from vgt7sim.control.base import HardwareInfo
from vgt7sim.errors import DivergenceError
from vgt7sim.hardware import DelayInfo, LagInfo
from vgt7sim.lti import joint_plant, linear_map, loop_systems, margins
from vgt7sim.sim.spec import make_controller

T = 1e-3


@pytest.mark.parametrize(("controller", "hardware"), [("cfc", "ideal"), ("dob", "ideal"), ("dob", "delay"),
                                                      ("dob-hw", "ideal"), ("dob-hw", "industrial"),
                                                      ("dob-hw", "budget")])
def test_a_controllers_linear_model_is_what_its_step_computes(controller, hardware) -> None:
    spec = RunSpec(case=2, controller=controller, hardware=hardware)
    model = DynamicsModel(Params.nominal())
    ctl = make_controller(spec, model, np.random.default_rng(0))
    lin = [ctl.linear_joint(j) for j in range(7)]
    q0 = Params.nominal().q_home
    zero = np.zeros(7)

    def obs(q, v):
        return Observation(t=0.0, q=q, qd=v, q_des=q0, qd_des=zero, qdd_des=zero, r_des=np.zeros(3))

    rng = np.random.default_rng(1)
    states = [np.zeros(x.states) for x in lin]
    ctl.step(obs(q0.copy(), zero))  # a first step at rest (its special case: no previous sample)
    for j in range(7):  # the linear models start from that step's state
        states[j] = lin[j].A @ states[j] + lin[j].B @ np.zeros(2)
    worst = 0.0
    for _ in range(40):
        dq, dv = rng.normal(0, 1e-9, 7), rng.normal(0, 1e-7, 7)  # small: no force limit reached
        q = q0 + dq
        action = ctl.step(obs(q, dv))
        assert not action.diagnostics.get("saturated", False)
        force = action.force
        v_used = dv
        if controller == "dob-hw":  # it evaluates C at its own velocity estimate
            v_used = ctl.estimate(1)
        terms = model.terms(q, v_used, check=False)
        u = np.linalg.solve(terms.mass_matrix, force - terms.bias)
        want = np.empty(7)
        for j in range(7):
            y = np.array([dq[j], dv[j]])
            want[j] = (lin[j].C @ states[j] + lin[j].D @ y)[0]
            states[j] = lin[j].A @ states[j] + lin[j].B @ y
        worst = max(worst, float(np.abs(u - want).max() / np.abs(want).max()))
    assert worst < 1e-4, worst  # (the rest: C(q, v) evaluated at the deviation, which the linear model leaves out)


def test_scm_is_analysed_at_its_fixed_gains_and_the_largest_of_its_search() -> None:
    report = analyze(RunSpec(case=2, controller="scm", hardware="delay"))
    assert {j.variant for j in report.joints} == {"fixed gains", "largest gains of the search"}
    cfc = analyze(RunSpec(case=2, controller="cfc", hardware="delay"))
    fixed = [j for j in report.joints if j.variant == "fixed gains"]
    assert [j.spectral_radius for j in fixed] == [j.spectral_radius for j in cfc.joints]


def test_the_closed_loop_of_cfc_is_the_hand_built_one() -> None:
    kp, kv = 900.0, 55.0
    ctl = linear_map(lambda x, y: (x, np.array([-kp * y[0] - kv * y[1]])), 0, 2)
    a, b = joint_plant(0.0, T)
    want = a - b @ np.array([[kp, kv]])
    a_cl, _ = loop_systems(ctl, HardwareInfo(), 0, T)
    np.testing.assert_allclose(a_cl, want, rtol=1e-12, atol=1e-15)
    # one period of delay: the state [q, v, u_prev]
    a_d, _ = loop_systems(ctl, HardwareInfo(parts=(DelayInfo(delay_periods=1),)), 0, T)
    want_d = np.block([[a, b], [-np.array([[kp, kv]]), np.zeros((1, 1))]])
    np.testing.assert_allclose(a_d, want_d, rtol=1e-12, atol=1e-15)
    # the sub-stepped plant composed from the parts: the response of semi-implicit Euler to a period of unit
    # acceleration, (1 + 1/n) T^2 / 2 and T (the open loop of a controller that commands nothing)
    zero = linear_map(lambda x, y: (x, np.zeros(1)), 0, 2)
    _, plant = loop_systems(zero, HardwareInfo(), 0, T, substeps=10)
    np.testing.assert_allclose(plant.B[:, 0], [0.55 * T * T, T], rtol=1e-12)
    np.testing.assert_allclose(plant.A, a, rtol=1e-12)


def _sub_stepped_reference(tau: float, period: float, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """The joint and its drive lag in closed form, sub-step by sub-step (the formula the analysis had before the
    parts linearised themselves): states [q, v, f], the lag's force at each sub-step's start applied."""
    h = period / substeps
    r = math.exp(-h / tau)
    a_s = np.array([[1.0, h, h * h], [0.0, 1.0, h], [0.0, 0.0, r]])
    b_s = np.array([[0.0], [0.0], [1.0 - r]])
    a, b = np.eye(3), np.zeros((3, 1))
    for _ in range(substeps):
        a, b = a_s @ a, a_s @ b + b_s
    return a, b


@pytest.mark.parametrize("bandwidth", [100.0, 300.0, 2000.0])
def test_the_lag_part_composed_in_sub_steps_is_the_closed_form_joint(bandwidth) -> None:
    """The force lag's own linear model (LagInfo.linearize, per sub-step), composed with the sub-stepped joint, is
    the closed-form sub-stepped joint with its lag: the same eigenvalues and the same response to a command."""
    zero = linear_map(lambda x, y: (x, np.zeros(1)), 0, 2)
    tau = 1.0 / (2 * math.pi * bandwidth)
    info = HardwareInfo(parts=(LagInfo(lag_time_constant=(tau,) * 7),))
    _, plant = loop_systems(zero, info, 0, T, substeps=10)
    a, b = _sub_stepped_reference(tau, T, 10)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(plant.A)), np.sort_complex(np.linalg.eigvals(a)),
                               rtol=1e-12, atol=1e-14)
    # the states are [q, v, f] in both: the same matrices
    np.testing.assert_allclose(plant.A, a, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(plant.B, b, rtol=1e-12, atol=1e-18)


def test_the_margins_agree_with_python_control() -> None:
    control = pytest.importorskip("control")
    assert hasattr(control, "margin"), f"'control' is not python-control here: {control!r}"  # (a test extra)
    for hardware in ("delay", "industrial"):
        spec = RunSpec(case=2, controller="cfc", hardware=hardware)
        ctl = make_controller(spec, DynamicsModel(Params.nominal()), np.random.default_rng(0))
        info = spec.resolved.hardware.info()
        _, ol = loop_systems(ctl.linear_joint(0), info, 0, T)
        gm, pm, fc = margins(ol, T, points=20000)
        sys_ = control.ss(ol.A, ol.B, -ol.C, -ol.D, T)  # L = -G
        ref_gm, ref_pm, _, ref_wc = control.margin(sys_)
        assert gm == pytest.approx(20 * math.log10(ref_gm), abs=0.05)
        assert pm == pytest.approx(ref_pm, abs=0.1)
        assert fc == pytest.approx(ref_wc / (2 * math.pi), rel=2e-3)


@pytest.mark.parametrize(("controller", "hardware", "stable"), [("dob", "ideal", True), ("dob", "delay", False),
                                                                ("cfc", "industrial", True), ("dob-hw", "budget", True)])
def test_the_prediction_holds_in_the_run(controller, hardware, stable) -> None:
    spec = RunSpec(case=2, controller=controller, hardware=hardware, forces=True, duration=0.6)
    report = analyze(spec)
    assert report.stable is stable
    if stable:
        run(spec)
    else:
        with pytest.raises(DivergenceError):
            run(spec)


def test_cfc_under_budget_hardware_grows_at_the_predicted_frequency() -> None:
    # the "growing 73 Hz force oscillation, capped by the limit": the analysis, which leaves the limits out,
    # puts the critical mode there; the run's commanded force oscillates at it
    report = analyze(RunSpec(case=2, controller="cfc", hardware="budget"))
    assert report.stable is False
    w = report.worst
    r = run(RunSpec(case=2, controller="cfc", hardware="budget", forces=True, duration=1.5))
    x = r.series["force_cmd"][500:, w.joint]
    x = x - np.convolve(x, np.ones(25) / 25, mode="same")  # the path's slow force out
    spectrum = np.abs(np.fft.rfft(x[20:-20] * np.hanning(len(x) - 40), 16384))
    f = np.fft.rfftfreq(16384, T)
    band = f > 20
    peak = f[band][np.argmax(spectrum[band])]
    assert peak == pytest.approx(w.critical_hz, rel=0.10)
    assert r.series["at_limit"].any()


def test_vgt7sim_analyze_prints_the_table_and_exits_3_when_unstable(tmp_path) -> None:
    out = subprocess.run([sys.executable, "-m", "vgt7sim", "analyze", "--controller", "dob", "--hardware", "delay",
                          "--json", str(tmp_path / "a.json")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 3, out.stderr
    assert "| dob | delay | **no** |" in out.stdout
    assert "dob on delay: UNSTABLE (spectral radius" in out.stdout
    assert (tmp_path / "a.json").exists()
    ok = subprocess.run([sys.executable, "-m", "vgt7sim", "analyze", "--controller", "dob-hw", "--hardware",
                         "industrial"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and "dob-hw on industrial: stable" in ok.stdout


def test_vgt7sim_run_warns_before_an_unstable_combination(tmp_path) -> None:
    out = subprocess.run([sys.executable, "-m", "vgt7sim", "run", "--case", "2", "--controller", "dob", "--hardware",
                          "delay", "--duration", "0.01", "--no-figures", "--workers", "1", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = [x for x in out.stderr.splitlines() if x.startswith("warning: the linear analysis calls this loop unstable")]
    assert len(lines) == 1 and "dob on delay: UNSTABLE" in lines[0]
    quiet = subprocess.run([sys.executable, "-m", "vgt7sim", "run", "--case", "2", "--controller", "cfc", "--duration",
                            "0.01", "--no-figures", "--workers", "1", "--out", str(tmp_path / "b")],
                           capture_output=True, text=True, timeout=300)
    assert quiet.returncode == 0 and "warning: the linear analysis" not in quiet.stderr


def test_the_friction_coupling_decides_where_the_joints_alone_are_wrong() -> None:
    """dob-hw at 60 Hz under two periods of delay with a true velocity: each joint alone is stable (0.74), but the
    legs' viscous friction, which the force compensates at a velocity two periods old, couples them into an
    unstable loop (1.06); the run diverges."""
    from vgt7sim import ComputationDelay, Encoders, Hardware

    hw = Hardware(name="delay2", sensor=Encoders(), actuator=ComputationDelay(2))
    spec = RunSpec(case=2, controller="dob-hw", hardware=hw, forces=True, duration=1.0,
                   controller_options={"natural_frequency_hz": 60.0})
    report = analyze(spec)
    assert report.worst.spectral_radius < 0.8  # the joints alone
    assert report.stable is False and report.critical[0] > 1.03  # coupled
    with pytest.raises(DivergenceError):
        run(spec)
    slower = analyze(RunSpec(case=2, controller="dob-hw", hardware=hw))  # its own design rule picks 40 Hz
    assert slower.stable is True
