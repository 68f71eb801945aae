"""Closed-form kinematics against MuJoCo and against finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import random_configurations

from vgt7sim import (
    AssemblyError,
    JointLimitError,
    ParameterError,
    Params,
    forward_kinematics,
    frame_motion,
    passive_jacobian,
    passive_joints,
    passive_motion,
    tip_bias,
    tip_jacobian,
    tip_jets,
)
from vgt7sim.model.kinematics import _tip_jets_vectorised
from vgt7sim.sim.plant import Plant, joint_velocity_map


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(Params.nominal())


@pytest.fixture(scope="module")
def configs() -> np.ndarray:
    return random_configurations(np.random.default_rng(7), Params.nominal(), 200, margin=1e-3)


def test_convention_anchor_of_the_spec(params: Params) -> None:
    pose = forward_kinematics([0.26, 0.26, 0.3124, 0.26, 0.26, 0.3124, 0.0], params)
    np.testing.assert_allclose(pose.tip, [1.36e-5, -8.39e-6, 0.617591], atol=5e-7)  # printed to 3-6 digits
    # The spec prints theta1 = theta2 = -1.15e-3; the value is in degrees (-2.009e-5 rad).
    assert np.degrees(pose.passive[3]) == pytest.approx(-1.15e-3, abs=5e-6)
    assert pose.passive[7] == pytest.approx(pose.passive[3], abs=1e-15)


def test_forward_kinematics_equals_mujoco(plant: Plant, configs: np.ndarray, params: Params) -> None:
    worst = {"tip": 0.0, "rot": 0.0, "viol": 0.0, "frames": 0.0}
    d = plant.data
    for q in configs:
        plant.reset(q)
        pose = forward_kinematics(q, params)
        worst["tip"] = max(worst["tip"], np.abs(pose.tip - plant.tip).max())
        ee = d.body("end_effector").xmat.reshape(3, 3)
        worst["rot"] = max(worst["rot"], np.abs(pose.rotation - ee).max(), np.abs(pose.rotation - plant.tip_rotation).max())
        worst["viol"] = max(worst["viol"], plant.loop_violation())
        for name, pos, rot in (("platform1", pose.o1, pose.c01), ("platform2", pose.o2, pose.c02)):
            worst["frames"] = max(worst["frames"], np.abs(d.body(name).xpos - pos).max(),
                                  np.abs(d.body(name).xmat.reshape(3, 3) - rot).max())
    assert worst["tip"] <= 1e-9
    assert worst["rot"] <= 1e-9
    assert worst["frames"] <= 1e-9
    assert worst["viol"] <= 1e-12


def test_batch_equals_single(configs: np.ndarray, params: Params) -> None:
    batch = forward_kinematics(configs[:20], params)
    for i, q in enumerate(configs[:20]):
        single = forward_kinematics(q, params)
        np.testing.assert_array_equal(batch.tip[i], single.tip)
        np.testing.assert_array_equal(batch.passive[i], single.passive)


def test_compiled_fast_path_equals_the_vectorised_reference(configs: np.ndarray, params: Params,
                                                          rng: np.random.Generator) -> None:
    """tip_jets takes the compiled path for one configuration; it must give the same numbers."""
    qd = rng.uniform(-0.5, 0.5, configs.shape)
    ref = _tip_jets_vectorised(configs, qd, params)
    for i in range(len(configs)):
        fast = tip_jets(configs[i], qd[i], params)
        for name in ("pos", "jac", "vel", "bias"):
            a, b = getattr(fast, name), getattr(ref, name)[i]
            assert np.abs(a - b).max() <= 1e-13 * max(1.0, np.abs(b).max()), name
    # the generic frame composition agrees with the tip-only one
    fm = frame_motion(configs, qd, params, legs=False)
    k = fm.index("tip")
    np.testing.assert_allclose(fm.jv[:, k], ref.jac, atol=1e-14)
    np.testing.assert_allclose(fm.bias_v[:, k], ref.bias, atol=1e-13)
    np.testing.assert_allclose(fm.pos[:, k], ref.pos, atol=1e-15)


def _central(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = [(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(7)]
    return np.stack(cols, axis=-1)


def test_tip_jacobian_equals_finite_differences(configs: np.ndarray, params: Params) -> None:
    for q in configs[:50]:
        jac = tip_jacobian(q, params)
        fd = _central(lambda x: forward_kinematics(x, params, check=False).tip, q)
        assert np.linalg.norm(jac - fd) <= 1e-6 * np.linalg.norm(jac)
        np.testing.assert_array_equal(jac[:, 6], 0.0)


def test_tip_jacobian_equals_mujoco_through_the_loop_null_space(plant: Plant, configs: np.ndarray,
                                                                 params: Params) -> None:
    for q in configs[:50]:
        plant.reset(q)
        g = joint_velocity_map(passive_jacobian(q, params))
        assert np.abs(plant.loop_jacobian() @ g).max() < 1e-12
        mj = plant.site_jacobian("tip") @ g
        np.testing.assert_allclose(tip_jacobian(q, params), mj, atol=1e-12)


def test_passive_jacobian_equals_finite_differences(configs: np.ndarray, params: Params) -> None:
    for q in configs[:50]:
        fd = _central(lambda x: passive_joints(x, params, check=False), q)
        np.testing.assert_allclose(passive_jacobian(q, params), fd, atol=1e-6 * np.abs(fd).max())


def test_every_body_frame_and_jacobian_equals_mujoco(plant: Plant, configs: np.ndarray, params: Params) -> None:
    d, m = plant.data, plant.model
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for q in configs[:30]:
        plant.reset(q)
        fm = frame_motion(q, np.zeros(7), params)
        g = joint_velocity_map(passive_jacobian(q, params))
        for i, name in enumerate(fm.names):
            if name == "tip":
                continue
            body = m.body(name).id
            np.testing.assert_allclose(fm.pos[i], d.xpos[body], atol=1e-12, err_msg=name)
            np.testing.assert_allclose(fm.rot[i], d.xmat[body].reshape(3, 3), atol=1e-12, err_msg=name)
            mujoco.mj_jacBody(m, d, jacp, jacr, body)
            np.testing.assert_allclose(fm.jv[i], jacp[:, plant._vadr] @ g, atol=1e-11, err_msg=name)
            np.testing.assert_allclose(fm.jw[i], jacr[:, plant._vadr] @ g, atol=1e-11, err_msg=name)


def test_acceleration_bias_equals_finite_differences(configs: np.ndarray, params: Params,
                                                     rng: np.random.Generator) -> None:
    """Along q(t) = q + qd t + qdd t^2/2, every frame's acceleration is jv qdd + bias."""
    h = 1e-5
    for q in configs[:20]:
        qd = rng.uniform(-0.5, 0.5, 7)
        qdd = rng.uniform(-10, 10, 7)
        fm = frame_motion(q, qd, params)

        def pos_rot(t: float):
            x = frame_motion(q + qd * t + 0.5 * qdd * t * t, np.zeros(7), params, check=False)
            return x.pos, x.rot

        (pp, rp), (p0, r0), (pm, rm) = pos_rot(h), pos_rot(0.0), pos_rot(-h)
        acc_fd = (pp - 2 * p0 + pm) / h**2
        acc = np.einsum("nij,j->ni", fm.jv, qdd) + fm.bias_v
        np.testing.assert_allclose(acc, acc_fd, atol=2e-4 * max(1.0, np.abs(acc).max()))
        vel = np.einsum("nij,j->ni", fm.jv, qd)
        np.testing.assert_allclose(fm.vel, vel, atol=1e-13)
        # angular velocity from dR/dt R^T and angular acceleration by differencing omega
        def omega(t: float) -> np.ndarray:
            x = frame_motion(q + qd * t + 0.5 * qdd * t * t, qd + qdd * t, params, check=False)
            return x.omega
        alpha_fd = (omega(h) - omega(-h)) / (2 * h)
        alpha = np.einsum("nij,j->ni", fm.jw, qdd) + fm.bias_w
        np.testing.assert_allclose(alpha, alpha_fd, atol=1e-6 * max(1.0, np.abs(alpha).max()))
        w_fd = (rp - rm) / (2 * h) @ np.swapaxes(r0, -1, -2)
        np.testing.assert_allclose(fm.omega[:, 0], w_fd[:, 2, 1], atol=1e-6)
        np.testing.assert_allclose(fm.omega[:, 2], w_fd[:, 1, 0], atol=1e-6)
        # the tip's J-dot q-dot
        jp = tip_jacobian(q + h * qd, params, check=False)
        jm = tip_jacobian(q - h * qd, params, check=False)
        bias = tip_bias(q, qd, params)
        assert np.linalg.norm(bias - (jp - jm) @ qd / (2 * h)) <= 1e-7 * max(1.0, np.linalg.norm(bias))


def test_passive_accelerations_equal_finite_differences(configs: np.ndarray, params: Params,
                                                         rng: np.random.Generator) -> None:
    h = 1e-5
    for q in configs[:30]:
        qd, qdd = rng.uniform(-0.5, 0.5, 7), rng.uniform(-10, 10, 7)
        x, xd, xdd = passive_motion(q, qd, qdd, params)
        path = [passive_joints(q + qd * t + 0.5 * qdd * t * t, params, check=False) for t in (-h, 0.0, h)]
        np.testing.assert_array_equal(x, path[1])
        np.testing.assert_allclose(xd, (path[2] - path[0]) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(xdd, (path[2] - 2 * path[1] + path[0]) / h**2, atol=1e-3)


def test_out_of_limits_is_an_error_naming_joint_and_value(params: Params, plant: Plant) -> None:
    q = params.q_home.copy()
    q[4] = 0.35
    for call in (lambda: forward_kinematics(q, params), lambda: passive_joints(q, params),
                 lambda: tip_jacobian(q, params), lambda: plant.reset(q)):
        with pytest.raises(JointLimitError, match=r"v2 = 0\.35 is outside its limits \[0\.2, 0\.32\]"):
            call()


def test_unassemblable_legs_are_an_error_never_a_nan(params: Params, plant: Plant) -> None:
    q = params.q_home.copy()
    q[0], q[2] = 0.20, 0.40  # p1 > s1 + 2d: the triangle (s1, 2d, p1) does not exist
    with pytest.raises(AssemblyError, match=r"module 1 .*s1 = 0\.2 m.*p1 = 0\.4 m.*\(s1, 2d = 0\.15, p1\)"):
        forward_kinematics(q, params)
    with pytest.raises(AssemblyError, match="module 1"):
        plant.reset(q)
    batch = np.tile(params.q_home, (5, 1))
    batch[3, 3:6] = (0.30, 0.20, 0.40)  # p2 = 2b + v2: degenerate triangle (2b, v2, p2)
    with pytest.raises(AssemblyError, match=r"module 2 cannot be assembled at batch index \(3,\).*\(2b = 0\.2, v2, p2\)"):
        forward_kinematics(batch, params)


def test_non_finite_input_is_an_error(params: Params) -> None:
    q = params.q_home.copy()
    q[2] = np.nan
    with pytest.raises(ParameterError, match="q must be finite"):
        forward_kinematics(q, params)


def test_tip_hessian_against_central_differences_of_the_jacobian(params) -> None:
    """d^2 P_k / dq_i dq_j from polarisation of the bias, against central differences of the analytic
    Jacobian (itself checked against differences of the tip), at random configurations."""
    from vgt7sim.model.kinematics import tip_hessian

    qs = random_configurations(np.random.default_rng(17), params, 5, margin=0.01)
    h = 1e-6
    for q in qs:
        hess = tip_hessian(q, params)
        fd = np.zeros((3, 7, 7))
        for j in range(7):
            e = np.zeros(7)
            e[j] = h
            fd[:, :, j] = (tip_jacobian(q + e, params, check=False) - tip_jacobian(q - e, params, check=False)) / (2 * h)
        np.testing.assert_allclose(hess, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())
        np.testing.assert_allclose(hess, np.swapaxes(hess, 1, 2), atol=1e-12)  # symmetric
