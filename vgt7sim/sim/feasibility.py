"""A run's plan against its drives (:mod:`vgt7sim.planning.feasibility`), from its spec: the controller's model with
the drive it is told, the run's hardware limits, and the task's force on the tool where the run applies it."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from vgt7sim.errors import FeasibilityError, ParameterError, TaskError, Vgt7Warning, guarded
from vgt7sim.planning.feasibility import (
    DEFAULT_RESERVE,
    DriveLimits,
    Feasibility,
    ForceEnvelope,
    feasibility,
    headroom_asked,
)
from vgt7sim.planning.planner import JointPlan
from vgt7sim.sim.spec import RunSpec, controller_model, statistics_of


def _declared(spec: RunSpec):
    """``(force model, variance (3,), bounded or None)`` of the run's task where the run applies its forces (the
    model None where it does not): what its force model declares of its random part and of a bounded force
    (``statistics().white_variance``, ``bounded(t)``), a failing declaration named."""
    res = spec.validate()
    model = res.task.force_model() if spec.forces else None
    if model is None:
        return None, (0.0, 0.0, 0.0), None
    stats = statistics_of(spec)
    bounded = getattr(model, "bounded", None)
    return model, (0.0, 0.0, 0.0) if stats is None else tuple(stats.white_variance), (
        bounded if callable(bounded) else None)


def envelope_of(spec: RunSpec, plan: JointPlan) -> ForceEnvelope:
    """The task's force on the tool along ``plan`` as its force model declares it: ``expected(t, rd)`` (the
    deterministic part), ``statistics().white_variance`` (the random part) and ``bounded(t)`` (a bounded force of
    any direction); none where the run does not apply the task's forces or the model declares none of them."""
    n = len(plan)
    model, variance, bounded_of = _declared(spec)
    if model is None:
        return ForceEnvelope.none(n)
    name = spec.resolved.task.name
    with guarded(TaskError, lambda: f"the force model of task {name}", lambda: " (its expected force along the plan)"):
        expected = model.expected(plan.t, plan.rd) if callable(getattr(model, "expected", None)) else np.zeros((n, 3))
        bounded = None if bounded_of is None else bounded_of(plan.t)
    expected = np.asarray(expected, dtype=float)
    if expected.shape != (n, 3) or not np.isfinite(expected).all():
        raise TaskError(f"the force model of task {name}: expected() must return a finite ({n}, 3) [N], got shape "
                        f"{expected.shape}")
    if bounded is not None:
        bounded = np.asarray(bounded, dtype=float)
        if bounded.shape != (n,) or not (np.isfinite(bounded).all() and (bounded >= 0).all()):
            raise TaskError(f"the force model of task {name}: bounded() must return ({n},) finite amplitudes >= 0 [N]")
    return ForceEnvelope(expected=expected, variance=variance, bounded=bounded)


#: What a force-optimal plan within the drives keeps beyond the margin, as a share of each force at rest (its
#: penalty's optimum leaves the forces a little past its bounds) [-].
BOUND_SLACK = 0.01
#: What a timing fitted to the drives keeps beyond the margin, as a share of each force at rest [-]: a time-optimal
#: profile accelerates at its limits and switches at once, and the controller's corrections of what that costs it
#: through the delay and the lag need force too. 0.3 is the least of 0.1, 0.2, 0.3, 0.4 at which the fitted path of
#: ``examples/paths/fit_to_drives.toml`` under ``industrial`` (dob-hw) binds in no period (5.9 % at 0.1, 1.1 % at
#: 0.2); docs/results/feasibility.md. Where the path's load at rest leaves less, the path's own timing stands if it
#: is feasible (with a warning), and the run is refused if not.
TIMING_RESERVE = 0.3


def drive_bounds(spec: RunSpec, objective, *, reserve: float = DEFAULT_RESERVE):
    """``objective`` (a :class:`~vgt7sim.planning.redundancy.ForceObjective`) with the run's drives in it: the drive
    the controller's model is told of, and each actuator's force bounded by what its hardware gives less the
    headroom the feasibility check asks (:func:`~vgt7sim.planning.feasibility.headroom_asked`)."""
    from dataclasses import replace

    res = spec.validate()
    limits = DriveLimits.of(res.hardware.info())
    model = controller_model(spec)
    _, variance, bounded = _declared(spec)

    def bounds(t: np.ndarray, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        margin = headroom_asked(model, q, qd, limits, variance, None if bounded is None else bounded(t), reserve)
        margin = margin + BOUND_SLACK * np.where(np.isfinite(limits.static_limit), limits.static_limit, 0.0)
        lo, hi, _ = limits.bounds(qd)
        return lo + margin, hi - margin

    return replace(objective, drive=model.drive, force_bounds=bounds if limits.limited else None)


def fit_timing(spec: RunSpec, plan: JointPlan, *, reserve: float = DEFAULT_RESERVE) -> JointPlan:
    """``plan`` on the fastest timing whose forces keep the feasibility check's headroom and :data:`TIMING_RESERVE`
    on the run's hardware (:func:`~vgt7sim.planning.time_scaling.retime_plan`)."""
    from vgt7sim.planning.time_scaling import retime_plan

    res = spec.validate()
    report, model, limits, env = _checked(spec, plan, reserve)
    jt, f = model.tip_force_map(plan.q), env.expected
    tool = -(jt[..., 0] * f[:, None, 0] + jt[..., 1] * f[:, None, 1] + jt[..., 2] * f[:, None, 2])  # -J^T f
    try:
        fitted = retime_plan(plan, model, limits, report.margin + TIMING_RESERVE * report.scale, tool)
    except ParameterError as exc:
        if report.feasible:  # the path's load at rest leaves no timing the reserve: its own timing stands
            warnings.warn(f"{spec.label}: no timing of its path keeps {TIMING_RESERVE:.0%} of each force at rest for "
                          f"the controller on {res.hardware.name} ({exc}); its own timing, which keeps the "
                          f"feasibility check's headroom, stands", Vgt7Warning, stacklevel=3)
            return replace(plan, stats={**plan.stats, "timing": "fixed: no faster timing keeps the reserve"})
        raise FeasibilityError(f"{spec.label}: no timing of its path keeps the drives' headroom on "
                               f"{res.hardware.name} ({report.rule} and {TIMING_RESERVE:.0%} for the controller), "
                               f"and its own timing does not keep it either: {exc}") from None
    return fitted


def _checked(spec: RunSpec, plan: JointPlan, reserve: float):
    """``(report, the controller's model, the drives' limits, the task's envelope)`` of :func:`check_plan`."""
    limits = DriveLimits.of(spec.validate().hardware.info())
    model, env = controller_model(spec), envelope_of(spec, plan)
    report = feasibility(model, plan.t, plan.q, plan.qd, plan.qdd, limits, env, reserve=reserve)
    return report, model, limits, env


def check_plan(spec: RunSpec, plan: JointPlan, *, reserve: float = DEFAULT_RESERVE) -> Feasibility:
    """The run's plan against the limits of its hardware (the run's own profile, not what the controller is told),
    with the controller's model and the task's forces (:func:`envelope_of`)."""
    return _checked(spec, plan, reserve)[0]
