"""The force on the tool, through the plant: where it acts and which way, against the model's forward dynamics
``M q-ddot + C = F + J^T f`` (full body set, so model = plant), with MuJoCo's rigid-loop accelerations at rest as
the reference (no closed-form kinematics in it)."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import Params
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.sim.plant import Plant
from vgt7sim.tasks.forces import ExternalForces, external_force
from vgt7sim.validation.crosscheck import rigid_acceleration_at_rest


@pytest.fixture(scope="module")
def setup():
    p = Params.nominal()
    return p, Plant(p), DynamicsModel(p, "full")


@pytest.mark.parametrize("f_tip", [(10.0, 0.0, 0.0), (0.0, -10.0, 0.0), (0.0, 0.0, 15.0), (3.0, -4.0, 5.0)])
def test_a_tip_force_moves_the_plant_as_the_model_says(setup, configurations, f_tip) -> None:
    _, plant, model = setup
    f = np.array(f_tip)
    for q in configurations[:3]:
        force = model.terms(q, np.zeros(7)).bias * 0.5  # some actuation, not a balance
        plant.reset(q)
        plant.apply(force, f_tip=f)
        measured = rigid_acceleration_at_rest(plant)
        expected = model.forward(q, np.zeros(7), force, f_tip=f)
        np.testing.assert_allclose(measured, expected, rtol=1e-7, atol=1e-7 * np.abs(expected).max())
        # the sign: the force does positive work on the tip it pushes
        jac = model.terms(q, np.zeros(7)).tip_jacobian
        plant.reset(q)
        plant.apply(force)
        without = rigid_acceleration_at_rest(plant)
        assert (jac @ (measured - without)) @ f > 0


def test_the_plant_at_rest_falls_as_the_model_says(setup, configurations) -> None:
    """No actuation, no tool force: gravity alone, MuJoCo against the model's forward dynamics."""
    _, plant, model = setup
    for q in configurations[:5]:
        plant.reset(q)
        plant.apply(np.zeros(7))
        measured = rigid_acceleration_at_rest(plant)
        np.testing.assert_allclose(measured, model.forward(q, np.zeros(7), np.zeros(7)), rtol=1e-7, atol=1e-6)
        assert np.abs(measured).max() > 1.0  # it does fall


def test_the_cutting_force_dissipates_power() -> None:
    """-F0 V/|V| opposes the velocity (f . v = -F0 |v|); below v_min there is none; the disturbance is bounded."""
    rng = np.random.default_rng(5)
    cut = ExternalForces(f0=20.0, eta=0.0, v_min=1e-4)
    for _ in range(200):
        v = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 0)
        f = external_force(cut, v, rng)
        assert f @ v == pytest.approx(-20.0 * np.linalg.norm(v), rel=1e-12)
    assert np.all(external_force(cut, np.array([5e-5, 0.0, 0.0]), rng) == 0.0)
    noisy = ExternalForces(f0=0.0, eta=5.0)
    draws = np.array([external_force(noisy, np.zeros(3), rng) for _ in range(2000)])
    assert np.abs(draws).max() <= 5.0 and abs(draws.mean()) < 0.2 and draws.std() == pytest.approx(5 / np.sqrt(3), rel=0.05)


def test_along_a_run_the_tool_force_takes_power_out(tmp_path) -> None:
    """Case 2 with forces under CFC: the mean power of the force on the tool is -F0 times the mean speed."""
    from vgt7sim import RunSpec, run

    r = run(RunSpec(case=2, controller="cfc", forces=True, duration=1.0))
    v = np.gradient(r.series["r_tip"], r.t, axis=0)
    power = np.einsum("ij,ij->i", r.series["f_ext"][:-1], v[:-1])
    speed = np.linalg.norm(v[:-1], axis=1)
    assert power.mean() < 0
    assert power.mean() == pytest.approx(-20.0 * speed.mean(), rel=0.1)
    # and it acts on the plant: CFC, which carries a constant force only with an error, is pushed off the path
    # by a fraction of a millimetre (without the force: 6 um)
    assert r.series["err"][r.t >= 0.2].min() > 0.3e-3
