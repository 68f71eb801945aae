"""Cross-check of the virtual-work dynamics model against MuJoCo's inverse dynamics.

For a state (q, q-dot, q-ddot) of the actuated joints, the consistent motion of the whole
mechanism (all 15 joints, satisfying the four loops) comes from the closed-form passive
kinematics. MuJoCo's inverse dynamics of that motion with the constraints disabled gives the
tree forces tau (15,); their virtual work on the loop-consistent velocities, ``u = G^T tau``
with ``qvel = G q-dot`` (:func:`vgt7sim.sim.plant.joint_velocity_map`), is the actuated force that
produces the motion, since the loop-closing forces do no work (``J_eq G = 0``).

The cross-check plant uses the ``implicitfast`` integrator: the integrator does not change the
model's physics, but with the ``discrete`` integrator MuJoCo's ``qacc`` and inverse dynamics
refer to the discrete step (implicit damping folded into the metric), not to eq 15.

Each term of eq 15 is compared on its own by switching MuJoCo's gravity and damping on and off:
inertial (q-dot = 0, no gravity), velocity (q-ddot = 0, no gravity, no damping), gravity
(at rest) and friction (damping on minus off).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from vgt7sim.errors import AssemblyError, ParameterError, check_seed
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kinematics import passive_jacobian, passive_joints, passive_motion
from vgt7sim.params import Params, legs_and_twist
from vgt7sim.sim.mjcf import qpos_from_coordinates
from vgt7sim.sim.plant import Plant, joint_velocity_map
from vgt7sim.sim.settings import PlantSettings

TERMS = ("total", "inertial", "velocity", "gravity", "friction")


def crosscheck_plant(params: Params | None = None) -> Plant:
    """A plant whose ``mj_forward``/``mj_inverse`` are the continuous-time dynamics (implicitfast)."""
    return Plant(params, PlantSettings().replace(integrator="implicitfast"))


#: Step of the central difference of MuJoCo's loop Jacobian along the motion [s].
JDOT_STEP = 1e-6


def _loop_jacobian(plant: Plant, qpos: np.ndarray) -> np.ndarray:
    """MuJoCo's Jacobian of the loop-closure rows (12, nv) at ``qpos``."""
    m, d = plant.model, plant.data
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    if d.nefc != 12:
        raise RuntimeError(f"expected 12 equality rows, got nefc = {d.nefc}")
    return d.efc_J.reshape(d.nefc, m.nv).copy()


def loop_drift(plant: Plant, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """``J-dot q-dot`` (12,) of MuJoCo's loop rows at ``(qpos, qvel)``: a central difference of their Jacobian along
    ``qvel`` (step :data:`JDOT_STEP`, so an error of order its square). The plant's data is left at a shifted
    ``qpos``: set its state again before using it."""
    shifted = []
    for sign in (1.0, -1.0):
        qp = qpos.copy()
        mujoco.mj_integratePos(plant.model, qp, qvel, sign * JDOT_STEP)
        shifted.append(_loop_jacobian(plant, qp))
    return (shifted[0] - shifted[1]) @ qvel / (2.0 * JDOT_STEP)


def loop_consistent_acceleration(plant: Plant, qpos: np.ndarray, qvel: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """All joint accelerations (nv,) whose actuated part is ``qdd`` (7,) and that keep the loops closed, from
    MuJoCo's own constraint equation ``J qacc + J-dot qvel = 0`` (J-dot qvel by a central difference of J along
    ``qvel``): the passive accelerations owe nothing to the closed-form kinematics of the model."""
    m = plant.model
    jac = _loop_jacobian(plant, qpos)
    jdot_v = loop_drift(plant, qpos, qvel)
    act = plant._act_v
    passive = np.setdiff1d(np.arange(m.nv), act)
    qacc = np.zeros(m.nv)
    qacc[act] = qdd
    rhs = -(jdot_v + jac[:, act] @ qdd)
    # the out-of-plane rows of each planar loop have a zero Jacobian: least squares over the passive joints
    qacc[passive] = np.linalg.lstsq(jac[:, passive], rhs, rcond=1e-12)[0]
    return qacc


def mujoco_actuated_force(plant: Plant, q, qd, qdd, *, gravity: bool = True, damping: bool = True) -> np.ndarray:
    """Actuated forces (7,) [N, N m] that MuJoCo's inverse dynamics assigns to a consistent motion.

    Args:
        plant: the MuJoCo plant (its model and data are used, then restored).
        q, qd, qdd: actuated positions, velocities, accelerations (7,).
        gravity: include gravity.
        damping: include joint damping (the legs' viscous friction).
    """
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    x, xd, _ = passive_motion(q, qd, qdd, plant.params)  # positions and velocities; accelerations from MuJoCo
    m, d = plant.model, plant.data
    qpos, qvel = d.qpos.copy(), d.qvel.copy()
    qpos[plant._qadr] = qpos_from_coordinates(q, x)
    qvel[plant._vadr] = qpos_from_coordinates(qd, xd)
    qacc = loop_consistent_acceleration(plant, qpos, qvel, qdd)
    saved = m.opt.disableflags
    try:
        m.opt.disableflags = saved | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        if not gravity:
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_GRAVITY
        if not damping:
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_DAMPER
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        d.qacc[:] = qacc
        mujoco.mj_inverse(m, d)
        tau = d.qfrc_inverse[plant._vadr].copy()
    finally:
        m.opt.disableflags = saved
    g = joint_velocity_map(passive_jacobian(q, plant.params))
    return g.T @ tau


def mujoco_terms(plant: Plant, q, qd, qdd) -> dict[str, np.ndarray]:
    """MuJoCo's value of each term of eq 15 (7,) for one state; keys are :data:`TERMS`."""
    zero = np.zeros(7)
    f = mujoco_actuated_force
    with_damping = f(plant, q, qd, zero, gravity=False, damping=True)
    without = f(plant, q, qd, zero, gravity=False, damping=False)
    return {
        "total": f(plant, q, qd, qdd),
        "inertial": f(plant, q, zero, qdd, gravity=False),
        "velocity": without,
        "gravity": f(plant, q, zero, zero, gravity=True),
        "friction": with_damping - without,
    }


def model_terms(model: DynamicsModel, q, qd, qdd) -> dict[str, np.ndarray]:
    """The dynamics model's value of each term of eq 15 (7,) for one state."""
    t = model.terms(q, qd)
    inertial = t.mass_matrix @ np.asarray(qdd, float)
    return {"total": inertial + t.bias, "inertial": inertial, "velocity": t.velocity, "gravity": t.gravity,
            "friction": t.friction}


def random_states(rng: np.random.Generator, params: Params, n: int, *, leg_speed: float = 0.5,
                  leg_accel: float = 10.0, twist_speed: float = 2.0, twist_accel: float = 20.0):
    """``n`` random states (q, q-dot, q-ddot) within the limits and assemblable.

    Yields tuples of (7,) arrays. Leg speeds up to ``leg_speed`` [m/s] and accelerations up to
    ``leg_accel`` [m/s^2]; the twist up to ``twist_speed`` [rad/s] and ``twist_accel`` [rad/s^2].
    """

    made = 0
    vmax = legs_and_twist(leg_speed, twist_speed)
    amax = legs_and_twist(leg_accel, twist_accel)
    while made < n:
        q = rng.uniform(params.lower, params.upper)
        try:
            passive_joints(q, params)
        except AssemblyError:
            continue
        made += 1
        yield q, rng.uniform(-vmax, vmax), rng.uniform(-amax, amax)


@dataclass(frozen=True)
class CrosscheckReport:
    """Relative errors ``|F_model - F_mujoco| / |F_mujoco|`` over a set of states.

    Attributes:
        states: number of states.
        seed: seed of the state generator.
        errors: body set -> term -> array of per-state relative errors.
        lumped_vs_full: per-state relative difference of the total force, lumped vs full model.
        force_scale: median |F| of each term in MuJoCo [N].
    """

    states: int
    seed: int
    errors: dict[str, dict[str, np.ndarray]]
    lumped_vs_full: np.ndarray
    force_scale: dict[str, float]

    def summary(self) -> dict:
        """JSON-ready max and median of every error."""
        out: dict = {"states": self.states, "seed": self.seed, "force_scale_N": self.force_scale}
        for name, per in self.errors.items():
            out[name] = {t: {"max": float(e.max()), "median": float(np.median(e))} for t, e in per.items()}
        out["lumped_vs_full_total"] = {"max": float(self.lumped_vs_full.max()),
                                       "median": float(np.median(self.lumped_vs_full))}
        return out

    def table(self) -> str:
        """A plain-text table of the report."""
        lines = [f"virtual-work model vs MuJoCo mj_inverse: {self.states} random states (seed {self.seed})",
                 "relative error |F_model - F_mujoco| / |F_mujoco|", "",
                 f"{'body set':10s} {'term':10s} {'max':>11s} {'median':>11s}   median |F| [N]"]
        for name, per in self.errors.items():
            for term, e in per.items():
                lines.append(f"{name:10s} {term:10s} {e.max():11.3e} {np.median(e):11.3e}   "
                             f"{self.force_scale[term]:.4g}")
        lines += ["", f"lumped vs full (what the paper's controller does not know): total force differs by "
                      f"{np.median(self.lumped_vs_full):.3%} (median), {self.lumped_vs_full.max():.3%} (max)"]
        return "\n".join(lines)


#: The most random states a cross-check takes (about a millisecond each: some two minutes here).
MAX_STATES = 100_000


def crosscheck(*, states: int = 200, seed: int = 0, params: Params | None = None,
               body_sets: tuple[str, ...] = ("full", "lumped"),
               progress: Callable[[str], None] | None = None) -> CrosscheckReport:
    """Compare the dynamics model's terms with MuJoCo's on random states.

    Args:
        states: number of random states, 1 to :data:`MAX_STATES`.
        seed: seed of the generator of states.
        params: parameters of both the plant and the models (nominal if None).
        body_sets: which body sets to compare.
        progress: called now and then with a status line.
    """
    check_seed(seed)
    if isinstance(states, bool) or not isinstance(states, (int, np.integer)) or not 1 <= states <= MAX_STATES:
        raise ParameterError(f"states must be an integer in [1, {MAX_STATES}], got {states!r}")
    params = params or Params.nominal()
    plant = crosscheck_plant(params)
    models = {name: DynamicsModel(params, name) for name in body_sets}
    rng = np.random.default_rng(seed)
    errors = {name: {t: [] for t in TERMS} for name in body_sets}
    scale = {t: [] for t in TERMS}
    lvf = []
    last = time.perf_counter()
    for i, (q, qd, qdd) in enumerate(random_states(rng, params, states)):
        if progress is not None and time.perf_counter() - last > 2.0:
            last = time.perf_counter()
            progress(f"    state {i} of {states}")
        ref = mujoco_terms(plant, q, qd, qdd)
        for t in TERMS:
            scale[t].append(np.linalg.norm(ref[t]))
        totals = {}
        for name, model in models.items():
            mine = model_terms(model, q, qd, qdd)
            totals[name] = mine["total"]
            for t in TERMS:
                errors[name][t].append(np.linalg.norm(mine[t] - ref[t]) / np.linalg.norm(ref[t]))
        if "full" in totals and "lumped" in totals:
            lvf.append(np.linalg.norm(totals["lumped"] - totals["full"]) / np.linalg.norm(totals["full"]))
    return CrosscheckReport(
        states=states, seed=seed,
        errors={n: {t: np.array(v) for t, v in per.items()} for n, per in errors.items()},
        lumped_vs_full=np.array(lvf) if lvf else np.zeros(1),
        force_scale={t: float(np.median(v)) for t, v in scale.items()},
    )


@dataclass(frozen=True)
class ForwardConsistency:
    """Forward check of one state: the model's inverse forces applied to the MuJoCo plant.

    Attributes:
        mujoco: |q-ddot_mujoco - q-ddot| / |q-ddot| on the actuated joints, from ``mj_forward``.
        soft_prediction: the same residual predicted by MuJoCo's soft-constraint equations
            ``M a = tau + J^T f``, ``J a + R f = a_ref`` (its own M, J, R, a_ref).
        hard: the residual with rigid loops (R = 0, a_ref = -J-dot q-dot): what remains of the
            model's error once the constraint softness is taken out.
        softness_explains: |q-ddot_mujoco - a_soft| / |q-ddot| (the part softness does not explain).
    """

    mujoco: float
    soft_prediction: float
    hard: float
    softness_explains: float


def _constrained_solver(plant: Plant):
    """``solve(reg, aref) -> qacc (nv,)``: MuJoCo's equations of motion with the loop rows of the current
    ``mj_forward`` state, ``M a - J^T f = qfrc_smooth``, ``J a + reg f = aref`` (reg = 0: rigid loops)."""
    m, d = plant.model, plant.data
    nv, nefc = m.nv, d.nefc
    mass = np.zeros((nv, nv))
    col = np.zeros(nv)
    for i in range(nv):
        e = np.zeros(nv)
        e[i] = 1.0
        mujoco.mj_mulM(m, d, col, e)
        mass[:, i] = col
    if nefc != 12 or d.efc_J.size != nefc * nv:
        raise RuntimeError(f"expected 12 dense equality rows, got nefc = {nefc}")
    jac = d.efc_J.reshape(nefc, nv).copy()
    tau = d.qfrc_smooth.copy()

    def solve(reg: np.ndarray, aref: np.ndarray) -> np.ndarray:
        kkt = np.block([[mass, -jac.T], [jac, np.diag(reg)]])
        # the out-of-plane rows of each planar loop have a zero Jacobian: least squares handles them
        sol = np.linalg.lstsq(kkt, np.concatenate((tau, aref)), rcond=1e-14)[0]
        return sol[:nv]

    solve.jac = jac  # type: ignore[attr-defined]
    return solve


def rigid_acceleration_at_rest(plant: Plant) -> np.ndarray:
    """The actuated accelerations (7,) MuJoCo's model gives with rigid loops, for the plant at rest with the
    forces last :meth:`~vgt7sim.sim.plant.Plant.apply`-ed: at rest the loop rows read ``J a = 0``, so nothing of
    the closed-form kinematics enters (a reference for the model's forward dynamics, tool force included)."""
    if np.any(plant.data.qvel != 0.0):
        raise ValueError("rigid_acceleration_at_rest needs the plant at rest (qvel = 0)")
    mujoco.mj_forward(plant.model, plant.data)
    qacc = _constrained_solver(plant)(np.zeros(plant.data.nefc), np.zeros(plant.data.nefc))
    return qacc[plant._act_v]


def forward_consistency(plant: Plant, model: DynamicsModel, q, qd, qdd) -> ForwardConsistency:
    """Apply the model's inverse forces for (q, q-dot, q-ddot) to the plant and compare accelerations."""
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    m, d = plant.model, plant.data
    force = model.inverse(q, qd, qdd)
    plant.reset(q, qd)
    d.ctrl[:] = force
    mujoco.mj_forward(m, d)
    act = plant._act_v
    a_mj = d.qacc.copy()
    nefc = d.nefc
    solve = _constrained_solver(plant)
    a_soft = solve(d.efc_R.copy(), d.efc_aref.copy())
    _, _, xdd = passive_motion(q, qd, qdd, plant.params)
    a_consistent = np.zeros(m.nv)
    a_consistent[plant._vadr] = qpos_from_coordinates(qdd, xdd)
    a_hard = solve(np.zeros(nefc), solve.jac @ a_consistent)
    scale = np.linalg.norm(qdd)
    return ForwardConsistency(
        mujoco=float(np.linalg.norm(a_mj[act] - qdd) / scale),
        soft_prediction=float(np.linalg.norm(a_soft[act] - qdd) / scale),
        hard=float(np.linalg.norm(a_hard[act] - qdd) / scale),
        softness_explains=float(np.linalg.norm(a_mj[act] - a_soft[act]) / scale),
    )


def mujoco_mass_and_bias(plant: Plant, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """M (7, 7) and C (7,) in the actuated coordinates, computed from MuJoCo.

    ``M = G^T M_tree G`` and ``C = G^T tau(q, q-dot, q-ddot = 0)``, with the tree inverse
    dynamics of the loop-consistent motion. The reference that the benchmark times the model
    against.
    """
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    m, d = plant.model, plant.data
    g = joint_velocity_map(passive_jacobian(q, plant.params))
    bias = mujoco_actuated_force(plant, q, qd, np.zeros(7))
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    full = full[np.ix_(plant._vadr, plant._vadr)]
    return g.T @ full @ g, bias
