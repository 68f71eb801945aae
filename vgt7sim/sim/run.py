"""One closed-loop run, from a :class:`~vgt7sim.sim.spec.RunSpec` to a :class:`Run`: plan, loop, record."""

from __future__ import annotations

import dataclasses
import threading
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vgt7sim.errors import ParameterError, Vgt7Warning
from vgt7sim.params import Params
from vgt7sim.planning.planner import JointPlan, plan
from vgt7sim.planning.redundancy import ForceObjective, joint_limit_margin
from vgt7sim.sim import rollout
from vgt7sim.sim.loop import ClosedLoop
from vgt7sim.sim.recorder import Recorder
from vgt7sim.sim.spec import Resolved, RunSpec
from vgt7sim.tasks.base import Task


@dataclass(frozen=True)
class Run:
    """A finished run: its spec (and the spec resolved), the recorded time series and the timing.

    ``series`` holds, per control step (N samples at t_k): ``t`` (N,), ``r_des``, ``r_tip``
    (N, 3) [m], ``err`` (N,) [m], ``q``, ``qd`` (the plant's true joints), ``q_des``, ``qd_des`` (N, 7),
    ``force`` (N, 7) [N, N m] applied to the plant during [t_k, t_k+1), ``force_required`` (N, 7) [N, N m] (what
    the plan asks of the actuators: :func:`required_force`), ``f_ext`` (N, 3) [N] (the task's force on
    the tool), ``scm_active`` (N,) bool, ``ga_evaluations`` (N,), ``predicted`` (N,) [m], ``kp_norm``, ``kv_norm``
    (N,), the controller's own diagnostics, ``violation`` (N,) [m] and ``qpos`` (N, 15) (the full plant state, for
    renders); ``tool_axis`` (N, 3) where the task holds the axis; the series the task's force model declares; and,
    for hardware other than ideal, ``q_meas``, ``qd_meas`` (what the controller observed) and ``force_cmd`` (what
    it commanded) and, with drives in MuJoCo, ``at_limit`` (N, 7) bool (which limits bound in each period; ``force``
    is then the applied force averaged over the period). ``timing`` holds the wall-clock figures: ``wall_s``,
    ``plan_s`` and the controller's timing diagnostics (SCM: ``ga_time`` (N,) [s]). ``plan_stats`` describes the
    joint plan: its ``redundancy``, the smallest ``margin`` of a joint to a limit (fraction of its range) and the
    largest leg velocity ``max_joint_velocity`` [m/s].
    """

    spec: RunSpec
    series: dict[str, np.ndarray]
    timing: dict[str, object]
    plant_summary: dict[str, object]
    resolved: Resolved
    plan_stats: dict[str, object] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.series["t"]


def plan_run(spec: RunSpec, *, progress: Callable[[str], None] | None = None) -> JointPlan:
    """The joint plan of a run: its task's path planned at the control rate on the controller's model, the
    self-motion spent as ``spec.redundancy`` says."""
    res = spec.validate()
    objective = None
    if spec.redundancy == "forces":
        model = res.task.force_model()
        expected = getattr(model, "expected", None) if spec.forces and model is not None else None
        objective = ForceObjective(expected_force=expected, body_set=spec.body_set)
        if not res.hardware.ideal:  # within the drives: their limits less the headroom, the drive the model is told
            from vgt7sim.sim.feasibility import drive_bounds

            objective = drive_bounds(spec, objective)
    planned = plan(res.path, spec.model_params or Params.nominal(), rate_hz=1.0 / spec.settings.control_period,
                   redundancy=spec.redundancy, objective=objective, progress=progress)
    if getattr(res.task, "timing", "fixed") == "fit" and not res.hardware.ideal:
        from vgt7sim.sim.feasibility import fit_timing  # the fastest timing the drives allow

        planned = fit_timing(spec, planned)
    return planned


#: The plans :func:`run` made in this process, by plan key, the least recently used dropped beyond 8 (a few MB).
_SHARED: OrderedDict[tuple, JointPlan] = OrderedDict()
_SHARED_LOCK = threading.Lock()


def _shared_key(spec: RunSpec) -> tuple | None:
    """The plan key under which :func:`shared_plan` keeps a plan, or None where a key may not say what the plan
    depends on: a task compared by identity (a plain class, whose attributes may change between runs) or a key
    that cannot be hashed."""
    task = spec.resolved.task
    by_value = type(task).key is not Task.key or (dataclasses.is_dataclass(task)
                                                   and type(task).__dataclass_params__.frozen)
    if not by_value:
        return None
    key = spec.plan_key
    try:
        hash(key)
    except TypeError:
        return None
    return key


def shared_plan(spec: RunSpec) -> JointPlan:
    """:func:`plan_run` of ``spec``, or the plan an earlier call made for a run of equal plan key (a script that
    runs one task under several controllers, seeds or hardware plans it once). A kept plan's arrays are read-only,
    so that no caller changes another's."""
    key = _shared_key(spec)
    if key is None:
        return plan_run(spec)
    with _SHARED_LOCK:
        found = _SHARED.get(key)
        if found is not None:
            _SHARED.move_to_end(key)
            return found
    planned = plan_run(spec)
    for f in dataclasses.fields(planned):
        value = getattr(planned, f.name)
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    with _SHARED_LOCK:
        _SHARED[key] = planned
        while len(_SHARED) > 8:
            _SHARED.popitem(last=False)
    return planned


def required_force(spec: RunSpec, plan: JointPlan, n: int) -> np.ndarray:
    """What the plan's first ``n`` samples ask of the actuators (n, 7) [N, N m]: the controller model's inverse
    dynamics (the drive it is told of in it) with the task's expected force on the tool where the run applies the
    task's forces (:func:`~vgt7sim.sim.feasibility.envelope_of`). A run's applied force less this is what its
    controller spent on the disturbance, the noise and its own errors."""
    from vgt7sim.sim.feasibility import envelope_of
    from vgt7sim.sim.spec import controller_model

    head = plan if n == len(plan) else plan.window(0, n)
    expected = envelope_of(spec, head).expected
    return controller_model(spec).inverse(head.q, head.qd, head.qdd, expected, check=False)


def _plan_stats(spec: RunSpec, plan: JointPlan, n: int, series: dict) -> dict:
    """The run's ``plan_stats`` (module :class:`Run`), and its ``force_required`` series written into ``series``:
    on limited hardware the feasibility report's own required force, the report beside the run's figures."""
    stats = {"redundancy": plan.stats.get("redundancy", "joint-limits"),
             "force_objective": plan.stats.get("force_objective"),
             "margin": joint_limit_margin(plan.q[:n], spec.model_params or Params.nominal()),
             "max_joint_velocity": float(np.abs(plan.qd[:n, :6]).max())}
    if spec.resolved.hardware.ideal:
        series["force_required"] = required_force(spec, plan, n)
    else:
        from vgt7sim.sim.feasibility import check_plan

        report = check_plan(spec, plan)
        stats["feasibility"] = report.summary()
        series["force_required"] = report.required[:n].copy()
    return stats


def run(spec: RunSpec, *, plan: JointPlan | None = None,
        progress: Callable[[float, str], None] | None = None) -> Run:
    """Simulate one closed-loop run.

    Args:
        spec: what to run (validated first: bad input fails before anything runs).
        plan: the run's joint plan at the control rate (:func:`plan_run`; if None, planned here or the plan of
            an earlier run of this process with an equal plan key, :func:`shared_plan`).
        progress: called now and then with (fraction done, status line).

    Raises:
        UnknownNameError, ParameterError, ControllerError: for a bad spec or controller.
        UnreachableError: the path leaves the workspace.
        DivergenceError: the simulation diverged (names the time).
    """
    if not isinstance(spec, RunSpec):
        raise ParameterError(f"run() needs a RunSpec, got {spec!r}")
    res = spec.validate()
    rate = 1.0 / spec.settings.control_period
    clock = time.perf_counter()
    if plan is None:
        plan = shared_plan(spec)
    elif not isinstance(plan, JointPlan):
        raise ParameterError(f"run(plan=...) must be the run's JointPlan (plan_run(spec)), got {plan!r}")
    plan_s = time.perf_counter() - clock
    loop = ClosedLoop(spec, plan)
    plant = loop.plant
    n = len(plan)
    if spec.duration is not None:
        n = min(n, int(np.floor(spec.duration * rate + 1e-9)) + 1)
    model = loop.force_model
    supervisor = loop.supervisor
    reads = getattr(supervisor, "reads", None)
    if reads and reads not in (getattr(loop.controller, "diagnostics", {}) or {}):
        warnings.warn(f"{spec.label}: the task's supervisor reads the controller's {reads!r} diagnostic, which "
                      f"{res.controller_name} does not report: nothing stops the plan (dob and dob-hw report it)",
                      Vgt7Warning, stacklevel=2)
    task_series = dict(getattr(model, "series", None) or {}) if model is not None else None
    if supervisor is not None:
        task_series = {**(task_series or {}), **supervisor.series}
    rec = Recorder(plan, n, loop.controller, tool_axis=res.holds_axis, task_series=task_series,
                   hardware=not res.hardware.ideal, limits=plant.drives)
    start = time.perf_counter()
    last_report = start

    def report(k: int) -> None:  # between the compiled calls
        progress(k / (n - 1), f"{spec.label}: t = {plant.time:.2f} s of {plan.t[n - 1]:.2f} s, "
                              f"|e| = {rec.series['err'][k - 1] * 1e3:.3f} mm")

    first = rollout.run_periods(loop, rec, n, report if progress is not None else None)
    for k in range(first, n):
        if supervisor is None:
            rec.record_true(k, plant, plan.r[k])
        else:
            q_des, qd_des, _, r_des = loop.desired(k, plant.time)
            rec.series["q_des"][k], rec.series["qd_des"][k], rec.series["r_des"][k] = q_des, qd_des, r_des
            rec.series["plan_time"][k] = loop.plan_time(plant.time)
            rec.record_true(k, plant, r_des)
        if k == n - 1 or loop.done:
            rec.record_measured(k, *loop.measure())
            if k < n - 1:  # the supervisor ended the run early
                n = k + 1
                rec.truncate(n)
            break
        rec.act(k, loop.advance())
        if supervisor is not None:
            supervisor.record(rec.series, k)
        if progress is not None and time.perf_counter() - last_report > 1.0:
            last_report = time.perf_counter()
            progress((k + 1) / (n - 1), f"{spec.label}: t = {plant.time:.2f} s of {plan.t[n - 1]:.2f} s, "
                                        f"|e| = {rec.series['err'][k] * 1e3:.3f} mm")
    rec.finish(n)
    wall = time.perf_counter() - start
    summary = plant.summary()
    stats = _plan_stats(spec, plan, n, rec.series)
    return Run(spec=spec, resolved=res, series=rec.series, timing={**rec.timing, "wall_s": wall, "plan_s": plan_s},
               plant_summary={"timestep": summary.timestep, "substeps": summary.substeps,
                              "integrator": summary.integrator, "mujoco": summary.mujoco_version, "nv": summary.nv},
               plan_stats=stats)
