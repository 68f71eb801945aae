"""A second engine: Pinocchio's closed-loop dynamics against MuJoCo's and against the virtual-work model (eq 15).

Pinocchio reads the plant's own MJCF (:func:`vgt7sim.sim.mjcf.robot_xml`) with ``buildModelAndConstraintsFromMJCF``:
the 15-joint tree and the four ``connect`` loops as point-anchor constraints. Pinocchio 4.1 refuses a body with
neither an inertia nor a geom it may weigh, and the welded ``base`` has geoms only (``inertiafromgeom="false"``):
the copy Pinocchio reads (a file in a temporary folder, removed at once: Pinocchio reads MJCF from files only) gives
it a unit inertia, which a body welded to the world leaves without effect. The
anchors Pinocchio builds from the connects' sites close the loops to round-off at assembled states (tested).

For each random state (q, q-dot, q-ddot) within the limits (:func:`~vgt7sim.validation.crosscheck.random_states`),
assembled by the closed-form kinematics:

- **Forward.** The model's eq-15 force ``u`` (``full`` body set) for q-ddot is applied to both engines. Pinocchio's
  ``constraintDynamics`` (rigid loops, a proximal solve) gives the accelerations of all 15 joints, and its
  loop-constrained ABA (``lcaba``) gives them again. They are compared
  with MuJoCo's rigid-loop accelerations from its own ``M``, ``qfrc_smooth`` and loop Jacobian ``J`` with
  ``J a = -J-dot q-dot`` (:func:`~vgt7sim.validation.crosscheck.loop_drift`), and with q-ddot itself. MuJoCo's
  ``mj_forward`` acceleration is reported beside them: its loops are soft (``J a + R f = a_ref``), and ``a_ref``
  corrects a loop error after it appears rather than holding ``J-dot q-dot``, so no stiffness makes it rigid.
- **Inverse.** Pinocchio's RNEA of the cut-open tree for the loop-consistent motion, with the legs' damping, is
  ``S u + J_c^T lambda``: the actuated forces ``u`` and the loop forces ``lambda`` by least squares over
  Pinocchio's own constraint Jacobian ``J_c``. Compared with eq 15 (``full`` and ``lumped``).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from vgt7sim.errors import ParameterError, check_seed
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kinematics import passive_motion
from vgt7sim.params import Params
from vgt7sim.sim.mjcf import ACTUATED_JOINTS, qpos_from_coordinates, robot_xml
from vgt7sim.sim.plant import Plant
from vgt7sim.validation.crosscheck import _constrained_solver, crosscheck_plant, loop_drift, random_states

#: The most states a Pinocchio cross-check takes (a few milliseconds each).
MAX_STATES = 10_000
#: The welded base's inertial in the copy Pinocchio reads (the base has geoms only).
_BASE_INERTIAL = '<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'


def _pin():
    try:
        import pinocchio
    except ImportError:
        raise ParameterError("crosscheck --engine pinocchio needs Pinocchio: pip install 'vgt7sim[pin]' (the `pin` "
                            "package)") from None
    return pinocchio


@dataclass
class PinocchioModel:
    """Pinocchio's model of the plant, its loops as rigid point constraints, and the actuated joints' velocity
    indices (7,) in the order of q."""

    model: object
    data: object
    constraints: object
    constraint_data: object
    actuated: np.ndarray
    version: str
    _lcaba: tuple | None = None

    @classmethod
    def from_mjcf(cls, params: Params, settings) -> PinocchioModel:
        pin = _pin()
        xml = robot_xml(params, settings)
        head = '<body name="base" childclass="vgt7">'
        if xml.count(head) != 1:
            raise RuntimeError("the MJCF's base body is not where the Pinocchio copy expects it")
        with tempfile.TemporaryDirectory(prefix="vgt7sim-pin-") as tmp:
            path = Path(tmp) / "vgt7.xml"
            path.write_text(xml.replace(head, head + _BASE_INERTIAL))
            model, anchors, frames = pin.buildModelAndConstraintsFromMJCF(str(path))
        if len(anchors) != 4 or len(frames) != 0:
            raise RuntimeError(f"Pinocchio read {len(anchors)} point and {len(frames)} frame constraints; expected 4, 0")
        rigid = pin.StdVec_RigidConstraintModel()
        for c in anchors:
            rigid.append(pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, c.joint1_id, c.joint1_placement,
                                                  c.joint2_id, c.joint2_placement, pin.ReferenceFrame.LOCAL))
        datas = pin.StdVec_RigidConstraintData()
        for c in rigid:
            datas.append(c.createData())
        data = model.createData()
        pin.initConstraintDynamics(model, data, rigid, datas)
        actuated = np.array([model.joints[model.getJointId(n)].idx_v for n in ACTUATED_JOINTS])
        return cls(model, data, rigid, datas, actuated, pin.__version__)

    def _tau(self, qvel: np.ndarray, u: np.ndarray) -> np.ndarray:
        tau = -self.model.damping * qvel
        tau[self.actuated] += u
        return tau

    def forward_lcaba(self, qpos: np.ndarray, qvel: np.ndarray, u: np.ndarray) -> np.ndarray:
        """As :meth:`forward`, by the loop-constrained articulated-body algorithm (``lcaba``). Its proximal weight is
        1e-4: two of each planar loop's six rows are redundant, and a weight of 1e-8 leaves errors of 1e-7."""
        pin = _pin()
        m = self.model
        if self._lcaba is None:
            data = m.createData()
            pin.computeJointMinimalOrdering(m, data, self.constraints)
            datas = pin.StdVec_RigidConstraintData()
            for c in self.constraints:
                datas.append(c.createData())
            self._lcaba = (data, datas)
        data, datas = self._lcaba
        return pin.lcaba(m, data, qpos, qvel, self._tau(qvel, u), self.constraints, datas,
                         pin.ProximalSettings(1e-14, 1e-4, 100)).copy()

    def forward(self, qpos: np.ndarray, qvel: np.ndarray, u: np.ndarray) -> np.ndarray:
        """All joint accelerations (nv,) with the loops rigid, under actuated forces ``u`` (7,) and the damping."""
        pin = _pin()
        prox = pin.ProximalSettings(1e-14, 1e-10, 100)
        return pin.constraintDynamics(self.model, self.data, qpos, qvel, self._tau(qvel, u), self.constraints,
                                      self.constraint_data, prox).copy()

    def inverse(self, qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray) -> tuple[np.ndarray, float]:
        """The actuated forces (7,) of a loop-consistent motion, from the RNEA of the cut-open tree and the loop
        forces by least squares; and the residual of that fit relative to the tree forces (0 for a consistent
        motion)."""
        pin = _pin()
        m, d = self.model, self.data
        tau = pin.rnea(m, d, qpos, qvel, qacc) + m.damping * qvel
        pin.computeJointJacobians(m, d, qpos)
        for c, cd in zip(self.constraints, self.constraint_data, strict=True):
            c.calc(m, d, cd)  # the anchors' placements at qpos: without it the Jacobian is of the last state solved
        jac = pin.getConstraintsJacobian(m, d, self.constraints, self.constraint_data)
        select = np.zeros((m.nv, 7))
        select[self.actuated, np.arange(7)] = 1.0
        basis = np.hstack([select, jac.T])
        sol = np.linalg.lstsq(basis, tau, rcond=1e-12)[0]
        return sol[:7], float(np.linalg.norm(basis @ sol - tau) / np.linalg.norm(tau))

    def loop_gap(self, qpos: np.ndarray) -> float:
        """The largest distance between a loop's two anchors at ``qpos`` [m]."""
        pin = _pin()
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, qpos)
        return max(float(np.linalg.norm(d.oMi[c.joint1_id].act(c.joint1_placement).translation
                                        - d.oMi[c.joint2_id].act(c.joint2_placement).translation))
                   for c in self.constraints)


#: The report's columns: name -> what it compares.
COLUMNS = {
    "forward_vs_mujoco_rigid": "Pinocchio's constrained forward dynamics vs MuJoCo's rigid-loop solve, all 15 q-ddot",
    "lcaba_vs_constraint": "Pinocchio's lcaba vs its constraintDynamics, all 15 q-ddot",
    "forward_vs_model": "Pinocchio's actuated q-ddot vs the q-ddot eq 15's force was computed for",
    "mujoco_soft_vs_rigid": "MuJoCo's mj_forward (soft loops) vs its own rigid-loop solve, actuated q-ddot",
    "inverse_full": "eq 15 (full body set) vs Pinocchio's RNEA + loop forces by least squares",
    "inverse_lumped": "eq 15 (lumped body set, the paper's) vs Pinocchio",
    "inverse_fit_residual": "what S u + J_c^T lambda leaves of the tree forces, relative (0: the loops carry the rest)",
    "loop_gap_m": "largest gap between a loop's anchors in Pinocchio at the assembled state [m]",
}


@dataclass(frozen=True)
class PinocchioReport:
    """Per-state relative errors ``|a - b| / |b|`` of each comparison in :data:`COLUMNS` (``loop_gap_m`` in m)."""

    states: int
    seed: int
    version: str
    errors: dict[str, np.ndarray]

    def summary(self) -> dict:
        return {"engine": "pinocchio", "pinocchio": self.version, "states": self.states, "seed": self.seed,
                **{k: {"max": float(v.max()), "median": float(np.median(v)), "what": COLUMNS[k]}
                   for k, v in self.errors.items()}}

    def table(self) -> str:
        lines = [f"second engine: Pinocchio {self.version} against MuJoCo {mujoco.__version__} and eq 15, "
                 f"{self.states} random states (seed {self.seed})", "",
                 f"{'comparison':26s} {'max':>10s} {'median':>10s}   what"]
        for k, v in self.errors.items():
            lines.append(f"{k:26s} {v.max():10.2e} {np.median(v):10.2e}   {COLUMNS[k]}")
        return "\n".join(lines)


def _state(plant: Plant, q, qd, qdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The whole mechanism's qpos, qvel, qacc (nv,) of an actuated state, by the closed-form kinematics."""
    x, xd, xdd = passive_motion(q, qd, qdd, plant.params)
    qpos, qvel, qacc = np.zeros(plant.model.nq), np.zeros(plant.model.nv), np.zeros(plant.model.nv)
    qpos[plant._qadr] = qpos_from_coordinates(q, x)
    qvel[plant._vadr] = qpos_from_coordinates(qd, xd)
    qacc[plant._vadr] = qpos_from_coordinates(qdd, xdd)
    return qpos, qvel, qacc


def _mujoco_accelerations(plant: Plant, qpos, qvel, u) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's accelerations (nv,) under ``u``: ``mj_forward``'s (soft loops) and the rigid-loop solve."""
    m, d = plant.model, plant.data
    drift = loop_drift(plant, qpos, qvel)
    d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, u
    mujoco.mj_forward(m, d)
    soft = d.qacc.copy()
    rigid = _constrained_solver(plant)(np.zeros(d.nefc), -drift)
    return soft, rigid


def pinocchio_crosscheck(*, states: int = 20, seed: int = 0, params: Params | None = None,
                         progress: Callable[[str], None] | None = None) -> PinocchioReport:
    """Compare Pinocchio with MuJoCo and with eq 15 on random states (the module's docstring).

    Raises:
        ParameterError: ``states`` outside [1, :data:`MAX_STATES`], a bad seed, or Pinocchio not installed.
    """
    check_seed(seed)
    if isinstance(states, bool) or not isinstance(states, int | np.integer) or not 1 <= states <= MAX_STATES:
        raise ParameterError(f"states must be an integer in [1, {MAX_STATES}], got {states!r}")
    params = params or Params.nominal()
    plant = crosscheck_plant(params)
    pm = PinocchioModel.from_mjcf(params, plant.settings)
    mj_names = [plant.model.joint(j).name for j in range(plant.model.njnt)]
    if list(pm.model.names)[1:] != mj_names or not np.array_equal(pm.actuated, plant._act_v):
        raise RuntimeError(f"Pinocchio's joints {list(pm.model.names)[1:]} are not MuJoCo's {mj_names} in order")
    models = {name: DynamicsModel(params, name) for name in ("full", "lumped")}
    errors: dict[str, list[float]] = {k: [] for k in COLUMNS}
    last = time.perf_counter()
    for i, (q, qd, qdd) in enumerate(random_states(np.random.default_rng(seed), params, states)):
        if progress is not None and time.perf_counter() - last > 2.0:
            last = time.perf_counter()
            progress(f"    state {i} of {states}")
        qpos, qvel, qacc = _state(plant, q, qd, qdd)
        u = models["full"].inverse(q, qd, qdd)
        a_pin = pm.forward(qpos, qvel, u)
        soft, rigid = _mujoco_accelerations(plant, qpos, qvel, u)
        act = plant._act_v
        errors["forward_vs_mujoco_rigid"].append(np.linalg.norm(a_pin - rigid) / np.linalg.norm(rigid))
        a_lcaba = pm.forward_lcaba(qpos, qvel, u)
        errors["lcaba_vs_constraint"].append(np.linalg.norm(a_lcaba - a_pin) / np.linalg.norm(a_pin))
        errors["forward_vs_model"].append(np.linalg.norm(a_pin[act] - qdd) / np.linalg.norm(qdd))
        errors["mujoco_soft_vs_rigid"].append(np.linalg.norm(soft[act] - rigid[act]) / np.linalg.norm(rigid[act]))
        u_pin, fit = pm.inverse(qpos, qvel, qacc)
        errors["inverse_fit_residual"].append(fit)
        for name, model in models.items():
            errors[f"inverse_{name}"].append(np.linalg.norm(model.inverse(q, qd, qdd) - u_pin) / np.linalg.norm(u_pin))
        errors["loop_gap_m"].append(pm.loop_gap(qpos))
    return PinocchioReport(states=states, seed=seed, version=pm.version,
                           errors={k: np.array(v) for k, v in errors.items()})
