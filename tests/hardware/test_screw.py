"""The ball screw's axial give: a spring joint of its own between the motor's nut and the leg's rod. Its resonance
against ``sqrt(k / m_eff)`` (``m_eff`` the controller model's own M_jj, every other joint held), converging in the
plant's time step; the static give ``-F / k`` with the leg's length kept; the encoders on either side; the file and
the factor."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from vgt7sim import Params, RunSpec, load_hardware, run, summarize
from vgt7sim.errors import HardwareFileError, ParameterError
from vgt7sim.hardware import Drive
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.sim.loop import ClosedLoop
from vgt7sim.sim.plant import Plant
from vgt7sim.sim.run import plan_run
from vgt7sim.sim.settings import PlantSettings
from vgt7sim.studies.factors import factor

#: These tests take the screws stiffer than the default plant step resolves on purpose (the warning itself is
#: tests/test_findings5.py's): the warning is expected here.
pytestmark = pytest.mark.filterwarnings("ignore:hardware .* screw .* too fast for the plant:vgt7sim.errors.Vgt7Warning")

P = Params.nominal()
K = 2.0e7  # 20 N/um


def _ringing(timestep: float, leg: int = 0) -> tuple[float, float]:
    """(measured, expected) frequency [Hz] of leg ``leg``'s screw, every motor held by a huge armature."""
    stiff = np.zeros(7)
    stiff[leg] = K
    drive = Drive(reflected_inertia=[1e5] * 7, screw_stiffness=stiff)
    plant = Plant(P, PlantSettings(timestep=timestep, eq_timeconst=2 * timestep), joints=drive.mjcf_joint_attributes())
    plant.reset(P.q_home)
    plant.data.qpos[plant._screw_q] = 1e-6
    mujoco.mj_forward(plant.model, plant.data)
    xs = []
    for _ in range(int(0.3 / timestep)):
        mujoco.mj_step(plant.model, plant.data)
        xs.append(plant.data.qpos[plant._screw_q][0])
    x = np.array(xs) - np.mean(xs)
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    measured = (len(up) - 1) / ((up[-1] - up[0]) * timestep)
    m_eff = DynamicsModel(P, "full").mass_matrix(P.q_home)[leg, leg]
    return measured, math.sqrt(K / m_eff) / (2 * math.pi)


def test_the_screws_resonance_is_sqrt_k_over_m_and_converges_in_the_time_step() -> None:
    coarse, expected = _ringing(5e-5)
    fine, _ = _ringing(2.5e-5, leg=4)
    fine_expected = _ringing(2.5e-5, leg=4)[1]
    assert abs(fine / fine_expected - 1.0) < 0.01
    assert abs(coarse / expected - 1.0) < 0.01
    assert 50.0 < expected < 500.0


def test_the_static_give_keeps_the_legs_length() -> None:
    drive = Drive(screw_stiffness=[K] * 6 + [0.0], screw_damping=[100.0] * 6 + [0.0])
    plant = Plant(P, joints=drive.mjcf_joint_attributes())
    plant.reset(P.q_home)
    force = np.array([40.0, -30.0, 20.0, 10.0, -50.0, 60.0, 0.0])
    plant.prime(force)
    np.testing.assert_allclose(plant.q, P.q_home, atol=1e-15)
    np.testing.assert_allclose(plant.q_motor - P.q_home, np.r_[force[:6] / K, 0.0], atol=1e-15)


def test_the_encoders_read_the_side_the_file_says() -> None:
    hw = load_hardware("industrial")
    for side in ("leg", "motor"):
        spec = RunSpec(case=2, controller="cfc", hardware=hw.with_part(None, Drive(
            reflected_inertia=[2.0] * 6 + [0.0], screw_stiffness=[K] * 6 + [0.0], encoder=side)), duration=0.02)
        loop = ClosedLoop(spec, plan_run(spec))
        for _ in range(10):
            loop.advance()
        truth = loop.plant.q_motor if side == "motor" else loop.plant.q
        q, _ = loop.measure()
        assert np.abs(q - truth)[:6].max() <= 0.5e-7 + 1e-12  # within a count of the side read (0.1 um)
        assert np.abs(loop.plant.q - loop.plant.q_motor)[:6].max() > 0.0  # the screws give


def test_a_run_with_a_compliant_screw(tmp_path) -> None:
    f = tmp_path / "screw.toml"
    f.write_text('[hardware]\nname = "screw"\n[actuator]\ndelay_periods = 1\nleg_lag_hz = 300.0\n[drive]\n'
                 'leg_reflected_inertia_kg = 2.0\nleg_screw_stiffness_N_per_um = 50.0\nleg_screw_damping_Ns_per_m = 500\n')
    hw = load_hardware(str(f))
    assert hw.find(Drive).screw_stiffness.tolist() == [5e7] * 6 + [0.0]
    s = summarize(run(RunSpec(case=2, controller="dob-hw", forces=True, hardware=hw, duration=0.3,
                              settings=PlantSettings(timestep=5e-5, eq_timeconst=1e-4))))
    assert 0 < s["max_error_mm"] < 0.05
    for bad, match in (('encoder = "nut"\n', "encoder"), ("leg_screw_stiffness_N_per_um = -1\n", "stiffness")):
        f.write_text('[hardware]\nname = "screw"\n[drive]\n' + bad)
        with pytest.raises(HardwareFileError, match=match):
            load_hardware(str(f))
    with pytest.raises(ParameterError, match="twist has no screw"):
        Drive(screw_stiffness=[1e7] * 7)
    with pytest.raises(ParameterError, match="needs the screw_stiffness"):
        Drive(screw_damping=[1.0] * 6 + [0.0])


def test_the_analysis_names_the_screws_resonance() -> None:
    from vgt7sim.analysis.stability import analyze

    hw = load_hardware("industrial-drive")
    drive = hw.find(Drive)
    report = analyze(RunSpec(case=2, controller="dob-hw", hardware=hw.changed_part(drive, screw_stiffness=[K] * 6 + [0])))
    rigid = np.diag(DynamicsModel(P).mass_matrix(P.q_home))
    f = np.sqrt(K * (1 / drive.reflected_inertia[:6] + 1 / rigid[:6])) / (2 * math.pi)
    assert f"resonance, {f.min():.0f} Hz" in report.note


def test_the_screw_stiffness_factor() -> None:
    hw = factor("screw_stiffness")(load_hardware("industrial-drive"), 30.0)
    drive = hw.find(Drive)
    assert drive.screw_stiffness.tolist() == [3e7] * 6 + [0.0] and drive.reflected_inertia[0] > 2.0
    assert factor("screw_stiffness")(load_hardware("industrial"), 0.0).find(Drive) is None
