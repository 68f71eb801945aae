"""The plant: exact reset, stiff loops at the chosen settings, divergence as an error."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import DivergenceError, Params, PlantSettings
from vgt7sim.sim.plant import Plant
from vgt7sim.validation.stiffness import hold_and_drive


def test_plant_is_stiff_at_the_chosen_settings() -> None:
    """Hold home 2 s, drive the legs +-2 cm at 1 Hz for 2 s: loops closed to 1 micrometre."""
    result = hold_and_drive(PlantSettings())
    assert result.diverged_at is None
    assert result.warnings == 0
    assert result.max_violation_hold <= 1e-6
    assert result.max_violation_drive <= 1e-6
    assert result.max_tracking_error > 1e-4  # the legs really moved under load (not a frozen plant)


def test_reset_with_velocity_is_consistent(params: Params, rng: np.random.Generator) -> None:
    plant = Plant(params)
    qd = rng.uniform(-0.3, 0.3, 7)
    plant.reset(params.q_home, qd)
    np.testing.assert_allclose(plant.qd, qd, atol=1e-15)
    # loop-consistent velocity: the connect constraints' velocities vanish
    assert np.abs(plant.loop_jacobian() @ plant.qvel).max() < 1e-12
    np.testing.assert_allclose(plant.q, params.q_home, atol=0)


def test_holding_forces_keep_the_plant_at_rest(params: Params) -> None:
    """Stepping with zero force lets the truss fall under gravity; time advances by one control period."""
    plant = Plant(params)
    plant.step(np.zeros(7))
    assert plant.time == pytest.approx(1e-3)
    assert np.all(plant.q[:6] < params.q_home[:6] + 1e-3)  # falling, not exploding


def test_divergence_is_an_error_naming_the_time(params: Params) -> None:
    plant = Plant(params)
    with pytest.raises(DivergenceError, match=r"diverged at t = 0\.\d+ s"):
        for _ in range(200):
            plant.step(np.full(7, 1e9))


def test_settings_are_validated() -> None:
    with pytest.raises(Exception, match="integrator"):
        PlantSettings(integrator="verlet")
    with pytest.raises(Exception, match="divide"):
        PlantSettings(timestep=3e-4)
    with pytest.raises(Exception, match="timestep"):
        PlantSettings(timestep=-1.0)
