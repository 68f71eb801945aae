"""The drive train behind each joint (``vgt7sim/hardware/drive.py``), each element held to its own reference: the
reflected inertia against ``J (2 pi / lead)^2`` through a free acceleration test, the dry friction against
MuJoCo's ``frictionloss`` breakaway and sliding, the hardware file's ``[drive]`` section."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from vgt7sim import RunSpec, load_hardware
from vgt7sim.analysis.stability import analyze
from vgt7sim.errors import HardwareFileError, ParameterError
from vgt7sim.hardware import ActuatorChain, Drive, Hardware, reflected_inertia
from vgt7sim.model.kinematics import passive_jacobian
from vgt7sim.params import Params
from vgt7sim.sim.plant import Plant, joint_velocity_map


def _plant(drive: Drive | None) -> Plant:
    hw = Hardware(name="d", actuator=ActuatorChain((drive,))) if drive is not None else Hardware()
    return Plant(Params.nominal(), joints=hw.mjcf_joint_attributes())


def _actuated_mass_matrix(plant: Plant, force: float = 10.0) -> np.ndarray:
    """M in the actuated coordinates from MuJoCo's free accelerations: at rest at home, the response of the
    actuated accelerations to a force on each actuator in turn, inverted."""
    m, d = plant.model, plant.data
    plant.reset(plant.params.q_home)
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    base = d.qacc[plant._act_v].copy()
    response = np.empty((7, 7))
    for j in range(7):
        d.ctrl[:] = 0.0
        d.ctrl[j] = force
        mujoco.mj_forward(m, d)
        response[:, j] = (d.qacc[plant._act_v] - base) / force
    return np.linalg.inv(response)


def _joint_space_mass_matrix(plant: Plant) -> np.ndarray:
    """MuJoCo's own mass matrix at home mapped to the actuated coordinates, ``G^T M G`` (no constraint in it)."""
    plant.reset(plant.params.q_home)
    full = np.zeros((plant.model.nv, plant.model.nv))
    mujoco.mj_fullM(plant.model, plant.data, full)
    g = np.zeros((plant.model.nv, 7))
    g[plant._vadr] = joint_velocity_map(passive_jacobian(plant.params.q_home, plant.params))
    return g.T @ full @ g


def test_the_reflected_inertia_adds_j_times_the_screw_ratio_squared_to_each_joint() -> None:
    rotor, lead, gear = 2.0e-5, 5e-3, 50.0
    m_leg = reflected_inertia(rotor, lead=lead)
    assert m_leg == pytest.approx(rotor * (2 * math.pi / lead) ** 2, rel=1e-15)
    assert m_leg == pytest.approx(31.583, rel=1e-4)
    m_twist = reflected_inertia(1e-6, gear=gear)
    want = np.diag([m_leg] * 6 + [m_twist])
    drive = Drive(reflected_inertia=np.diag(want))
    # MuJoCo's mass matrix: exactly the rotor's share on its own joint's diagonal
    exact = _joint_space_mass_matrix(_plant(drive)) - _joint_space_mass_matrix(_plant(None))
    np.testing.assert_allclose(exact, want, rtol=1e-9, atol=1e-9)
    # the free acceleration test: MuJoCo's accelerations under each actuator's force, inverted; the loops are held
    # by soft constraints, which give the 30 kg joints about 1 % of compliance
    bare = _actuated_mass_matrix(_plant(None))
    added = _actuated_mass_matrix(_plant(drive)) - bare
    np.testing.assert_allclose(np.diag(added), np.diag(want), rtol=0.01)
    off = added - np.diag(np.diag(added))
    assert np.abs(off).max() < 0.01 * m_leg  # on the diagonal only: the rotor turns with its own joint
    # a kilogram on one leg alone: exactly there in MuJoCo's mass matrix (the free accelerations are not a clean
    # measure of it: the loops' soft constraints scale their regularisation with the mass they hold)
    one = _joint_space_mass_matrix(_plant(Drive(reflected_inertia=np.array([0, 0, 1.0, 0, 0, 0, 0]))))
    np.testing.assert_allclose(one - _joint_space_mass_matrix(_plant(None)), np.diag([0, 0, 1.0, 0, 0, 0, 0]),
                               atol=1e-9)


def _push(plant: Plant, extra: np.ndarray, steps: int) -> np.ndarray:
    """From rest at home, the holding force plus ``extra`` held for ``steps`` control periods: leg 0's travel."""
    plant.reset(plant.params.q_home)
    hold = plant.holding_force()
    start = plant.q[0]
    for _ in range(steps):
        plant.step(hold + extra)
    return plant.q[0] - start


def test_dry_friction_holds_below_breakaway_and_slides_against_it_above() -> None:
    coulomb = 20.0
    stuck = _plant(Drive(coulomb=np.array([coulomb, 0, 0, 0, 0, 0, 0])))
    free = _plant(None)
    e0 = np.eye(7)[0]
    sliding = _push(stuck, 2.0 * coulomb * e0, 30)
    reference = _push(free, (2.0 * coulomb - coulomb) * e0, 30)  # sliding: the friction is -coulomb exactly
    assert sliding > 0
    assert sliding == pytest.approx(reference, rel=0.02)
    below = _push(stuck, 0.8 * coulomb * e0, 30)
    assert abs(below) < 0.005 * abs(sliding)  # breakaway not reached: at rest (0.18 % creep of the stiff constraint)
    backwards = _push(stuck, -2.0 * coulomb * e0, 30)
    assert backwards == pytest.approx(-sliding, rel=0.05)


def test_the_hardware_file_gives_the_drive_and_tells_the_controller(tmp_path) -> None:
    f = tmp_path / "rig.toml"
    f.write_text('[hardware]\nname = "rig"\n[drive]\nsource = "a 100 W servo, 5 mm screw"\n'
                 "leg_rotor_inertia_kgm2 = 2e-6\nleg_lead_mm = 5.0\ntwist_reflected_inertia_kgm2 = 0.01\n"
                 "leg_coulomb_N = 10.0\nleg_viscous_Ns_per_m = 50.0\n")
    hw = load_hardware(str(f))
    info = hw.info().part("drive")
    assert info.reflected_inertia[0] == pytest.approx(2e-6 * (2 * math.pi / 5e-3) ** 2)
    assert info.reflected_inertia[6] == 0.01 and info.coulomb[:6] == (10.0,) * 6 and info.viscous[6] == 0.0
    joints = hw.mjcf_joint_attributes()
    assert joints[0] == {"armature": info.reflected_inertia[0], "frictionloss": 10.0, "damping": 50.0}
    plant = Plant(Params.nominal(), joints=joints)
    adr = plant._act_v
    np.testing.assert_allclose(plant.model.dof_armature[adr], info.reflected_inertia)
    np.testing.assert_allclose(plant.model.dof_damping[adr], [Params.nominal().friction + 50.0] * 6 + [0.0])
    np.testing.assert_allclose(plant.model.dof_frictionloss[adr], [10.0] * 6 + [0.0])
    report = analyze(RunSpec(case=2, controller="dob-hw", hardware=str(f)))
    assert report.stable is not None and "no linear model" not in report.verdict()  # the drive is in the joints
    for bad, match in (("leg_rotor_inertia_kgm2 = 2e-6\n", "go together"),
                       ("leg_reflected_inertia_kg = 1\nleg_lead_mm = 5\n", "not both"),
                       ("leg_coulomb_N = -1\n", "leg_coulomb_N must be a number in"),
                       ("torque = 1\n", "has no key .torque."),
                       ("motor_torque_constant_NmA = 0.05\nleg_lead_mm = 5\n", "needs motor_resistance_ohm"),
                       ("motor_torque_constant_NmA = 0.05\nmotor_resistance_ohm = 1\nmotor_supply_voltage_V = 0\n"
                        "leg_lead_mm = 5\ntwist_gear = 50\n", "motor_supply_voltage_V")):
        f.write_text('[hardware]\nname = "rig"\n[drive]\n' + bad)
        with pytest.raises(HardwareFileError, match=match):
            load_hardware(str(f))
    with pytest.raises(ParameterError, match="drive coulomb"):
        Drive(coulomb=-1.0)


# ----------------------------------------------------------------------------- the model's drive
def test_the_models_drive_is_mujocos_armature_and_damping_in_the_inverse_dynamics() -> None:
    """The drive's share of the actuated forces of random motions: MuJoCo's inverse dynamics with the drive on the
    joints less without, against the model's with the drive less without (``m q-ddot + b q-dot``)."""
    from vgt7sim import DynamicsModel
    from vgt7sim.model.dynamics import DriveModel
    from vgt7sim.sim.settings import PlantSettings
    from vgt7sim.validation.crosscheck import mujoco_actuated_force, random_states

    params = Params.nominal()
    inertia, viscous = np.array([2.0, 1.5, 3.0, 0.5, 2.5, 1.0, 0.01]), np.array([40.0] * 6 + [0.2])
    drive = Drive(reflected_inertia=inertia, viscous=viscous)
    settings = PlantSettings().replace(integrator="implicitfast")
    bare = Plant(params, settings)
    driven = Plant(params, settings, joints=Hardware(name="d", actuator=ActuatorChain((drive,))).mjcf_joint_attributes())
    model, model_d = DynamicsModel(params), DynamicsModel(params, drive=DriveModel(inertia, viscous, np.zeros(7)))
    rng = np.random.default_rng(5)
    worst = 0.0
    for q, qd, qdd in random_states(rng, params, 8):  # (the 10th of this seed touches a joint limit)
        mj = mujoco_actuated_force(driven, q, qd, qdd) - mujoco_actuated_force(bare, q, qd, qdd)
        ours = model_d.inverse(q, qd, qdd, check=False) - model.inverse(q, qd, qdd, check=False)
        np.testing.assert_allclose(ours, inertia * qdd + viscous * qd, rtol=1e-12, atol=1e-9)
        worst = max(worst, float(np.abs(mj - ours).max() / np.abs(ours).max()))
    assert worst < 1e-6, worst


def test_cfc_with_the_drive_it_is_told_compensates_it_and_the_fast_path_agrees() -> None:
    from vgt7sim import DynamicsModel
    from vgt7sim.control.base import Setup
    from vgt7sim.control.cfc import ComputedForceControl
    from vgt7sim.model.dynamics import DriveModel

    params = Params.nominal()
    drive = DriveModel(np.array([2.0] * 6 + [0.01]), np.array([30.0] * 6 + [0.0]), np.array([10.0] * 6 + [0.5]))
    setup = Setup(kp=np.full(7, 900.0), kv=np.full(7, 60.0))
    fast = ComputedForceControl(DynamicsModel(params, drive=drive), 1e-3, setup)
    ref = ComputedForceControl(DynamicsModel(params, "full", drive=drive), 1e-3, setup)  # the numpy route
    ref_lumped = ComputedForceControl(DynamicsModel(params, drive=drive), 1e-3, setup)
    rng = np.random.default_rng(2)
    q, qd = params.q_home + rng.normal(0, 1e-3, 7), rng.normal(0, 0.02, 7)
    args = (q, qd, params.q_home, np.zeros(7), np.zeros(7), setup.kp, setup.kv)
    f_fast, a_fast = fast.law(*args)
    f_ref, _, _ = ref_lumped.computed_force(*args)
    np.testing.assert_allclose(f_fast, f_ref, rtol=1e-12, atol=1e-9)
    bare = ComputedForceControl(DynamicsModel(params), 1e-3, setup).law(*args)[0]
    np.testing.assert_allclose(f_fast - bare, drive.inertia * a_fast + drive.friction(qd), rtol=1e-9, atol=1e-9)
    assert ref.model.terms(q, qd, check=False).mass_matrix[0, 0] > 2.0  # the full body set carries it too


def test_a_known_drive_is_compensated_and_an_unknown_one_is_not() -> None:
    """Under industrial with 2 kg behind each leg (Case 2 with forces, 0.6 s): dob-hw told the drive tracks as
    well as on the rigid drive; not told, it is several times worse (the issue's finding)."""
    from vgt7sim import run, summarize
    from vgt7sim.studies.factors import perturb_hardware

    ind = load_hardware("industrial")
    heavy = perturb_hardware(ind, {"drive_inertia": 2.0}).renamed("heavy")
    assert heavy.info().part("drive").reflected_inertia[:6] == (2.0,) * 6

    def err(hw, told):
        s = summarize(run(RunSpec(case=2, controller="dob-hw", forces=True, hardware=hw, controller_hardware=told,
                                  duration=0.6)))
        return s["rms_error_mm"]

    rigid, known, unknown = err(ind, None), err(heavy, None), err(heavy, ind)
    assert known < 1.1 * rigid
    assert unknown > 3.0 * known
