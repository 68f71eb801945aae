"""The virtual-work dynamics model against MuJoCo's inverse dynamics and against physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vgt7sim import ParameterError, Params, UnknownNameError
from vgt7sim.control.base import check_gains
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kinematics import passive_jacobian, tip_jacobian
from vgt7sim.params import Payload
from vgt7sim.sim.plant import Plant, joint_velocity_map
from vgt7sim.validation.crosscheck import crosscheck, crosscheck_plant, forward_consistency, random_states


@pytest.fixture(scope="module")
def report():
    return crosscheck(states=200, seed=3)


def test_full_model_equals_mujoco_on_200_states(report) -> None:
    for term, err in report.errors["full"].items():
        assert err.max() <= 1e-8, term


def test_static_gravity_case_agrees(params: Params) -> None:
    plant = crosscheck_plant(params)
    model = DynamicsModel(params, "full")
    from vgt7sim.validation.crosscheck import mujoco_actuated_force

    for q, _, _ in random_states(np.random.default_rng(5), params, 20):
        mj = mujoco_actuated_force(plant, q, np.zeros(7), np.zeros(7))
        mine = model.inverse(q, np.zeros(7), np.zeros(7))
        assert np.linalg.norm(mine - mj) <= 1e-10 * np.linalg.norm(mj)
        assert mj[6] == pytest.approx(0.0, abs=1e-12)  # gravity never turns the twist


def test_lumped_model_misses_the_legs_by_a_measured_amount(report) -> None:
    """The paper's lumped model neglects 12 x 2 leg bodies of 10 g (0.24 kg of 6.49 kg)."""
    lvf = report.lumped_vs_full
    assert 1e-3 < np.median(lvf) < 5e-2
    assert report.errors["lumped"]["gravity"].max() > 1e-3
    assert report.errors["lumped"]["friction"].max() <= 1e-12  # friction is modelled exactly


def test_forward_consistency_residual_is_the_constraint_softness(params: Params) -> None:
    """Model forces applied to MuJoCo reproduce q-ddot once MuJoCo's soft-constraint terms are
    accounted for: the residual equals what MuJoCo's own soft-constraint equations predict,
    and with rigid loops it vanishes."""
    plant = crosscheck_plant(params)
    model = DynamicsModel(params, "full")
    for q, qd, qdd in random_states(np.random.default_rng(11), params, 20):
        fc = forward_consistency(plant, model, q, qd, qdd)
        assert fc.softness_explains <= 1e-9
        assert fc.hard <= 1e-9
        assert fc.mujoco == pytest.approx(fc.soft_prediction, rel=1e-6)


def test_fast_lumped_path_equals_the_reference(params: Params, rng: np.random.Generator) -> None:
    for p in (params, params.replace(payload=Payload(mass=0.5, offset=(0.01, -0.02, 0.12)))):
        model = DynamicsModel(p, "lumped")
        for q, qd, _ in random_states(rng, p, 50):
            fast, ref = model.terms(q, qd), model.terms_reference(q, qd)
            for name in ("mass_matrix", "velocity", "gravity", "friction", "tip_jacobian"):
                a, b = getattr(fast, name), getattr(ref, name)
                assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), name


@pytest.mark.parametrize("body_set", ["lumped", "full"])
def test_mass_matrix_is_symmetric_positive_definite(params: Params, body_set: str) -> None:
    model = DynamicsModel(params, body_set)
    for q, _, _ in random_states(np.random.default_rng(2), params, 100):
        m = model.mass_matrix(q)
        np.testing.assert_allclose(m, m.T, atol=1e-13)
        assert np.linalg.eigvalsh(m).min() > 0


@pytest.mark.parametrize("body_set", ["lumped", "full"])
def test_energy_is_conserved_without_friction(params: Params, body_set: str) -> None:
    """Friction, gravity and forces off: the model's own forward dynamics, RK4 at 1 ms for 1 s,
    keeps the kinetic energy (the Coriolis terms only exchange it between joints) to 1e-6."""
    p = params.replace(friction=0.0, gravity=0.0)
    model = DynamicsModel(p, body_set)
    q = p.q_home.copy()
    qd = np.array([0.02, -0.015, 0.01, -0.01, 0.02, -0.01, 1.0])
    zero = np.zeros(7)

    def acc(q, qd):
        return model.forward(q, qd, zero, check=False)

    e0 = model.energy(q, qd, check=False)[0]
    q_start = q.copy()
    h = 1e-3
    for _ in range(1000):
        k1q, k1v = qd, acc(q, qd)
        k2q, k2v = qd + 0.5 * h * k1v, acc(q + 0.5 * h * k1q, qd + 0.5 * h * k1v)
        k3q, k3v = qd + 0.5 * h * k2v, acc(q + 0.5 * h * k2q, qd + 0.5 * h * k2v)
        k4q, k4v = qd + h * k3v, acc(q + h * k3q, qd + h * k3v)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    assert np.abs(q - q_start)[:6].max() > 5e-3  # it really moved, and the velocities changed
    assert np.abs(qd[:6] - np.array([0.02, -0.015, 0.01, -0.01, 0.02, -0.01])).max() > 1e-4
    drift = abs(model.energy(q, qd, check=False)[0] - e0) / e0
    assert drift <= 1e-6


@pytest.mark.parametrize("body_set", ["lumped", "full"])
def test_gravity_term_is_the_gradient_of_the_potential(params: Params, body_set: str,
                                                       rng: np.random.Generator) -> None:
    model = DynamicsModel(params, body_set)
    h = 1e-6
    for q, _, _ in random_states(rng, params, 10):
        grad = np.array([(model.energy(q + h * e, np.zeros(7), check=False)[1]
                          - model.energy(q - h * e, np.zeros(7), check=False)[1]) / (2 * h) for e in np.eye(7)])
        np.testing.assert_allclose(model.terms(q, np.zeros(7)).gravity, grad, atol=1e-6)


def test_tip_force_map_equals_mujoco_virtual_work(params: Params, rng: np.random.Generator) -> None:
    plant = Plant(params)
    model = DynamicsModel(params, "lumped")
    m, d = plant.model, plant.data
    for q, _, _ in random_states(rng, params, 10):
        plant.reset(q)
        f = rng.normal(size=3) * 10
        qfrc = np.zeros(m.nv)
        mujoco.mj_applyFT(m, d, f, np.zeros(3), plant.tip, m.body("end_effector").id, qfrc)
        g = joint_velocity_map(passive_jacobian(q, params))
        np.testing.assert_allclose(model.tip_force_map(q) @ f, g.T @ qfrc[plant._vadr], atol=1e-11)
        np.testing.assert_allclose(model.tip_force_map(q), tip_jacobian(q, params).T, atol=1e-14)


def test_inverse_and_forward_are_inverses(params: Params, rng: np.random.Generator) -> None:
    model = DynamicsModel(params, "lumped")
    for q, qd, qdd in random_states(rng, params, 10):
        f_tip = rng.normal(size=3)
        force = model.inverse(q, qd, qdd, f_tip)
        np.testing.assert_allclose(model.forward(q, qd, force, f_tip), qdd, atol=1e-9)


def test_bad_input_is_named(params: Params) -> None:
    with pytest.raises(UnknownNameError, match="unknown body set 'heavy'; valid: lumped, full"):
        DynamicsModel(params, "heavy")
    q = params.q_home.copy()
    q[1] = np.inf
    with pytest.raises(ParameterError, match="q must be finite"):
        DynamicsModel(params).terms(q, np.zeros(7))
    with pytest.raises(ParameterError, match=r"Kp\[2, 3\] = -1.0 is negative"):
        kp = np.eye(7)
        kp[2, 3] = -1.0
        check_gains(kp, np.eye(7))
    with pytest.raises(ParameterError, match="Kv must be finite"):
        check_gains(np.eye(7), np.full(7, np.nan))
