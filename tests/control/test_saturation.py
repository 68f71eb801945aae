"""A command beyond the drives: the limits a controller knows (the force limits within the motors' torque-speed
line), the 7-bound QP that keeps the tip's acceleration (held to scipy's bounded least squares and to the case
where the tip's acceleration can be had within the limits), and a run whose command saturates and recovers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog, lsq_linear

from vgt7sim import RunSpec, run
from vgt7sim.control.saturation import box_qp, task_weight
from vgt7sim.errors import ParameterError
from vgt7sim.sim.spec import controller_model, make_controller


def _controller(hardware: str, **options):
    spec = RunSpec(case=2, controller="dob-hw", hardware=hardware, forces=True, controller_options=options)
    return make_controller(spec, controller_model(spec), np.random.default_rng(0))


def test_box_qp_is_the_bounded_least_squares_solution() -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        a = rng.normal(size=(7 + int(rng.integers(0, 4)), 7)) * np.exp(2.0 * rng.normal(size=7))
        target = 100.0 * rng.normal(size=7)
        lo, hi = -rng.uniform(0, 100, 7), rng.uniform(0, 100, 7)
        x = box_qp(a.T @ a, target, lo, hi)
        ref = lsq_linear(a, a @ target, bounds=(lo, hi), method="bvls", tol=1e-14).x
        assert np.all(x >= lo) and np.all(x <= hi)
        cost, best = (np.sum((a @ (v - target)) ** 2) for v in (x, ref))
        assert cost <= best * (1 + 1e-9) + 1e-18, (cost, best)
        assert np.allclose(x, ref, atol=1e-6 * (1 + np.abs(ref).max()))


def test_box_qp_names_an_empty_bound() -> None:
    with pytest.raises(ParameterError, match="bound 2 is not an interval"):
        box_qp(np.eye(3), np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([1.0, 1.0, 0.0]))
    with pytest.raises(ParameterError, match="bound 0 is not an interval"):
        box_qp(np.eye(2), np.zeros(2), np.array([np.nan, 0.0]), np.ones(2))


def test_box_qp_names_bad_shapes_and_non_finite_input() -> None:
    with pytest.raises(ParameterError, match="shapes h"):
        box_qp(np.eye(2), np.zeros(3), -np.ones(2), np.ones(2))
    with pytest.raises(ParameterError, match="target has a non-finite entry at \\[0\\]"):
        box_qp(np.eye(2), np.array([np.nan, 0.0]), -np.ones(2), np.ones(2))
    with pytest.raises(ParameterError, match="h has a non-finite entry"):
        box_qp(np.array([[1.0, np.inf], [0.0, 1.0]]), np.zeros(2), -np.ones(2), np.ones(2))


def test_the_limits_it_knows_are_the_force_limit_within_the_motors_line() -> None:
    ctl = _controller("budget-drive")
    limits = ctl.limits
    # budget-drive's motors (its profile): 0.025 N m/A through a 5 mm lead, 2 ohm, 12 V; the twist through 30:1
    k = np.array([0.025 * 2 * np.pi / 5e-3] * 6 + [0.025 * 30.0])
    for v in (0.0, 0.1, 0.25, -0.3):
        qd = np.full(7, v)
        lo, hi = limits.interval(qd)
        line_hi, line_lo = k * (12.0 - k * qd) / 2.0, -k * (12.0 + k * qd) / 2.0
        np.testing.assert_allclose(hi, np.minimum([100.0] * 6 + [10.0], line_hi), rtol=1e-12)
        np.testing.assert_allclose(lo, np.maximum([-100.0] * 6 + [-10.0], line_lo), rtol=1e-12)
    assert limits.interval(np.full(7, 0.25))[1][0] < 100.0  # the line binds below the limit at 0.25 m/s (70 N)
    lo, hi = _controller("budget").limits.interval(np.full(7, 0.25))  # no motor: the limits alone
    np.testing.assert_array_equal(hi, [100.0] * 6 + [10.0])


def test_the_task_qp_keeps_the_tips_acceleration_where_the_limits_allow() -> None:
    ctl = _controller("budget")
    q = ctl.model.params.q_home
    terms = ctl.model.terms(q, np.zeros(7))
    m, jac = terms.mass_matrix, terms.tip_jacobian
    h = task_weight(m, jac)
    lo, hi = ctl.limits.interval(np.zeros(7))
    rng = np.random.default_rng(3)
    kept, clipped_err = [], []
    a_tip = jac @ np.linalg.inv(m)
    while len(kept) < 10:
        force = rng.uniform(-60, 60, 7)
        force[6] = rng.uniform(-5, 5)
        force[int(rng.integers(0, 6))] = 140.0  # one leg 40 % beyond its limit
        tip = a_tip @ force
        # only where a force within the limits gives the same tip acceleration (a linear program says)
        if linprog(np.zeros(7), A_eq=a_tip, b_eq=tip, bounds=list(zip(lo, hi, strict=True))).status != 0:
            continue
        sent = box_qp(h, force, lo, hi)
        assert np.all(sent >= lo - 1e-12) and np.all(sent <= hi + 1e-12)
        kept.append(np.linalg.norm(a_tip @ sent - tip) / np.linalg.norm(tip))
        clipped_err.append(np.linalg.norm(a_tip @ np.clip(force, lo, hi) - tip) / np.linalg.norm(tip))
    assert max(kept) < 0.005, max(kept)  # measured 2.3e-3 at most: the joints' weight (JOINT_WEIGHT) against the tip's
    # (clipping each joint alone: 0.10 - 0.37)
    assert min(clipped_err) > 5 * max(kept), (min(clipped_err), max(kept))


def test_the_task_weight_is_the_tips_then_the_joints_acceleration_error() -> None:
    ctl = _controller("budget")
    terms = ctl.model.terms(ctl.model.params.q_home, np.zeros(7))
    m, jac = terms.mass_matrix, terms.tip_jacobian
    h = task_weight(m, jac, joint_weight=0.3)
    for df in np.random.default_rng(1).normal(size=(5, 7)):
        qdd = np.linalg.solve(m, df)  # the acceleration error of a force error
        np.testing.assert_allclose(df @ h @ df, np.sum((jac @ qdd) ** 2) + 0.3 * np.sum(qdd ** 2), rtol=1e-10)


def test_a_run_with_the_task_qp_saturates_for_a_stretch_and_recovers() -> None:
    from vgt7sim import ActuatorChain, ComputationDelay, ForceLag, ForceLimit, Hardware

    tight = Hardware(name="tight", actuator=ActuatorChain((ComputationDelay(1), ForceLimit(np.array([90.0] * 6 + [20.0])),
                                                           ForceLag(300.0))))
    s = run(RunSpec(case=2, controller="dob-hw", forces=True, hardware=tight, duration=0.6,
                    controller_options={"saturation": "task"})).series
    assert np.abs(s["force_cmd"][:, :6]).max() <= 90.0 + 1e-9
    assert s["saturated"][:-1][s["t"][:-1] < 0.1].mean() > 0.1
    late = s["t"] > 0.3
    assert s["err"][late].max() < 30e-6, s["err"][late].max()


def test_an_unknown_saturation_mode_is_named() -> None:
    with pytest.raises(ParameterError, match="saturation"):
        _controller("budget", saturation="scale")
