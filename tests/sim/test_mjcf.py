"""The MJCF: generated from Params, current on disk, named, 7 DOF, warning-free."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import random_configurations

from vgt7sim import Params
from vgt7sim.model.kinematics import passive_jacobian
from vgt7sim.sim import mjcf
from vgt7sim.sim.plant import Plant, joint_velocity_map
from vgt7sim.sim.settings import PlantSettings

MJCF = Path(__file__).resolve().parents[2] / "mjcf"


def test_committed_mjcf_is_current() -> None:
    assert (MJCF / mjcf.ROBOT_FILE).read_text() == mjcf.robot_xml(), "run `vgt7sim mjcf` to regenerate"
    assert (MJCF / mjcf.SCENE_FILE).read_text() == mjcf.scene_xml(), "run `vgt7sim mjcf` to regenerate"


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(MJCF / mjcf.SCENE_FILE))


def test_scene_compiles_and_steps_without_any_warning(scene: mujoco.MjModel) -> None:
    messages: list[str] = []
    mujoco.set_mju_user_warning(messages.append)
    try:
        model = mujoco.MjModel.from_xml_path(str(MJCF / mjcf.SCENE_FILE))
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
        data.ctrl[:6] = 25.0  # roughly holds the platforms up
        for _ in range(500):
            mujoco.mj_step(model, data)
    finally:
        from vgt7sim.sim import mujoco_log

        mujoco.set_mju_user_warning(mujoco_log._on_mujoco_warning)  # vgt7sim's own handler, as on import
    assert messages == []
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert np.all(np.isfinite(data.qpos))


def test_everything_is_named(scene: mujoco.MjModel) -> None:
    m = scene
    for kind, count in ((mujoco.mjtObj.mjOBJ_BODY, m.nbody), (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
                        (mujoco.mjtObj.mjOBJ_SITE, m.nsite), (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
                        (mujoco.mjtObj.mjOBJ_EQUALITY, m.neq), (mujoco.mjtObj.mjOBJ_CAMERA, m.ncam)):
        start = 1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0  # body 0 is the world
        for i in range(start, count):
            assert mujoco.mj_id2name(m, kind, i), f"unnamed {kind} {i}"
    assert [m.actuator(i).name for i in range(m.nu)] == list(mjcf.ACTUATED_JOINTS)
    assert sorted(m.joint(i).name for i in range(m.njnt)) == sorted(mjcf.JOINT_NAMES)
    assert [m.equality(i).name for i in range(m.neq)] == list(mjcf.EQUALITY_NAMES)
    assert all(m.eq_type[i] == mujoco.mjtEq.mjEQ_CONNECT for i in range(m.neq))
    assert {m.camera(i).name for i in range(m.ncam)} == set(mjcf.CAMERAS)
    assert m.nkey == 1 and m.key(0).name == "home"
    np.testing.assert_array_equal(m.key_qpos[0], m.qpos0)


def test_no_contacts_inside_the_mechanism(scene: mujoco.MjModel) -> None:
    robot = [i for i in range(scene.ngeom) if scene.geom_bodyid[i] != 0]
    assert robot
    assert all(scene.geom_contype[i] == 0 and scene.geom_conaffinity[i] == 0 for i in robot)


def test_mechanism_has_seven_dof_everywhere(params: Params, rng: np.random.Generator) -> None:
    plant = Plant(params)
    for q in random_configurations(rng, params, 50):
        plant.reset(q)
        jeq = plant.loop_jacobian()
        sv = np.linalg.svd(jeq, compute_uv=False)
        rank = int(np.sum(sv > 1e-9 * sv[0]))
        assert plant.model.nv - rank == 7
        # and the closed-form velocity map spans exactly that null space
        g = joint_velocity_map(passive_jacobian(q, params))
        assert np.abs(jeq @ g).max() < 1e-12
        assert np.linalg.matrix_rank(g) == 7


def _full_inertia(model: mujoco.MjModel, body: int) -> np.ndarray:
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[body])
    rot = rot.reshape(3, 3)
    return rot @ np.diag(model.body_inertia[body]) @ rot.T


@pytest.mark.parametrize("scale", [1.0, 1.3])
def test_mjcf_numbers_trace_to_params(scale: float) -> None:
    base = Params.nominal()
    p = base.replace(platform1=base.platform1.scaled(scale), friction=200.0 * scale,
                     h1=0.1 * scale, gravity=9.81 * scale)
    m = mjcf.load_model(p, PlantSettings())
    for name, body in (("platform1", p.platform1), ("platform2", p.platform2),
                       ("end_effector", p.end_effector_total())):
        i = m.body(name).id
        assert m.body_mass[i] == pytest.approx(body.mass, rel=1e-14)
        np.testing.assert_allclose(m.body_ipos[i], body.com, atol=1e-15)
        np.testing.assert_allclose(_full_inertia(m, i), body.inertia_matrix(), atol=1e-12)
    for name in mjcf.LEG_BODIES:
        i = m.body(name).id
        mass = p.leg.rod_mass if name.endswith("rod") else p.leg.cylinder_mass
        assert m.body_mass[i] == mass
        assert sorted(m.body_inertia[i]) == pytest.approx(sorted(
            [p.leg.axial_inertia(mass)] + [p.leg.transverse_inertia(mass)] * 2), rel=1e-12)
        offset = p.leg.cylinder_com if name.endswith("cylinder") else p.leg.rod_com_from_end
        assert np.linalg.norm(m.body_ipos[i]) == pytest.approx(offset, rel=1e-14)
    for i, name in enumerate(mjcf.ACTUATED_JOINTS):
        j = m.joint(name)
        assert m.dof_damping[j.dofadr[0]] == (p.friction if i < 6 else 0.0)
        np.testing.assert_array_equal(m.jnt_range[j.id], [p.q_min[i], p.q_max[i]])
    assert m.site("tip").pos[2] == p.h1
    assert m.opt.gravity[2] == -p.gravity
    assert np.count_nonzero(m.dof_damping) == 6
