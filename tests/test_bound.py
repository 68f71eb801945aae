"""The minimum-variance bound (:mod:`vgt7sim.analysis.bound`): computed two ways that could disagree, held to a Monte
Carlo of its own loop, to the parts' order, and to runs that must not beat it."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as scipy_linalg

from vgt7sim import RunSpec, run, summarize
from vgt7sim.analysis.bound import (
    Instant,
    bound,
    dual_bound,
    lqg_cost,
    markov_bound,
    problem,
    statistics_of,
)
from vgt7sim.errors import ParameterError
from vgt7sim.lti import dare, filter_covariance, sampled_plant
from vgt7sim.lti.riccati import _doubling
from vgt7sim.lti.variance import single_joint_bound
from vgt7sim.tasks.forces import CuttingForce, ExternalForces

PERIOD = 1e-3
TAU_300HZ = 1.0 / (2.0 * math.pi * 300.0)


def _one_joint(delay: int, tau: float, friction: float, substeps: int | None = None) -> Instant:
    """Seven decoupled unit joints of which the tip sees the first alone, white acceleration on it of variance 1."""
    jac = np.zeros((3, 7))
    jac[0, 0] = 1.0
    sys = sampled_plant(np.eye(7), jac, friction * np.eye(7), np.full(7, tau), PERIOD, delay, substeps)
    w = np.zeros((7, 7))
    w[0, 0] = 1.0
    return Instant(0.0, {"delay": sys}, w, {"delay": filter_covariance(sys, w, np.zeros((7, 7)))})


@pytest.mark.parametrize("tau", [0.0, TAU_300HZ, 3 * TAU_300HZ])
@pytest.mark.parametrize("delay", [0, 1, 2])
@pytest.mark.parametrize("friction", [0.0, 300.0])
def test_the_closed_form_of_one_joint_against_the_riccati_equation(tau: float, delay: int, friction: float) -> None:
    """A double integrator with friction, delay, lag and white force: the closed form (the all-pass projection of
    the sampling zero outside the circle) against the bound's Riccati/Lyapunov computation, to 1e-6."""
    closed = single_joint_bound(PERIOD, delay, tau, friction)
    value, _, _ = dual_bound([_one_joint(delay, tau, friction)], "delay", np.full(7, np.inf))
    assert value == pytest.approx(closed, rel=1e-6)
    if tau > 0:  # the lag's zero outside the circle costs more than the first D + 1 terms of the response
        assert closed > 1.3 * markov_bound([_one_joint(delay, tau, friction)], "delay")


def test_the_closed_form_without_a_lag_is_the_sum_of_the_first_responses() -> None:
    """No lag, no friction: ``T^4 sum_(j <= D) (j + 1/2)^2`` per unit variance (the held acceleration of period k - j
    moves q at k + 1 by ``T^2 (j + 1/2)``)."""
    for delay in range(4):
        assert single_joint_bound(PERIOD, delay, 0.0) == pytest.approx(
            PERIOD**4 * sum((j + 0.5) ** 2 for j in range(delay + 1)), rel=1e-12)


def test_the_bound_against_a_monte_carlo_of_its_own_loop() -> None:
    """One instant of Case 2 under industrial, the LQG at the bound's own force weight, simulated (uniform white
    force, counts' uniform error): its RMS tip error is the Lyapunov equation's to 3 %."""
    from vgt7sim.analysis.bound import instant_at, plant_model
    from vgt7sim.sim.run import plan_run

    spec = RunSpec(case=2, hardware="industrial", forces=True)
    plan = plan_run(spec)
    info = spec.resolved.hardware.info()
    inst = instant_at(plant_model(spec), plan, 2000, statistics_of(spec), info, PERIOD, spec.settings.substeps)
    sys, (_, gain, _) = inst.systems["sensor"], inst.filters["sensor"]
    budget = np.array([250.0] * 6 + [20.0]) ** 2
    _, lam, _ = dual_bound([inst], "sensor", budget)
    r = lam * sys.mass.T @ np.diag(1.0 / budget) @ sys.mass
    tip, _, k = lqg_cost(sys, inst.w, inst.filters["sensor"], r)
    rng = np.random.default_rng(3)
    jac = sys.Cz[:, :7] / PERIOD**2  # the tip's J (Cz is J on the joints in units of T^2)
    res = np.asarray(info.resolution) / PERIOD**2
    x = np.zeros(sys.A.shape[0])
    est = np.zeros_like(x)
    errs = []
    for step in range(60000):
        w = rng.uniform(-5.0, 5.0, 3)
        y = sys.C @ x + rng.uniform(-0.5, 0.5, 7) * res
        est = est + gain @ (y - sys.C @ est)
        u = -k @ est
        x = sys.A @ x + sys.B @ u + sys.G @ np.linalg.solve(sys.mass, jac.T @ w)
        est = sys.A @ est + sys.B @ u
        if step > 2000:
            errs.append(float(np.sum((sys.Cz @ x) ** 2)))
    assert math.sqrt(np.mean(errs)) == pytest.approx(math.sqrt(tip), rel=0.03)


#: Case 2 with forces, dob-hw under industrial: the bound two tests below take (computed once per worker)
INDUSTRIAL = RunSpec(case=2, controller="dob-hw", hardware="industrial", forces=True, seed=0)


@pytest.fixture(scope="module")
def industrial_bound():
    return bound(INDUSTRIAL, points=3)


def sensor_part(spec: RunSpec, points: int) -> float:
    """``bound(spec, points).rms_um``: its sensor part alone (the other parts cost six times more;
    tests/test_findings5.py holds the two equal)."""
    *_, instants, budget = problem(spec, points, None)
    return math.sqrt(dual_bound(instants, "sensor", budget)[0]) * 1e6


@pytest.mark.xdist_group("industrial-bound-3")
def test_each_element_of_the_hardware_raises_the_bound(industrial_bound) -> None:
    """Sampling < + lag < + delay < + sensor; the plant's sub-steps move a joint more than the exact plant; the
    force budget and the plan's instants are reported."""
    b = industrial_bound
    p = b.parts_um
    assert p["sampling"] < p["lag"] < p["delay"] < p["sensor"] == b.rms_um
    assert b.exact_um < b.rms_um < 1.05 * b.exact_um
    assert b.points == 5 and b.force_budget_N[0] > 200.0  # 3 instants cruising, 2 near the stops
    # the estimate of the largest error: half the reversal over the blind time (1 + D) T on the lightest direction
    assert b.max_estimate_um == pytest.approx(0.5 * 20.0 / b.apparent_mass_kg * (2 * PERIOD) ** 2 * 1e6)


def test_the_declared_white_variance_is_the_draws() -> None:
    """eq 16's statistics() says eta^2 / 3 per axis: the variance of its own draws."""
    model = CuttingForce(ExternalForces())

    class Still:
        velocity = np.zeros(3)

    rng = np.random.default_rng(0)
    draws = np.array([model(0.0, Still(), rng).force for _ in range(40000)])
    assert draws.var(axis=0) == pytest.approx(model.statistics().white_variance, rel=0.03)


@pytest.mark.xdist_group("industrial-bound-3")
def test_no_run_beats_its_bound(industrial_bound) -> None:
    """The closest shipped controller to its bound (dob on ideal hardware, Case 2 with forces) and dob-hw under
    industrial, seed 0, are above their bounds."""
    ideal = RunSpec(case=2, controller="dob", hardware="ideal", forces=True, seed=0)
    assert summarize(run(ideal))["rms_error_mm"] * 1e3 > sensor_part(ideal, 3)
    assert summarize(run(INDUSTRIAL))["rms_error_mm"] * 1e3 > industrial_bound.rms_um


def test_a_run_without_forces_has_no_bound() -> None:
    with pytest.raises(ParameterError, match="declares no force statistics"):
        bound(RunSpec(case=2, hardware="industrial", forces=False))
    with pytest.raises(ParameterError, match="points must be an integer"):
        bound(RunSpec(case=2, hardware="industrial", forces=True), points=1)


def _residual(a, b, q, r, s, x) -> float:
    bx = b.T @ x
    cross = bx @ a + s.T
    res = a.T @ x @ a - x - cross.T @ np.linalg.solve(r + bx @ b, cross) + q
    return float(np.linalg.norm(res) / (np.linalg.norm(x) + np.linalg.norm(q)))


def test_the_doubling_solves_the_riccati_equation_as_scipy_does() -> None:
    """The fallback of :func:`dare` (the doubling algorithm) against scipy's Schur solution, on a random stabilisable
    problem with a cross term, to 1e-9: and its solution stabilises the loop."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=(9, 9)) * 0.5
    b = rng.normal(size=(9, 3))
    q = np.diag(rng.uniform(0.1, 2.0, 9))
    r = np.diag(rng.uniform(0.5, 1.5, 3))
    s = 0.05 * rng.normal(size=(9, 3))
    ours = _doubling(a, b, q, r, s)
    theirs = scipy_linalg.solve_discrete_are(a, b, q, r, s=s)
    assert np.linalg.norm(ours - theirs) <= 1e-9 * np.linalg.norm(theirs)
    k = np.linalg.solve(r + b.T @ ours @ b, b.T @ ours @ a + s.T)
    assert np.abs(np.linalg.eigvals(a - b @ k)).max() < 1.0


def test_the_doubling_solves_the_sub_stepped_filter_of_the_bound() -> None:
    """The filter equation of the bound's industrial plant in sub-steps (whose Schur reordering fails in scipy on
    some CPUs' LAPACK, not on others): the doubling's solution leaves a residual below 1e-10 and a stable filter."""
    rng = np.random.default_rng(1)
    m = np.eye(7) * 3.0 + 0.3 * np.ones((7, 7))
    jac = rng.normal(size=(3, 7)) * 0.1
    sys = sampled_plant(m, jac, 200.0 * np.eye(7), np.full(7, TAU_300HZ), PERIOD, 1, 10)
    w = np.linalg.inv(m) @ jac.T @ jac @ np.linalg.inv(m) * 25.0 / 3.0
    w = w + 1e-6 * np.mean(np.diag(w)) * np.eye(7)
    proc = sys.G @ w @ sys.G.T
    n = sys.A.shape[0]
    proc = proc + 1e-9 * np.trace(proc) * np.eye(n)
    v = np.eye(7) * (1e-7**2 / 12.0) / PERIOD**4
    x = _doubling(sys.A.T, sys.C.T, proc, v, None)
    assert _residual(sys.A.T, sys.C.T, proc, v, np.zeros((n, 7)), x) < 1e-10
    gain = x @ sys.C.T @ np.linalg.inv(sys.C @ x @ sys.C.T + v)
    assert np.abs(np.linalg.eigvals((np.eye(n) - gain @ sys.C) @ sys.A)).max() < 1.0
    assert np.linalg.norm(dare(sys.A.T, sys.C.T, proc, v) - x) <= 1e-6 * np.linalg.norm(x)


def test_dare_names_an_equation_it_cannot_solve() -> None:
    """An unstabilisable pair (an unstable mode no input reaches) has no stabilising solution: a LinAlgError, not a
    wrong matrix."""
    a = np.diag([2.0, 0.5])
    b = np.array([[0.0], [1.0]])
    with pytest.raises(np.linalg.LinAlgError):
        dare(a, b, np.eye(2), np.eye(1))


def test_a_filter_that_cannot_be_solved_is_a_named_error(monkeypatch) -> None:
    """Where no Riccati solver solves the bound's filter (or dob-hw's observer), the error names the instant (the
    design) and the sensor, not a LinAlgError from inside."""
    import vgt7sim.analysis.bound as bound_module
    import vgt7sim.control.hdob as hdob_module
    from vgt7sim.sim.spec import controller_model, make_controller

    def fails(*args, **kwargs):
        raise np.linalg.LinAlgError("no stabilising solution")

    monkeypatch.setattr(bound_module, "filter_covariance", fails)
    with pytest.raises(ParameterError, match=r"the bound's filter of the plant at t = \d+\.\d{3} s.*encoder resolution"):
        bound(RunSpec(case=2, hardware="industrial", forces=True), points=2)
    monkeypatch.setattr(hdob_module, "dare", fails)
    monkeypatch.setattr(hdob_module, "_DESIGNS", {})  # designed afresh, not taken from an earlier test's cache
    spec = RunSpec(case=2, hardware="industrial", forces=True, controller="dob-hw")
    with pytest.raises(ParameterError, match=r"dob-hw: its observer cannot be designed at 60 Hz.*no stabilising"):
        make_controller(spec, controller_model(spec), np.random.default_rng(0))


def test_the_encoders_error_variance_is_what_the_bound_and_dob_hw_assume() -> None:
    """The counts' error of the Encoders part itself (uniform within a count, plus its white noise), measured over
    many positions, against HardwareInfo.position_variance (res^2 / 12 + noise^2), which the bound's filter and
    dob-hw's observer take."""
    from vgt7sim.hardware.profile import Hardware
    from vgt7sim.hardware.sensors import Encoders

    res, noise = 1e-6, 0.3e-6
    sensor = Encoders(resolution=np.array([res] * 6 + [1e-5]), noise=np.array([noise] * 6 + [0.0]))
    sensor.reset(np.random.default_rng(0))
    rng = np.random.default_rng(1)
    errs = []
    for k in range(20000):
        q = rng.uniform(0.1, 0.2, 7)
        errs.append(sensor.measure(k * 1e-3, q, np.zeros(7))[0] - q)
    measured = np.var(np.array(errs), axis=0)
    assumed = Hardware(name="counts", sensor=sensor).info().position_variance
    np.testing.assert_allclose(measured, assumed, rtol=0.03)
    assert assumed[0] == pytest.approx(res**2 / 12 + noise**2, rel=1e-12)


def test_the_filter_is_python_controls_kalman_filter() -> None:
    """The bound's steady-state filter (current form) against python-control's dlqe on the same plant and noises."""
    control = pytest.importorskip("control")
    jac = np.zeros((3, 7))
    jac[0, 0], jac[1, 1] = 1.0, 0.5
    sys = sampled_plant(np.diag([20.0] * 6 + [0.1]), jac, 300.0 * np.eye(7), np.full(7, TAU_300HZ), PERIOD, 1)
    w = np.diag([4.0] * 6 + [0.01])
    v = np.diag([1e-12 / 12.0] * 7) / PERIOD**4
    sigma_f, gain, _ = filter_covariance(sys, w, v)
    n = sys.A.shape[0]
    w_reg = w + 1e-6 * np.mean(np.diag(w)) * np.eye(7)  # the regularisation filter_covariance documents
    proc = sys.G @ w_reg @ sys.G.T
    proc = proc + 1e-9 * np.trace(proc) * np.eye(n)
    _, p, _ = control.dlqe(sys.A, np.eye(n), sys.C, proc, v)  # p: the predicted (a priori) covariance
    ref_gain = p @ sys.C.T @ np.linalg.inv(sys.C @ p @ sys.C.T + v)
    np.testing.assert_allclose(gain, ref_gain, rtol=1e-7, atol=1e-12 * np.abs(ref_gain).max())
    np.testing.assert_allclose(sigma_f, p - ref_gain @ sys.C @ p, rtol=1e-7, atol=1e-9 * np.abs(p).max())


def test_counts_and_their_equivalent_noise_give_one_bound() -> None:
    """A count of q and a white noise of q / sqrt(12) are the same measurement to the bound (its one assumption on
    the counts), and a coarser count raises it."""
    from vgt7sim.hardware.profile import Hardware
    from vgt7sim.hardware.sensors import Encoders

    base = RunSpec(case=2, hardware="budget", forces=True).resolved.hardware
    res = np.array([4e-6] * 6 + [1e-4])

    def value(sensor) -> float:
        return sensor_part(RunSpec(case=2, hardware=Hardware(name="probe", sensor=sensor, actuator=base.actuator),
                                   forces=True), 3)

    counts = value(Encoders(resolution=res, velocity="difference"))
    noise = value(Encoders(resolution=np.zeros(7), noise=res / math.sqrt(12.0), velocity="difference"))
    assert counts == pytest.approx(noise, rel=1e-9)
    assert value(Encoders(resolution=2 * res, velocity="difference")) > 1.05 * counts
