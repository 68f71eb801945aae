"""What defines one closed-loop run (:class:`RunSpec`), validated once into the parts it is built from
(:class:`Resolved`): the task, the controller with its options, the hardware, the case study's settings.

A run is built from parts users swap: a **task** (:mod:`vgt7sim.tasks`: the path, the force model on the plant,
the metrics), a **hardware** profile (:mod:`vgt7sim.hardware`: sensor and actuator) and a **controller**
(:mod:`vgt7sim.control`). Everything here is checked before anything runs, and none of it imports MuJoCo.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from vgt7sim.control import registry
from vgt7sim.control.base import Setup, TaskForces, check_gains
from vgt7sim.errors import (
    ControllerError,
    ParameterError,
    TaskError,
    UnknownNameError,
    Vgt7Warning,
    check_seed,
    guarded,
)
from vgt7sim.files import NAME_LENGTH, check_name
from vgt7sim.hardware import Hardware, load_hardware
from vgt7sim.model.dynamics import BODY_SETS, DynamicsModel
from vgt7sim.params import Params
from vgt7sim.planning.paths import TimeWindow, TipPath
from vgt7sim.planning.planner import REDUNDANCIES, check_plan_size
from vgt7sim.sim.settings import PlantSettings
from vgt7sim.tasks.base import ForceStatistics, Task
from vgt7sim.tasks.cases import CaseStudy, case_study
from vgt7sim.tasks.registry import run_task


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one closed-loop run.

    Attributes:
        case: case study number (1 or 2): the path to follow when there is neither ``task`` nor ``path``, and the
            gains, GA bounds and threshold of the controllers when there is a ``path``.
        controller: a shipped controller (``cfc``, ``scm``, ``scm-smooth``, ``dob``), a user's class, or a reference
            to one (``path/to/file.py:ClassName``, ``package.module:ClassName``); see :mod:`vgt7sim.control.registry`.
        controller_options: the controller's options (each controller declares its own, e.g. SCM's ``threshold``,
            ``ga``, ``horizon``, ``warm_start``, ``latency``; dob's ``bandwidth_hz``); an unknown one is an error.
        forces: apply the task's force model to the plant (the case's eq 16 forces, a task's own).
        seed: seed of the run's random sources (the forces, the controller's, the sensor's).
        body_set: the controller's dynamics model (``lumped`` or ``full``).
        settings: plant settings.
        hardware: the hardware between plant and controller: a profile's name (``ideal``, ``delay``,
            ``industrial``, ``budget``), a ``.toml`` hardware file, or a :class:`~vgt7sim.hardware.profile.Hardware`
            (:mod:`vgt7sim.hardware`).
        controller_hardware: what the controller is told of its hardware (its ``Setup.hardware``), as ``hardware``
            is given; None: the run's hardware. Another profile makes the controller's model of its hardware wrong
            (a hardware mismatch study).
        plant_params: parameters of the MuJoCo plant (nominal if None).
        model_params: parameters of the controller's model and planner (nominal if None), with the encoder offsets
            it believes (``Params.encoder_offset``, subtracted from every reading; a calibration's result,
            :func:`vgt7sim.calibration.load_model_params`).
        kp, kv: fixed gains (the case's if None), scalars, diagonals (7,) or matrices (7, 7).
        duration: simulate only the first ``duration`` seconds (the whole path if None).
        path: a ``.csv`` or ``.toml`` file of the tip path (:mod:`vgt7sim.planning.path_files`) to follow under the
            case's settings instead of the case's path.
        task: a task instead of the case: a shipped task's name, a task file (``.toml``), a user's class
            (``FILE.py:Class``) or a :class:`~vgt7sim.tasks.base.Task` (:mod:`vgt7sim.tasks.registry`).
        redundancy: what the plan spends the self-motion on: ``joint-limits`` (eq 12) or ``forces`` (the
            actuator forces over the path, :mod:`vgt7sim.planning.redundancy`; with ``forces`` on, expecting the
            force the task's force model expects along the planned path).
    """

    case: int = 1
    controller: str | type = "cfc"
    controller_options: Mapping[str, object] = field(default_factory=dict)
    forces: bool = False
    seed: int = 0
    body_set: str = "lumped"
    settings: PlantSettings = field(default_factory=PlantSettings)
    hardware: str | Hardware = "ideal"
    controller_hardware: str | Hardware | None = None
    plant_params: Params | None = None
    model_params: Params | None = None
    kp: object = None
    kv: object = None
    duration: float | None = None
    path: str | None = None
    task: str | Task | None = None
    redundancy: str = "joint-limits"

    def __getstate__(self) -> dict:
        """Pickled without the resolved parts (a worker resolves the spec again, from its fields)."""
        return {k: v for k, v in self.__dict__.items() if k != "resolved"}

    def validate(self) -> Resolved:
        """Check every field before anything runs (once per spec: the result is kept); returns the parts."""
        return self.resolved

    @cached_property
    def resolved(self) -> Resolved:
        """The spec validated into its parts (:class:`Resolved`), computed once."""
        if not isinstance(self.forces, bool | np.bool_):
            raise ParameterError(f"forces must be True or False, got {self.forces!r}")
        check_seed(self.seed)
        if isinstance(self.case, bool) or not isinstance(self.case, int | np.integer):
            raise ParameterError(f"case must be the integer 1 or 2, got {self.case!r}")
        for name in ("plant_params", "model_params"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Params):
                raise ParameterError(f"{name} must be a vgt7sim.Params or None, got {type(value).__name__}")
        if self.plant_params is not None and any(self.plant_params.encoder_offset):
            raise ParameterError(f"plant_params.encoder_offset = {list(self.plant_params.encoder_offset)} must be zero: "
                                 "Params.encoder_offset is what a controller's model believes; the plant's encoder "
                                 "offsets belong to its hardware (Encoders(offset=...), a hardware file's "
                                 "leg_offset_um and twist_offset_urad, the legN_offset factors)")
        if not isinstance(self.settings, PlantSettings):
            raise ParameterError(f"settings must be a vgt7sim.PlantSettings, got {type(self.settings).__name__}")
        task = run_task(case=self.case, path=self.path, task=self.task)
        cs = case_study(task.case)
        cls = registry.controller_class(self.controller)
        name = registry.controller_name(self.controller)
        options = registry.check_options(cls, self.controller_options)
        if self.redundancy not in REDUNDANCIES:
            raise UnknownNameError("redundancy", self.redundancy, REDUNDANCIES)
        path = _task_path(task)
        t0, t1 = path.t_span
        if self.redundancy == "forces" and path.sample(np.array([t0])).angles is not None:
            raise ParameterError(f"redundancy='forces' plans the tip alone; the task {task.name!r} holds the tool "
                                 "axis, which leaves one self-motion to eq 12 (use redundancy='joint-limits')")
        if self.body_set not in BODY_SETS:
            raise UnknownNameError("body set", self.body_set, BODY_SETS)
        kp, kv = check_gains(cs.kp if self.kp is None else self.kp, cs.kv if self.kv is None else self.kv)
        threshold = options.get("threshold") if options.get("threshold") is not None else cs.threshold
        if self.duration is not None:
            if isinstance(self.duration, bool) or not isinstance(self.duration, int | float) or not (
                    math.isfinite(self.duration) and self.duration > 0):
                raise ParameterError(f"duration must be a finite number > 0 [s], got {self.duration!r}")
            if self.duration > t1 - t0 + 1e-9:
                raise ParameterError(f"duration {self.duration:g} s is longer than the path of {task.name} "
                                     f"({t1 - t0:.4g} s); leave it out to run the whole path")
            path = TimeWindow(path, t0 + self.duration)
        check_plan_size(path.t_span, 1.0 / self.settings.control_period)  # a path too long to plan is named here
        hardware = load_hardware(self.hardware)
        believed = hardware if self.controller_hardware is None else load_hardware(self.controller_hardware)
        _check_screw_step(hardware, self.plant_params or Params.nominal(), self.settings)
        return Resolved(task=task, case=cs, kp=kp, kv=kv, threshold=float(threshold), controller_class=cls,
                        controller_name=name, options=options, hardware=hardware, believed_hardware=believed, path=path,
                        holds_axis=path.sample(np.array([t0])).angles is not None)

    @property
    def label(self) -> str:
        """Short name, e.g. ``case1_cfc``, ``case2_scm_forces``; with a path file ``mine.toml`` ``case2_cfc_mine``;
        with a task ``mytask`` ``mytask_cfc`` (``mytask_cfc_no_forces`` without its forces); ``_forceopt``
        for a force-optimal plan and the hardware's name for hardware other than ``ideal``."""
        res = self.resolved
        label = (res.task.label(res.controller_name, self.forces) + ("_forceopt" if self.redundancy == "forces" else "")
                 + ("" if res.hardware.ideal else f"_{res.hardware.name}"))
        return check_name(f"the run (task {res.task.name}'s label()):", label, length=3 * NAME_LENGTH)

    @property
    def plan_key(self) -> tuple:
        """What the run's joint plan depends on: runs with equal keys share one plan."""
        forces_plan = self.redundancy == "forces"
        res = self.resolved
        fitted = getattr(res.task, "timing", "fixed") == "fit" and not res.hardware.ideal
        key = (res.task.key, self.settings.control_period, self.model_params, self.duration,
               self.redundancy, forces_plan and self.forces, self.body_set if forces_plan else None)
        # a timing fitted to the drives depends on the hardware, the forces and the model's drive
        within = forces_plan and not res.hardware.ideal  # a force-optimal plan within the drives: theirs
        return key + ((repr(res.hardware), self.forces, self.body_set,
                       repr(res.believed_hardware)) if fitted or within else ())


@dataclass(frozen=True)
class Resolved:
    """A validated :class:`RunSpec`: the parts a run is built from.

    Attributes:
        task: the task (the case's, a path file's under the case, or the spec's).
        case: the case study whose controller settings apply.
        kp, kv: the fixed gains (7, 7) [1/s^2], [1/s].
        threshold: the switching threshold [m]: the controller's ``threshold`` option if it sets one, else the case's.
        controller_class: the controller's class.
        controller_name: its short name (labels, tables).
        options: its options, resolved (every declared option, the defaults filled in).
        hardware: the hardware profile.
        believed_hardware: what the controller is told of it (the profile itself unless the spec says otherwise).
        path: the tip path to follow, cut to the spec's duration.
        holds_axis: whether the path holds the tool axis (the run then records the plant's tool axis).
    """

    task: Task
    case: CaseStudy
    kp: np.ndarray
    kv: np.ndarray
    threshold: float
    controller_class: type
    controller_name: str
    options: dict
    hardware: Hardware
    believed_hardware: Hardware
    path: TipPath
    holds_axis: bool


#: The largest ``omega tau`` (a screw's resonance against the plant's loop-constraint time constant) at which the
#: plant rings at the screw's own frequency to 1 % (docs/results/drive.md: 0.4 % at 0.115, 22 % at 0.23).
SCREW_STEP_LIMIT = 0.12


def _check_screw_step(hardware, params: Params, settings: PlantSettings) -> None:
    """Warn when a leg's screw rings too fast for the plant's loop constraints: its resonance ``sqrt(k / M_jj)``
    (the leg's own mass at home, the motor held) times the constraints' time constant above
    :data:`SCREW_STEP_LIMIT`, the plant then softer than the screw by the loops' own give."""
    drive = hardware.info().transmission
    stiffness = np.asarray(getattr(drive, "screw_stiffness", ()) or (0.0,), dtype=float)
    if not stiffness.any():
        return
    mass = np.diag(DynamicsModel(params).terms(params.q_home, np.zeros(7)).mass_matrix)[:len(stiffness)]
    omega = np.sqrt(stiffness / mass)
    j = int(np.argmax(omega))
    if omega[j] * settings.eq_timeconst > SCREW_STEP_LIMIT:
        steps = math.ceil(settings.control_period * 2.0 * omega[j] / SCREW_STEP_LIMIT)  # a step that divides T
        step = settings.control_period / steps
        warnings.warn(f"hardware {hardware.name}: leg {j}'s screw ({stiffness[j] * 1e-6:g} N/um against "
                      f"{mass[j]:.3g} kg) rings at {omega[j] / (2 * math.pi):.0f} Hz, too fast for the plant's loop "
                      f"constraints (eq_timeconst {settings.eq_timeconst * 1e3:g} ms): the plant is softer than the "
                      f"screw; run it at PlantSettings(timestep={step:.4g}, eq_timeconst={2 * step:.4g}) or finer",
                      Vgt7Warning, stacklevel=4)


def _task_path(task: Task) -> TipPath:
    """The task's tip path, checked to be one; the task's own failure one line naming it."""
    with guarded(TaskError, lambda: f"the path of task {task.name}"):
        path = task.path
        span = tuple(float(x) for x in path.t_span)
    if not callable(getattr(path, "sample", None)) or len(span) != 2 or not all(map(math.isfinite, span)) or \
            not span[1] > span[0]:
        raise TaskError(f"the path of task {task.name} must be a TipPath (t_span (t0, t1) finite with t1 > t0, and "
                        f"sample(t)), got {path!r}")
    return path


def controller_model(spec: RunSpec) -> DynamicsModel:
    """The controller's dynamics model of a run: its parameters (``model_params``), its body set, and the drive
    train its hardware tells it of (the believed profile's transmission: its M and C include its terms)."""
    drive = spec.resolved.believed_hardware.info().transmission
    believed = None if drive is None else drive.model_terms()
    return DynamicsModel(spec.model_params or Params.nominal(), spec.body_set, drive=believed)


def statistics_of(spec: RunSpec):
    """The run's task's declared force statistics (None: the run has no forces, or its model declares none).

    Raises:
        TaskError: ``statistics()`` raised, or returned something other than a ``ForceStatistics``.
    """
    if not spec.forces:
        return None
    task = spec.resolved.task
    fn = getattr(task.force_model(), "statistics", None)
    if not callable(fn):
        return None
    with guarded(TaskError, lambda: f"the force statistics of task {task.name}"):
        stats = fn()
    if not isinstance(stats, ForceStatistics):
        raise TaskError(f"the force model of task {task.name}: statistics() must return a vgt7sim.ForceStatistics, "
                        f"got {type(stats).__name__}")
    return stats


def make_controller(spec: RunSpec, model: DynamicsModel, rng: np.random.Generator):
    """The controller of a run, built as every controller is: ``cls(model, period, setup)``.

    Raises:
        ControllerError: a user's constructor raised, or what it built has no ``step()``/``reset()`` (named).
    """
    res = spec.resolved
    cs = res.case
    told = res.believed_hardware.info(believed_offset=model.params.encoder_offset)
    stats = statistics_of(spec)
    forces = None if stats is None else TaskForces(stats.white_variance, stats.cutting_force)
    setup = Setup(kp=res.kp, kv=res.kv, kp_bounds=cs.kp_bounds, kv_bounds=cs.kv_bounds, threshold=cs.threshold,
                  rng=rng, options=dict(res.options), hardware=told, task_forces=forces)
    with guarded(ControllerError, lambda: f"controller {res.controller_name}", lambda: " in its constructor"):
        ctl = res.controller_class(model, spec.settings.control_period, setup)
    if not (callable(getattr(ctl, "step", None)) and callable(getattr(ctl, "reset", None))):
        raise ControllerError(f"controller {res.controller_name}: what its class built has no step()/reset()")
    return ctl


def check_controller(spec: RunSpec) -> None:
    """Build the run's controller once and drop it: a user's constructor that raises is named before any planning or
    running (its random source is a throwaway; the run builds its own)."""
    make_controller(spec, controller_model(spec), np.random.default_rng(0))


def with_options(specs: list[RunSpec], given) -> list[RunSpec]:
    """The runs with each ``(what, option, value)`` of ``given`` set on every run whose controller declares the
    option (``what``: how the messages name where it came from, e.g. ``--option bandwidth_hz=50``).

    Raises:
        ParameterError: an option that none of the runs' controllers declares, listing theirs.
    """
    specs = list(specs)
    for what, option, value in given:
        hit = False
        for i, spec in enumerate(specs):
            if registry.declares(spec.controller, option):
                hit = True
                specs[i] = dataclasses.replace(spec, controller_options={**spec.controller_options, option: value})
        if not hit:
            names = sorted({str(s.controller) for s in specs})
            valid = sorted({o for s in specs for o in getattr(registry.controller_class(s.controller), "options", {})})
            raise ParameterError(f"{what} sets the option {option!r}, which none of the controllers ({', '.join(names)}) "
                                 f"declares; their options: {', '.join(valid) or 'none'}")
    return specs
