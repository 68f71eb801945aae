"""The closed loop: MuJoCo plant, controller at 1 kHz with zero-order hold, external forces.

:func:`run` wires the plant, the planner's desired trajectory, a controller and the external
forces of the spec, and records every control step. It knows nothing about files or plots
(architecture); :mod:`vgt7sim.output.run_dir` writes results.

Timing of one control step k (t_k = k T): measure q, q-dot (MuJoCo's joint values) and the
tip; the controller computes F; the external force on the tool is drawn (plant side, unknown
to the controller); the plant steps T with both held.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vgt7sim.control import registry
from vgt7sim.control.base import STANDARD_DIAGNOSTICS, Action, Observation, Setup, check_gains
from vgt7sim.control.ga import GASettings
from vgt7sim.control.scm import DEFAULT_HORIZON
from vgt7sim.errors import AssemblyError, ControllerError, DivergenceError, ParameterError, UnknownNameError, check_seed
from vgt7sim.model.dynamics import BODY_SETS, DynamicsModel
from vgt7sim.params import Params
from vgt7sim.planning.path_files import load_path
from vgt7sim.planning.paths import TimeWindow, TipPath
from vgt7sim.planning.planner import REDUNDANCIES, JointPlan, plan
from vgt7sim.planning.redundancy import ForceObjective, joint_limit_margin
from vgt7sim.sim.plant import Plant
from vgt7sim.sim.settings import PlantSettings
from vgt7sim.tasks.cases import CaseStudy, case_study
from vgt7sim.tasks.drilling import DrillingForces, DrillingTask, load_task
from vgt7sim.tasks.forces import expected_cutting_force, external_force

#: Time after which the error is called "after the first instants" in the summaries [s].
TRANSIENT = 0.2


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one closed-loop run.

    Attributes:
        case: case study number (1 or 2).
        controller: a shipped controller (``cfc``, ``scm``, ``dob``), a user's class, or a reference to one
            (``path/to/file.py:ClassName``, ``package.module:ClassName``); see :mod:`vgt7sim.control.registry`.
        controller_options: options of the controller (``Setup.options``), e.g. ``{"bandwidth_hz": 50.0}``.
        forces: apply the cutting and disturbance forces.
        seed: seed of the disturbance and of the GA.
        body_set: the controller's dynamics model (``lumped`` or ``full``).
        settings: plant settings.
        plant_params: parameters of the MuJoCo plant (nominal if None).
        model_params: parameters of the controller's model and planner (nominal if None).
        kp, kv: fixed gains (case defaults if None), scalars or matrices.
        threshold: SCM threshold [m] (case default if None).
        ga: GA settings.
        horizon: SCM prediction horizon [control periods].
        warm_start: SCM seeds each GA run with the previous best gains.
        duration: simulate only the first ``duration`` seconds (the whole path if None).
        path: a ``.csv`` or ``.toml`` file of the tip path (:mod:`vgt7sim.planning.path_files`) to follow instead
            of the case's; the case still gives the gains, the threshold and the forces.
        task: a task instead of the case's path and forces: a shipped name (``drilling``) or a task file
            (:mod:`vgt7sim.tasks.drilling`). Its path holds the tool axis; ``forces`` applies its force model; the
            case its file names gives the gains, the GA bounds and the threshold (``case`` is not used).
        redundancy: what the plan spends the self-motion on: ``joint-limits`` (eq 12) or ``forces`` (the
            actuator forces over the path, :mod:`vgt7sim.planning.redundancy`; with ``forces`` on, expecting the
            case's nominal cutting force against the planned velocity).
    """

    case: int = 1
    controller: str | type = "cfc"
    controller_options: Mapping[str, object] = field(default_factory=dict)
    forces: bool = False
    seed: int = 0
    body_set: str = "lumped"
    settings: PlantSettings = field(default_factory=PlantSettings)
    plant_params: Params | None = None
    model_params: Params | None = None
    kp: object = None
    kv: object = None
    threshold: float | None = None
    ga: GASettings = field(default_factory=GASettings)
    horizon: int = DEFAULT_HORIZON
    warm_start: bool = True
    duration: float | None = None
    path: str | None = None
    task: str | None = None
    redundancy: str = "joint-limits"

    def validate(self) -> Resolved:
        """Check every field before anything runs; returns the spec with the case defaults filled in (the one
        place where they are resolved)."""
        task = None if self.task is None else load_task(self.task)
        if task is not None and self.path is not None:
            raise ParameterError(f"a run follows either a task ({self.task!r}) or a path file ({self.path!r}), not both")
        cs = case_study(self.case if task is None else task.case)
        make = registry.factory(self.controller)
        if self.redundancy not in REDUNDANCIES:
            raise UnknownNameError("redundancy", self.redundancy, REDUNDANCIES)
        if self.redundancy == "forces" and task is not None:
            raise ParameterError(f"redundancy='forces' plans the tip alone; the task {task.name!r} holds the tool "
                                 "axis, which leaves one self-motion to eq 12 (use redundancy='joint-limits')")
        if self.body_set not in BODY_SETS:
            raise UnknownNameError("body set", self.body_set, BODY_SETS)
        kp, kv = check_gains(cs.kp if self.kp is None else self.kp, cs.kv if self.kv is None else self.kv)
        thr = cs.threshold if self.threshold is None else self.threshold
        if not (isinstance(thr, (int, float)) and np.isfinite(thr) and thr > 0):
            raise ParameterError(f"SCM threshold must be a finite number > 0 [m], got {thr!r}")
        trajectory = task.trajectory if task is not None else (cs.trajectory if self.path is None else load_path(self.path))
        if self.duration is not None:
            if not (np.isfinite(self.duration) and self.duration > 0):
                raise ParameterError(f"duration must be a finite number > 0 [s], got {self.duration!r}")
            t0, t1 = trajectory.t_span
            if self.duration > t1 - t0 + 1e-9:
                whose = (f"the task {task.name}'s path" if task is not None else f"Case {cs.number}'s path"
                         if self.path is None else f"the path of {self.path}")
                raise ParameterError(f"duration {self.duration:g} s is longer than {whose} ({t1 - t0:.4g} s); "
                                     "leave it out to run the whole path")
        check_seed(self.seed)
        return Resolved(case=cs, kp=kp, kv=kv, threshold=float(thr), factory=make,
                        controller_name=registry.controller_name(self.controller), trajectory=trajectory, task=task)

    @property
    def label(self) -> str:
        """Short name, e.g. ``case1_cfc``, ``case2_scm_forces``, with a path file ``drill.toml`` ``case2_cfc_drill``,
        with the task ``drilling`` ``drilling_cfc`` (``drilling_cfc_no_forces`` without its forces)."""
        if self.task is not None:
            name = Path(self.task).stem
            return f"{name}_{registry.controller_name(self.controller)}" + ("" if self.forces else "_no_forces")
        return (f"case{self.case}_{registry.controller_name(self.controller)}" + ("_forces" if self.forces else "")
                + (f"_{Path(self.path).stem}" if self.path is not None else "")
                + ("_forceopt" if self.redundancy == "forces" else ""))

    @property
    def plan_key(self) -> tuple:
        """What the run's desired trajectory depends on: runs with equal keys share one plan."""
        return (self.case, self.settings.control_period, self.model_params, self.duration, self.path, self.task,
                self.redundancy, self.redundancy == "forces" and self.forces, self.body_set if self.redundancy ==
                "forces" else None)


@dataclass(frozen=True)
class Resolved:
    """A validated :class:`RunSpec`'s case study with its defaults filled in.

    Attributes:
        case: the case study.
        kp, kv: the fixed gains (7, 7) [1/s^2], [1/s].
        threshold: the SCM threshold [m].
        factory: builds the controller, ``(model, period, setup) -> controller``.
        controller_name: its short name (labels, tables).
        trajectory: the tip path to follow (the case's, the one of the spec's path file, or the task's).
        task: the task, or None.
    """

    case: CaseStudy
    kp: np.ndarray
    kv: np.ndarray
    threshold: float
    factory: Callable
    controller_name: str
    trajectory: TipPath
    task: DrillingTask | None = None


@dataclass(frozen=True)
class Run:
    """A finished run: its spec (and the spec resolved), the recorded time series and the timing.

    ``series`` holds, per control step (N samples at t_k): ``t`` (N,), ``r_des``, ``r_tip``
    (N, 3) [m], ``err`` (N,) [m], ``q``, ``qd``, ``q_des``, ``qd_des`` (N, 7), ``force`` (N, 7)
    [N, N m] applied during [t_k, t_k+1), ``f_ext`` (N, 3) [N], ``scm_active`` (N,) bool,
    ``ga_evaluations`` (N,), ``predicted`` (N,) [m], ``kp_norm``, ``kv_norm`` (N,), ``violation``
    (N,) [m] and ``qpos`` (N, 15) (the full plant state, for renders). ``timing`` holds the
    wall-clock figures: ``wall_s``, ``plan_s`` and the controller's timing diagnostics (SCM: ``ga_time`` (N,) [s]).
    ``plan`` describes the desired trajectory: its ``redundancy``, the smallest ``margin`` of a joint to a limit
    (fraction of its range) and the largest leg velocity ``max_joint_velocity`` [m/s].
    """

    spec: RunSpec
    series: dict[str, np.ndarray]
    timing: dict[str, object]
    plant_summary: dict[str, object]
    resolved: Resolved
    plan: dict[str, object] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.series["t"]


def desired_path(cs: CaseStudy | Resolved, duration: float | None):
    """The Cartesian path of a case study (or of a validated spec: its path file's if it has one), cut to its first
    ``duration`` seconds if given."""
    trajectory = cs.trajectory
    if duration is None:
        return trajectory
    return TimeWindow(trajectory, trajectory.t_span[0] + duration)


def plan_run(spec: RunSpec, res: Resolved | None = None, *,
             progress: Callable[[str], None] | None = None) -> JointPlan:
    """The desired joint trajectory of a run: its path planned at the control rate on the controller's model, the
    self-motion spent as ``spec.redundancy`` says."""
    res = spec.validate() if res is None else res
    objective = None
    if spec.redundancy == "forces":
        expected = expected_cutting_force(res.case.forces) if spec.forces else None
        objective = ForceObjective(expected_force=expected, body_set=spec.body_set)
    return plan(desired_path(res, spec.duration), spec.model_params or Params.nominal(),
                rate_hz=1.0 / spec.settings.control_period, redundancy=spec.redundancy, objective=objective,
                progress=progress)


def make_controller(spec: RunSpec, res: Resolved, model: DynamicsModel, rng: np.random.Generator):
    """The controller of a run (``res``: the spec validated), built as ``factory(model, period, setup)``."""
    options = {"ga": spec.ga, "horizon": spec.horizon, "warm_start": spec.warm_start, **spec.controller_options}
    cs = res.case
    setup = Setup(kp=res.kp, kv=res.kv, kp_bounds=cs.kp_bounds, kv_bounds=cs.kv_bounds, threshold=res.threshold,
                  rng=rng, options=options)
    ctl = res.factory(model, spec.settings.control_period, setup)
    if not (callable(getattr(ctl, "step", None)) and callable(getattr(ctl, "reset", None))):
        raise ControllerError(f"controller {res.controller_name}: what its factory built has no step()/reset()")
    return ctl


class ClosedLoop:
    """Plant, controller, desired trajectory and external forces, advanced one control step at a time.

    Args:
        spec: the run.
        trajectory: desired joint trajectory at the control rate.
        resolved: ``spec.validate()`` when the caller has it already (validated here if None).
    """

    def __init__(self, spec: RunSpec, trajectory: JointPlan, resolved: Resolved | None = None) -> None:
        self.spec = spec
        self.resolved = spec.validate() if resolved is None else resolved
        self.case = self.resolved.case
        rate = 1.0 / spec.settings.control_period
        if abs(trajectory.rate_hz - rate) > 1e-9 * rate:
            raise ParameterError(f"trajectory sampled at {trajectory.rate_hz} Hz, the control rate is {rate} Hz")
        self.trajectory = trajectory
        seeds = np.random.SeedSequence(spec.seed).spawn(2)
        self.force_rng, ga_rng = np.random.default_rng(seeds[0]), np.random.default_rng(seeds[1])
        self.model = DynamicsModel(spec.model_params or Params.nominal(), spec.body_set)
        self.controller = make_controller(spec, self.resolved, self.model, ga_rng)
        self.plant = Plant(spec.plant_params or Params.nominal(), spec.settings)
        self.plant.reset(trajectory.q[0])
        self.k = 0
        task = self.resolved.task
        self.task_forces = DrillingForces(task) if task is not None else None

    def observation(self) -> Observation:
        """What the controller sees at sample k: the plant's measured joints and the desired motion."""
        tr, k, plant = self.trajectory, self.k, self.plant
        return Observation(t=plant.time, q=plant.q, qd=plant.qd, q_des=tr.q[k], qd_des=tr.qd[k], qdd_des=tr.qdd[k],
                           r_des=tr.r[k])

    def advance(self, controller=None) -> tuple[Action, np.ndarray | None]:
        """One control step from sample k: returns ``(Action, f_ext or None)``.

        Raises:
            ControllerError: the controller returned something other than an Action with a (7,) force.
            DivergenceError: non-finite forces, or a measured configuration that cannot be assembled.
        """
        ctl = controller or self.controller
        plant = self.plant
        try:
            action = ctl.step(self.observation())
        except AssemblyError as exc:  # the measured legs left the assemblable region: the plant ran away
            raise DivergenceError(f"measured configuration cannot be assembled ({exc})", time=plant.time) from None
        force = getattr(action, "force", None)
        if force is None or np.shape(force) != (7,):
            name = getattr(ctl, "name", type(ctl).__name__)
            got = f"force of shape {np.shape(force)}" if force is not None else f"{type(action).__name__}"
            raise ControllerError(f"controller {name} returned {got} at t = {plant.time:.6f} s; expected an "
                                  "Action whose force has shape (7,) [N, N m]")
        if not math.isfinite(float(np.sum(force))):  # a sum is finite iff every entry is (for sane magnitudes)
            raise DivergenceError(f"controller produced non-finite forces {np.asarray(force)}", time=plant.time)
        if not self.spec.forces:
            f_ext = None
        elif self.task_forces is not None:
            f_ext = self.task_forces(plant.time, plant.tip, self.force_rng)
        else:
            f_ext = external_force(self.case.forces, plant.tip_velocity, self.force_rng)
        plant.step(force, f_tip=f_ext)
        self.k += 1
        return action, f_ext


class Recorder:
    """The time series of a run: the plant's measurements, the forces and every diagnostic the controller declares.

    Series (N samples at t_k): see :class:`Run`; the controller's diagnostics come after ``f_ext``, the
    standard ones (:data:`~vgt7sim.control.base.STANDARD_DIAGNOSTICS`) first, with their defaults where the
    controller does not report them. Diagnostics marked ``timing`` go to :attr:`timing` instead.
    """

    def __init__(self, trajectory: JointPlan, n: int, controller, *, task: bool = False) -> None:
        declared = dict(getattr(controller, "diagnostics", {}) or {})
        self.name = getattr(controller, "name", type(controller).__name__)
        self.specs = {**STANDARD_DIAGNOSTICS, **declared}
        self.series: dict[str, np.ndarray] = {
            "t": trajectory.t[:n].copy(), "r_des": trajectory.r[:n].copy(), "r_tip": np.zeros((n, 3)),
            "err": np.zeros(n), "q": np.zeros((n, 7)), "qd": np.zeros((n, 7)), "q_des": trajectory.q[:n].copy(),
            "qd_des": trajectory.qd[:n].copy(), "force": np.zeros((n, 7)), "f_ext": np.zeros((n, 3))}
        self.timing: dict[str, np.ndarray] = {}
        for key, d in self.specs.items():
            target = self.timing if d.timing else self.series
            target[key] = np.full((n, *d.shape), d.default, dtype=d.dtype)
        self.series["violation"] = np.zeros(n)
        self.series["qpos"] = np.zeros((n, 15))
        self.task = task
        if task:  # what a task's metrics read: the plant's tool axis and the thrust of its force model
            self.series["tool_axis"] = np.zeros((n, 3))
            self.series["thrust"] = np.zeros(n)

    def measure(self, k: int, plant: Plant, r_des: np.ndarray) -> None:
        s = self.series
        tip = plant.tip
        s["q"][k], s["qd"][k], s["r_tip"][k] = plant.q, plant.qd, tip
        gap = r_des - tip
        s["err"][k] = math.sqrt(float(gap.dot(gap)))  # np.linalg.norm's own formula, without its overhead
        s["violation"][k] = plant.loop_violation()
        s["qpos"][k] = plant.qpos
        if self.task:
            s["tool_axis"][k] = plant.tip_rotation[:, 2]

    def act(self, k: int, action: Action, f_ext: np.ndarray | None, time_s: float) -> None:
        self.series["force"][k] = action.force
        if f_ext is not None:
            self.series["f_ext"][k] = f_ext
        for key, value in action.diagnostics.items():
            spec = self.specs.get(key)
            if spec is None:
                raise ControllerError(f"controller {self.name} reported diagnostic {key!r} at t = {time_s:.6f} s, "
                                      f"which it does not declare; declared: {', '.join(self.specs)}")
            target = self.timing if spec.timing else self.series
            try:
                target[key][k] = value
            except (ValueError, TypeError) as exc:
                raise ControllerError(f"controller {self.name}: diagnostic {key!r} at t = {time_s:.6f} s must have "
                                      f"shape {spec.shape}, got {np.shape(value)}") from exc


def run(spec: RunSpec, *, trajectory: JointPlan | None = None,
        progress: Callable[[float, str], None] | None = None) -> Run:
    """Simulate one closed-loop run.

    Args:
        spec: what to run (validated first: bad input fails before anything runs).
        trajectory: a desired joint trajectory planned for this case at the control rate
            (planned here if None).
        progress: called now and then with (fraction done, status line).

    Raises:
        UnknownNameError, ParameterError, ControllerError: for a bad spec or controller.
        UnreachableError: the path leaves the workspace.
        DivergenceError: the simulation diverged (names the time).
    """
    res = spec.validate()
    rate = 1.0 / spec.settings.control_period
    clock = time.perf_counter()
    if trajectory is None:
        trajectory = plan_run(spec, res)
    plan_s = time.perf_counter() - clock
    loop = ClosedLoop(spec, trajectory, res)
    plant = loop.plant
    n = len(trajectory)
    if spec.duration is not None:
        n = min(n, int(np.floor(spec.duration * rate + 1e-9)) + 1)
    rec = Recorder(trajectory, n, loop.controller, task=loop.task_forces is not None)
    start = time.perf_counter()
    last_report = start
    for k in range(n):
        rec.measure(k, plant, trajectory.r[k])
        if k == n - 1:
            break
        t_k = plant.time
        action, f_ext = loop.advance()
        rec.act(k, action, f_ext, t_k)
        if loop.task_forces is not None and f_ext is not None:
            rec.series["thrust"][k] = loop.task_forces.thrust
        if progress is not None and time.perf_counter() - last_report > 1.0:
            last_report = time.perf_counter()
            progress((k + 1) / (n - 1), f"{spec.label}: t = {plant.time:.2f} s of {trajectory.t[n - 1]:.2f} s, "
                                        f"|e| = {rec.series['err'][k] * 1e3:.3f} mm")
    if n > 1:  # the last sample has no control period after it: hold the last force for the record
        rec.series["force"][n - 1] = rec.series["force"][n - 2]
    wall = time.perf_counter() - start
    summary = plant.summary()
    plan_info = {"redundancy": trajectory.stats.get("redundancy", "joint-limits"),
                 "force_objective": trajectory.stats.get("force_objective"),
                 "margin": joint_limit_margin(trajectory.q[:n], spec.model_params or Params.nominal()),
                 "max_joint_velocity": float(np.abs(trajectory.qd[:n, :6]).max())}
    return Run(spec=spec, resolved=res, series=rec.series, timing={**rec.timing, "wall_s": wall, "plan_s": plan_s},
               plant_summary={"timestep": summary.timestep, "substeps": summary.substeps,
                              "integrator": summary.integrator, "mujoco": summary.mujoco_version, "nv": summary.nv},
               plan=plan_info)
