"""The time series of a run: the plant's true state, what the hardware measured and applied, the controller's
command and diagnostics, and the series the task's force model declares."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control.base import STANDARD_DIAGNOSTICS, Diagnostic
from vgt7sim.errors import ControllerError
from vgt7sim.planning.planner import JointPlan
from vgt7sim.sim.loop import Step
from vgt7sim.sim.plant import Plant


class Recorder:
    """The series of a run (N samples at t_k; see :class:`~vgt7sim.sim.run.Run` for each one).

    Args:
        plan: the desired joint plan.
        n: samples to record.
        controller: the controller (its declared diagnostics become series, after ``f_ext``; the standard ones,
            :data:`~vgt7sim.control.base.STANDARD_DIAGNOSTICS`, first, with their defaults where it does not
            report them; those marked ``timing`` go to :attr:`timing` instead).
        tool_axis: record the plant's tool axis (a task whose path holds the axis).
        task_series: the series the task's force model declares (recorded at their defaults when the forces are
            off).
        hardware: record what the hardware measured and the controller commanded besides the true joints and the
            applied force (``q_meas``, ``qd_meas``, ``force_cmd``): for hardware other than ideal, where they differ.
        limits: record which actuators' limits bound in each period (``at_limit``, (N, 7) bool): for hardware whose
            drives MuJoCo models.
    """

    def __init__(self, plan: JointPlan, n: int, controller, *, tool_axis: bool = False,
                 task_series: Mapping[str, Diagnostic] | None = None, hardware: bool = False,
                 limits: bool = False) -> None:
        declared = dict(getattr(controller, "diagnostics", {}) or {})
        self.name = getattr(controller, "name", type(controller).__name__)
        self.specs = {**STANDARD_DIAGNOSTICS, **declared}
        self.series: dict[str, np.ndarray] = {
            "t": plan.t[:n].copy(), "r_des": plan.r[:n].copy(), "r_tip": np.zeros((n, 3)),
            "err": np.zeros(n), "q": np.zeros((n, 7)), "qd": np.zeros((n, 7)), "q_des": plan.q[:n].copy(),
            "qd_des": plan.qd[:n].copy(), "force": np.zeros((n, 7)), "f_ext": np.zeros((n, 3))}
        self.timing: dict[str, np.ndarray] = {}
        for key, d in self.specs.items():
            target = self.timing if d.timing else self.series
            target[key] = np.full((n, *d.shape), d.default, dtype=d.dtype)
        self.series["violation"] = np.zeros(n)
        self.series["qpos"] = np.zeros((n, 15))
        self.tool_axis = tool_axis
        if tool_axis:
            self.series["tool_axis"] = np.zeros((n, 3))
        self.task_specs = dict(task_series or {})
        for key, d in self.task_specs.items():
            if key in self.series:
                raise ControllerError(f"the task's force model declares the series {key!r}, which the run records "
                                      "already; give it another name")
            self.series[key] = np.full((n, *d.shape), d.default, dtype=d.dtype)
        self.hardware = hardware
        if hardware:
            for key, shape in (("q_meas", 7), ("qd_meas", 7), ("force_cmd", 7)):
                self.series[key] = np.zeros((n, shape))
        self.limits = limits
        if limits:
            self.series["at_limit"] = np.zeros((n, 7), dtype=bool)

    def record_true(self, k: int, plant: Plant, r_des: np.ndarray) -> None:
        """The plant's true state at sample k."""
        s = self.series
        tip = plant.tip
        s["q"][k], s["qd"][k], s["r_tip"][k] = plant.q, plant.qd, tip
        gap = r_des - tip
        s["err"][k] = la.norm(gap)
        s["violation"][k] = plant.loop_violation()
        s["qpos"][k] = plant.qpos
        if self.tool_axis:
            s["tool_axis"][k] = plant.tip_rotation[:, 2]

    def record_measured(self, k: int, q: np.ndarray, qd: np.ndarray) -> None:
        """What the sensor measured at sample k (recorded with non-ideal hardware only)."""
        if self.hardware:
            self.series["q_meas"][k], self.series["qd_meas"][k] = q, qd

    def act(self, k: int, step: Step) -> None:
        """One control step from sample k: the forces, the controller's diagnostics, the task's series."""
        s = self.series
        action, time_s = step.action, step.observation.t
        s["force"][k] = step.applied
        if self.hardware:
            self.record_measured(k, step.observation.q, step.observation.qd)
            s["force_cmd"][k] = action.force
        if step.at_limit is not None and self.limits:
            s["at_limit"][k] = step.at_limit
        if step.tool is not None:
            s["f_ext"][k] = step.tool.force
            for key, value in step.tool.series.items():
                if key not in self.task_specs:
                    raise ControllerError(f"the task's force model reported the series {key!r} at t = {time_s:.6f} s,"
                                          f" which it does not declare; declared: {', '.join(self.task_specs) or 'none'}")
                s[key][k] = value
        for key, value in action.diagnostics.items():
            spec = self.specs.get(key)
            if spec is None:
                raise ControllerError(f"controller {self.name} reported diagnostic {key!r} at t = {time_s:.6f} s, "
                                      f"which it does not declare; declared: {', '.join(self.specs)}")
            target = self.timing if spec.timing else s
            try:
                target[key][k] = value
            except (ValueError, TypeError) as exc:
                raise ControllerError(f"controller {self.name}: diagnostic {key!r} at t = {time_s:.6f} s must have "
                                      f"shape {spec.shape} ({spec.dtype}), got {value!r}") from exc

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` samples of every series (a run its task's supervisor ended early)."""
        for target in (self.series, self.timing):
            for key, value in target.items():
                if isinstance(value, np.ndarray) and value.ndim and len(value) > n:
                    target[key] = value[:n].copy()

    def finish(self, n: int) -> None:
        """The last sample has no control period after it: the forces of the one before are held for the record."""
        if n > 1:
            for key in ("force", "force_cmd"):
                if key in self.series:
                    self.series[key][n - 1] = self.series[key][n - 2]
