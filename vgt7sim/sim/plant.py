"""The MuJoCo plant: the true system that the controller acts on. Only it steps MuJoCo (architecture; its compiled
sub-steps are :mod:`vgt7sim.sim.mjstep`'s). A :class:`Plant` wraps the ``MjModel``/``MjData`` of the scene compiled
from a :class:`~vgt7sim.Params` and :class:`~vgt7sim.PlantSettings`; it puts the mechanism exactly at an assembled
configuration, steps one control period with the actuator forces held (zero-order hold), applies an external force at
the tool tip, and turns MuJoCo warnings and non-finite states into a :class:`~vgt7sim.DivergenceError` naming the time.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import mujoco
import numpy as np

import vgt7sim.libm as libm
import vgt7sim.linalg as la
from vgt7sim.errors import DivergenceError, ParameterError, check_finite_array
from vgt7sim.hardware.actuators import CLOSED_FORM_ATTRIBUTES, RECORDED_ATTRIBUTES
from vgt7sim.model.kinematics import passive_jacobian, passive_joints
from vgt7sim.params import Params
from vgt7sim.sim import mjcf, mjstep
from vgt7sim.sim.mujoco_log import MUJOCO_MESSAGES, WARNING_NAMES, mujoco_messages_since
from vgt7sim.sim.settings import PlantSettings

#: The largest command MuJoCo accepts as a control (its ``mjMAXVAL``): beyond it MuJoCo calls the control bad and
#: zeroes it; a larger command is held to it, which a force limit or lag then acts on as on any large command [N].
MAX_CTRL = 1.0e10
#: Loop-closure violation beyond which the plant is declared diverged [m].
DIVERGED_VIOLATION = 1.0e-3


def joint_velocity_map(passive_jac: np.ndarray) -> np.ndarray:
    """The map G from actuated velocities (7,) to MuJoCo joint velocities (15,).

    Args:
        passive_jac: Jacobian of the passive coordinates, shape (8, 7) [rad/m].

    Returns:
        G, shape (15, 7), in :data:`vgt7sim.sim.mjcf.JOINT_NAMES` order, so that ``qvel = G q-dot``.
    """
    eye = np.eye(7)
    jp = passive_jac
    a1, b1, g1, t1, a2, b2, g2, t2 = (jp[i] for i in range(8))
    rows = [a1, eye[0], t1 - a1, g1, eye[1], b1, eye[2],
            a2, eye[3], t2 - a2, g2, eye[4], b2, eye[5], eye[6]]
    return np.array(rows)


@dataclass(frozen=True)
class PlantSummary:
    """What the plant is, for printing and for run summaries."""

    nq: int
    nv: int
    nu: int
    neq: int
    nbody: int
    timestep: float
    substeps: int
    integrator: str
    mujoco_version: str

    def __str__(self) -> str:
        return (f"VGT-7 plant: {self.nbody} bodies, nq = {self.nq}, nv = {self.nv}, {self.neq} loop "
                f"connects, {self.nu} actuators; integrator {self.integrator}, time step "
                f"{self.timestep * 1e3:g} ms ({self.substeps} per control period); MuJoCo {self.mujoco_version}")


class Plant:
    """The MuJoCo model of the VGT-7, stepped at the control rate.

    Args:
        params: physical parameters of the plant (nominal if None).
        settings: time step, integrator and constraint settings (defaults if None).
        diverged_violation: loop violation [m] beyond which :meth:`step` raises
            :class:`DivergenceError`; None to only measure it.
        actuators: MJCF attributes of the seven actuators from the hardware's drives (force limits, lag:
            :meth:`~vgt7sim.hardware.profile.Hardware.mjcf_attributes`); None: plain unlimited motors. With drives the
            plant steps its sub-steps one at a time and reports the force it applied, averaged over the period
            (:attr:`applied_force`), and whether a limit bound in it (:attr:`at_limit`).
        joints: a drive's attributes of the seven actuated joints (:meth:`~vgt7sim.hardware.profile.Hardware.
            mjcf_joint_attributes`: ``armature``, ``frictionloss``, added ``damping``); None: none.
    """

    def __init__(self, params: Params | None = None, settings: PlantSettings | None = None, *,
                 diverged_violation: float | None = DIVERGED_VIOLATION,
                 actuators: list[dict[str, str]] | None = None, joints: list[dict[str, float]] | None = None) -> None:
        self.diverged_violation = diverged_violation
        self.params = params or Params.nominal()
        self.settings = settings or PlantSettings()
        for attrs in actuators or ():
            unknown = sorted(set(attrs) - RECORDED_ATTRIBUTES)
            if unknown:
                raise ParameterError(f"Plant: the actuator attribute {unknown[0]!r} has an applied force the plant cannot "
                                     "record; it records: " + ", ".join(sorted(RECORDED_ATTRIBUTES)))
        self.model = mjcf.load_model(self.params, self.settings, actuators, joints)
        self.data = mujoco.MjData(self.model)
        d = self.data  # views of its buffers, kept: MjData's attribute access builds a new view each time (~1 us)
        self._qpos_v, self._qvel_v, self._site_xpos_v, self._xipos_v = d.qpos, d.qvel, d.site_xpos, d.xipos
        self._ctrl_v, self._xfrc_v = d.ctrl, d.xfrc_applied
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in mjcf.JOINT_NAMES])
        self._vadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in mjcf.JOINT_NAMES])
        act = [mjcf.JOINT_NAMES.index(n) for n in mjcf.ACTUATED_JOINTS]
        self._act_q = self._qadr[act]
        self._act_v = self._vadr[act]
        screw = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{n}_screw") for n in mjcf.ACTUATED_JOINTS]
        self._screw = np.array([i for i, jid in enumerate(screw) if jid >= 0], dtype=int)  # legs with a screw's give
        self._screw_q = np.array([m.jnt_qposadr[jid] for jid in screw if jid >= 0], dtype=int)
        self._screw_v = np.array([m.jnt_dofadr[jid] for jid in screw if jid >= 0], dtype=int)
        self._screw_k = np.array([m.jnt_stiffness[jid] for jid in screw if jid >= 0])
        self._tip = m.site("tip").id
        self._ee = m.body("end_effector").id
        self._eq_a = np.array([m.site(a).id for a, _ in mjcf.EQUALITY_SITES])   # the two sites of each connect
        self._eq_b = np.array([m.site(b).id for _, b in mjcf.EQUALITY_SITES])
        self._violation: float | None = None  # of the current state, once computed
        self._substeps = self.settings.substeps
        self._warn_seen = np.zeros(int(mujoco.mjtWarning.mjNWARNING), dtype=int)
        self.drives = actuators is not None
        known = CLOSED_FORM_ATTRIBUTES
        self._closed_form = actuators is None or all(set(a) <= known and a.get("dyntype", "filterexact") == "filterexact"
                                                     for a in actuators)
        self._force_v = d.actuator_force
        limited = m.actuator_forcelimited.astype(bool)
        self.force_limit = np.where(limited, m.actuator_forcerange[:, 1], np.inf)
        self._act_adr = np.array(m.actuator_actadr)  # -1: no activation (no lag)
        self._lagged = self._act_adr >= 0
        self._any_lag = bool(self._lagged.any())
        self._lag_adr = self._act_adr[self._lagged]
        self._act_state = d.act
        n_sub = self.settings.substeps
        # exp(-n h / tau) for the sub-steps n of a period and each drive (0 for a drive without lag: its force is c)
        taus = np.where(self._lagged, m.actuator_dynprm[:, 0], 1.0)
        decay = libm.exp(-np.arange(n_sub)[:, None] * m.opt.timestep / taus[None, :])
        decay[:, ~self._lagged] = 0.0
        self._decay = decay
        self._mean_decay = decay.mean(axis=0)
        self._no_limit = np.zeros(7, dtype=bool)
        self._no_limit.flags.writeable = False
        self._levels, self._mean = np.empty((n_sub, 7)), np.full(n_sub, 1.0 / n_sub)
        self._start = np.zeros(7)
        self._neg_limit = -self.force_limit
        self._bound = self.force_limit * (1.0 - 1e-12)
        self.applied_force = np.zeros(7)
        self.at_limit = np.zeros(7, dtype=bool)
        self.reset(self.params.q_home)

    # ------------------------------------------------------------------ state
    def reset(self, q, qd=None) -> None:
        """Put the mechanism exactly at the assembled configuration of ``q``.

        Args:
            q: actuated coordinates (7,) [m, rad]; must be within the limits and assemblable.
            qd: actuated velocities (7,) [m/s, rad/s]; at rest if None.

        Raises:
            JointLimitError, AssemblyError: for an invalid ``q``.
        """
        q = check_finite_array("q", q, (7,))
        qd = np.zeros(7) if qd is None else check_finite_array("qd", qd, (7,))
        passive = passive_joints(q, self.params)
        d = self.data
        self._violation = None
        mujoco.mj_resetData(self.model, d)
        d.qpos[self._qadr] = mjcf.qpos_from_coordinates(q, passive)
        d.qvel[self._vadr] = la.matmul(joint_velocity_map(passive_jacobian(q, self.params)), qd)
        mujoco.mj_forward(self.model, d)
        self.applied_force = np.zeros(7)
        self.at_limit = np.zeros(7, dtype=bool)
        self._warn_seen[:] = self._warning_numbers()
        self._messages_at_reset = MUJOCO_MESSAGES.copy()

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        """The true actuated coordinates (7,) [m, rad] (MuJoCo's joint values; what a sensor measures from): a leg's
        length, its screw's give included (:attr:`q_motor` without it)."""
        q = self._qpos_v[self._act_q]  # an index array: numpy returns a copy
        if self._screw.size:
            q[self._screw] += self._qpos_v[self._screw_q]
        return q

    @property
    def qd(self) -> np.ndarray:
        """The true actuated velocities (7,) [m/s, rad/s]."""
        qd = self._qvel_v[self._act_v]
        if self._screw.size:
            qd[self._screw] += self._qvel_v[self._screw_v]
        return qd

    @property
    def q_motor(self) -> np.ndarray:
        """The drive side of each actuated coordinate (7,) [m, rad]: :attr:`q` less a screw's give."""
        return self._qpos_v[self._act_q]

    @property
    def qd_motor(self) -> np.ndarray:
        """The drive side's velocities (7,) [m/s, rad/s]."""
        return self._qvel_v[self._act_v]

    @property
    def qpos(self) -> np.ndarray:
        """All 15 joint positions, in :data:`vgt7sim.sim.mjcf.JOINT_NAMES` order."""
        return self._qpos_v[self._qadr]  # an index array: numpy returns a copy

    @property
    def qvel(self) -> np.ndarray:
        """All 15 joint velocities, in :data:`vgt7sim.sim.mjcf.JOINT_NAMES` order."""
        return self._qvel_v[self._vadr]  # an index array: numpy returns a copy

    @property
    def tip(self) -> np.ndarray:
        """Tool-tip position from MuJoCo's ``tip`` site (3,) [m]."""
        return self._site_xpos_v[self._tip].copy()

    @property
    def tip_view(self) -> np.ndarray:
        """The ``tip`` site's position as a read-only view into MuJoCo's data (3,) [m]: valid until the next step
        (:attr:`tip` is a copy)."""
        view = self._site_xpos_v[self._tip]
        view.flags.writeable = False
        return view

    @property
    def tip_rotation(self) -> np.ndarray:
        """Orientation of the ``tip`` site: frame {3} (C03) moved to P, shape (3, 3)."""
        return self.data.site_xmat[self._tip].reshape(3, 3).copy()

    @property
    def tip_velocity(self) -> np.ndarray:
        """Linear velocity of the tool tip in {0} (3,) [m/s]."""
        res = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._tip, res, 0)
        return res[3:].copy()

    def loop_violation(self) -> float:
        """Largest distance between the two points of any loop-closing connect [m]."""
        if self._violation is None:
            x = self._site_xpos_v
            gap = x[self._eq_a] - x[self._eq_b]
            self._violation = float(np.sqrt(np.max(np.einsum("ij,ij->i", gap, gap))))
        return self._violation

    def site_jacobian(self, name: str) -> np.ndarray:
        """Translational Jacobian of a site w.r.t. the 15 joint velocities (JOINT_NAMES order), (3, 15)."""
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jacp, None, self.model.site(name).id)
        return jacp[:, self._vadr]

    def loop_jacobian(self) -> np.ndarray:
        """Jacobian of the four connect constraints (site1 - site2), shape (12, 15), JOINT_NAMES order."""
        rows = []
        for a, b in mjcf.EQUALITY_SITES:
            rows.append(self.site_jacobian(a) - self.site_jacobian(b))
        return np.vstack(rows)

    def holding_force(self) -> np.ndarray:
        """The actuator forces (7,) [N, N m] that hold the mechanism at rest where it is: gravity's generalized force
        on MuJoCo's joints, mapped onto the actuated coordinates by the loops' velocity map (virtual work,
        ``G^T qfrc_bias`` at zero velocity). A robot standing still at a pose, as a calibration measures it."""
        q = self.q
        gmap = joint_velocity_map(passive_jacobian(q, self.params, check=False))
        d = self.data
        saved = d.qvel.copy()
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.model, d)
        force = la.matmul(gmap.T, d.qfrc_bias[self._vadr])
        d.qvel[:] = saved
        mujoco.mj_forward(self.model, d)
        return force

    def get_state(self) -> np.ndarray:
        """A snapshot of everything a step depends on (for :meth:`set_state`): the physics state, the inputs
        (controls, applied forces) and the constraint solver's warm start. Without the warm start, a state
        restored after a diverged trial would start the solver from that trial's garbage."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        out = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, out, spec)
        return out

    def set_state(self, state: np.ndarray) -> None:
        """Restore a snapshot taken with :meth:`get_state`."""
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        self._refresh()

    # ------------------------------------------------------------------ stepping
    def apply(self, force, *, f_tip=None) -> None:
        """Set the actuator forces and the force on the tool for the next steps (held until changed).

        Args:
            force: actuator forces (7,) [N for the legs, N m for psi3].
            f_tip: Cartesian force acting on the tool at the tip, in {0} (3,) [N]; applied to the end-effector
                body as that force at its COM plus the moment of the force about the COM (arm COM -> tip).
        """
        if not (isinstance(force, np.ndarray) and force.dtype == np.float64 and force.shape == (7,)
                and math.isfinite(float(force.sum()))):  # the loop's own forces pass at once; others are checked
            force = check_finite_array("Plant: force", force, (7,))
        if f_tip is not None and not (isinstance(f_tip, np.ndarray) and f_tip.dtype == np.float64
                                      and f_tip.shape == (3,) and math.isfinite(float(f_tip.sum()))):
            f_tip = check_finite_array("Plant: f_tip", f_tip, (3,))
        if not -MAX_CTRL <= float(force.min()) <= float(force.max()) <= MAX_CTRL:
            force = np.clip(force, -MAX_CTRL, MAX_CTRL)  # MuJoCo refuses beyond (mjMAXVAL): a drive saturates alike
        self._ctrl_v[:] = force
        if f_tip is not None:
            arm = (self._site_xpos_v[self._tip] - self._xipos_v[self._ee]).tolist()
            (ax, ay, az), (fx, fy, fz) = arm, np.asarray(f_tip).tolist()
            self._xfrc_v[self._ee] = (fx, fy, fz, ay * fz - az * fy, az * fx - ax * fz, ax * fy - ay * fx)

    def step(self, force, *, f_tip=None, substep=None) -> None:
        """Advance one control period with the actuator forces held (:meth:`apply`, then the MuJoCo steps).

        Args:
            force: actuator forces (7,) [N for the legs, N m for psi3].
            f_tip: Cartesian force acting on the tool at the tip, in {0} (3,) [N]; held too.
            substep: the actuator stages that act in every sub-step, ``substep(t, force, q, qd) -> force`` with the
                true actuated joints (7,) at the sub-step's start (:attr:`~vgt7sim.hardware.actuators.ActuatorChain.
                substep`); MuJoCo's drives then act on its output.

        Raises:
            DivergenceError: non-finite state, a MuJoCo warning (instability, bad qacc) or a
                loop violation over 1 mm, naming the time.
        """
        self.apply(force, f_tip=f_tip)
        if substep is not None or not self._closed_form:
            self._step_each(substep)
        elif not self.drives:
            mujoco.mj_step(self.model, self.data, self._substeps)
        else:
            start = self._start
            if self._any_lag:
                start[self._lagged] = self._act_state[self._lag_adr]
            mujoco.mj_step(self.model, self.data, self._substeps)
            self._drive_forces(start)
        self._refresh()
        self._check()

    def _step_each(self, substep) -> None:
        """The period one sub-step at a time, the force read from MuJoCo's own ``actuator_force`` in each (the
        drives' attributes have no closed form here, or a stage acts in the sub-steps), its mean recorded; a limit
        bound where MuJoCo's force reached its ``forcerange`` or a stage lowered its command's magnitude."""
        m, d = self.model, self.data
        command = self._ctrl_v.copy()
        total, limited = np.zeros(7), np.zeros(7, dtype=bool)
        motor = getattr(substep, "motor", None)
        if motor is not None and mjstep.enabled():  # the same sub-steps in one compiled call, bit for bit
            mjstep.plant_substeps(self, command, motor, total, limited)
            self.applied_force, self.at_limit = total / self._substeps, limited
            return
        for _ in range(self._substeps):
            if substep is not None:
                out = substep(float(d.time), command, self.q, self.qd)
                if not (isinstance(out, np.ndarray) and out.shape == (7,) and np.isfinite(out).all()):
                    out = check_finite_array("an actuator stage's force", out, (7,))
                limited |= np.abs(out) < np.abs(command) * (1.0 - 1e-12)
                self._ctrl_v[:] = out
            mujoco.mj_step(m, d, 1)
            force = self._force_v
            total += force
            limited |= np.abs(force) >= self._bound
        self._ctrl_v[:] = command
        self.applied_force = total / self._substeps
        self.at_limit = limited

    def _drive_forces(self, start: np.ndarray) -> None:
        """The mean of the drives' force over the period just stepped, and whether a limit bound in it.

        With the command c held, MuJoCo's ``filterexact`` lag gives sub-step n the force ``clamp(a_n)``,
        ``a_n = c + (a_0 - c) exp(-n h / tau)`` (the activation at the sub-step's start; tested against stepping one
        sub-step at a time), so the period's forces follow from the activation at its start, in closed form (a
        drive without lag: ``exp(...) = 0`` past n = 0 and ``a_0 = c``).
        """
        c = self._ctrl_v
        if not self._any_lag:
            f = np.minimum(np.maximum(c, self._neg_limit), self.force_limit)
            self.applied_force = f
            self.at_limit = np.abs(c) >= self._bound
            return
        gap = start - c
        # the activation moves from start to c monotonically: no limit reached if neither is at one
        if (np.maximum(np.abs(start), np.abs(c)) < self._bound).all():
            self.applied_force = c + gap * self._mean_decay
            self.at_limit = self._no_limit
            return
        levels = self._levels
        np.multiply(self._decay, gap, out=levels)
        levels += c
        np.minimum(levels, self.force_limit, out=levels)
        np.maximum(levels, self._neg_limit, out=levels)
        self.applied_force = la.matmul(self._mean, levels)
        self.at_limit = (np.abs(levels) >= self._bound).any(axis=0)

    def prime(self, force) -> None:
        """Put each lagged drive in the steady state of applying ``force`` (7,) [N, N m]: the run starts as if the
        hardware had been applying it before t = 0 (:mod:`vgt7sim.hardware.actuators`), and each screw's spring at the
        give ``-F / k`` that holds it, the leg's length kept. Nothing for plain motors on rigid screws."""
        if self._lagged.any() or self._screw.size:
            force = check_finite_array("Plant: force", force, (7,))
            self.data.act[self._act_adr[self._lagged]] = force[self._lagged]
        if self._screw.size:
            give = -force[self._screw] / self._screw_k
            self.data.qpos[self._act_q[self._screw]] -= give - self.data.qpos[self._screw_q]
            self.data.qpos[self._screw_q] = give
            mujoco.mj_forward(self.model, self.data)

    def _refresh(self) -> None:
        # mj_step leaves positions-derived quantities one step behind; bring them up to date.
        m, d = self.model, self.data
        self._violation = None
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)

    def _check(self) -> None:
        d = self.data
        counts = self._warning_numbers()
        if (counts > self._warn_seen).any():
            new = np.flatnonzero(counts > self._warn_seen)
            self._warn_seen[:] = counts
            names = ", ".join(WARNING_NAMES.get(i, f"warning {i}") for i in new)
            raise DivergenceError(f"MuJoCo warning: {names}{self._said()}", time=self.time)
        if not (np.isfinite(d.qpos.sum()) and np.isfinite(d.qvel.sum())):  # a sum is non-finite iff an entry is
            raise DivergenceError(f"non-finite joint state{self._said()}", time=self.time)
        if self.diverged_violation is not None:
            viol = self.loop_violation()
            if viol > self.diverged_violation:
                raise DivergenceError(f"loop-closure violation {viol:.3g} m exceeds {self.diverged_violation} m"
                                      f"{self._said()}", time=self.time)

    def _said(self) -> str:
        return mujoco_messages_since(getattr(self, "_messages_at_reset", collections.Counter()))

    def _warning_numbers(self) -> np.ndarray:
        return self.data.warning.number[: len(self._warn_seen)].copy()

    def warning_counts(self) -> dict[str, int]:
        """MuJoCo's warning counters since the model was loaded."""
        return {WARNING_NAMES.get(i, str(i)): int(n) for i, n in enumerate(self._warning_numbers())}

    def summary(self) -> PlantSummary:
        """Sizes and settings of the plant."""
        m = self.model
        return PlantSummary(nq=m.nq, nv=m.nv, nu=m.nu, neq=m.neq, nbody=m.nbody,
                            timestep=float(m.opt.timestep), substeps=self._substeps,
                            integrator=self.settings.integrator, mujoco_version=mujoco.__version__)
