"""The figures a run is summarised by: the deterministic summary (:func:`summarize`) and the wall-clock figures
(:func:`timing`). The run-directory format (:mod:`vgt7sim.output.run_dir`) writes them; the main job's table and
the studies read them."""

from __future__ import annotations

import platform

import numba
import numpy as np
import scipy

from vgt7sim._version import __version__
from vgt7sim.errors import ParameterError, TaskError, guarded
from vgt7sim.sim.run import Run

#: Time after which the error is called "after the first instants" in the summaries [s].
TRANSIENT = 0.2
#: Version of the summary's layout (``format_version`` of a run directory).
FORMAT_VERSION = 2


def _options(options) -> dict:
    return {k: v if isinstance(v, bool | int | float | str) else repr(v) for k, v in sorted(options.items())}


def _task_call(task, method: str, *args):
    """A task's own method, its failure one line naming the task."""
    with guarded(TaskError, lambda: f"the {method} of task {task.name}"):
        return getattr(task, method)(*args)


def summarize(r: Run) -> dict:
    """The deterministic summary of a run (no wall-clock figures)."""
    if not isinstance(r, Run):
        raise ParameterError(f"summarize() needs a Run (what run() returns), got {r!r}")
    s, spec, res = r.series, r.spec, r.resolved
    t, err = s["t"], s["err"]
    after = t >= TRANSIENT
    active = s["scm_active"]
    episodes = int(np.count_nonzero(np.diff(np.concatenate(([0], active.astype(int)))) == 1))
    task = res.task
    overlay = _task_call(task, "overlay") if hasattr(task, "overlay") else None
    task_metrics = _task_call(task, "metrics", s)
    if task_metrics is not None and not isinstance(task_metrics, dict):
        raise TaskError(f"the metrics of task {task.name} must be a dict (or None), got {type(task_metrics).__name__}")
    return {
        "format_version": FORMAT_VERSION,
        "label": spec.label,
        "case": res.case.number,
        "controller": res.controller_name,
        "controller_options": _options(spec.controller_options),
        "forces": bool(spec.forces),
        "path": spec.path,
        "task": spec.task if spec.task is None or isinstance(spec.task, str) else task.name,
        "task_name": task.name,
        "hardware": _hardware(res.hardware.describe(), s, res.believed_hardware.info().force_limit),
        "redundancy": spec.redundancy,
        "plan": r.plan_stats,
        "seed": spec.seed,
        "body_set": spec.body_set,
        "duration_s": float(t[-1] - t[0]),
        "max_error_mm": float(err.max() * 1e3),
        "time_of_max_error_s": float(t[int(np.argmax(err))]),
        "rms_error_mm": float(np.sqrt(np.mean(err**2)) * 1e3),
        "max_error_after_transient_mm": float(err[after].max() * 1e3) if after.any() else None,
        "transient_s": TRANSIENT,
        "max_leg_force_N": float(np.abs(s["force"][:, :6]).max()),
        "max_twist_torque_Nm": float(np.abs(s["force"][:, 6]).max()),
        "rms_leg_force_N": float(np.sqrt(np.mean(s["force"][:, :6] ** 2))),
        "rms_leg_force_after_transient_N": float(np.sqrt(np.mean(s["force"][after, :6] ** 2))) if after.any() else None,
        "max_leg_force_after_transient_N": float(np.abs(s["force"][after, :6]).max()) if after.any() else None,
        **_spent(s, after),
        "scm_active_steps": int(active.sum()),
        "scm_activations": episodes,
        "ga_evaluations": int(s["ga_evaluations"].sum()),
        "threshold_mm": float(res.threshold * 1e3),
        "max_loop_violation_um": float(s["violation"].max() * 1e6),
        "task_metrics": task_metrics,
        "task_table": [[c.key, c.header, c.digits] for c in getattr(task, "columns", ())],
        "overlay": None if overlay is None else overlay.as_dict(),
        "plant": {"timestep_s": spec.settings.timestep, "integrator": spec.settings.integrator,
                  "control_rate_hz": 1.0 / spec.settings.control_period, "settings": spec.settings.as_dict()},
        "versions": versions(r.plant_summary["mujoco"]),
    }


def _spent(s: dict, after: np.ndarray) -> dict:
    """The legs' force beyond what the plan requires (the applied force less ``force_required``): what the controller
    spent on the disturbance, the noise and its own errors; RMS over the legs and the samples after the transient,
    and its largest [N]. None where the run records no required force."""
    if "force_required" not in s or not after.any():
        return {"rms_leg_force_spent_N": None, "max_leg_force_spent_N": None}
    spent = (s["force"] - s["force_required"])[after, :6]
    return {"rms_leg_force_spent_N": float(np.sqrt(np.mean(spent**2))),
            "max_leg_force_spent_N": float(np.abs(spent).max())}


def versions(mujoco_version: str) -> dict[str, str]:
    """The software a run's bits depend on (the same versions give the same bits on every x86-64 CPU with FMA:
    docs/validation.md)."""
    return {"vgt7sim": __version__, "mujoco": mujoco_version, "numpy": np.__version__, "scipy": scipy.__version__,
            "numba": numba.__version__, "python": platform.python_version()}


def _hardware(described: dict, s: dict, force_limit=None) -> dict:
    """The hardware's block of a summary: its parts and, where they differ from ideal, how often each actuator's
    limit bound in the plant, how often the controller's own command sat at the limit it knows of (it clipped it:
    the plant then never sees a command beyond it), and the largest command beside the largest applied force."""
    out = dict(described)
    if "at_limit" in s:
        lim = s["at_limit"][:-1] if len(s["at_limit"]) > 1 else s["at_limit"]
        out["limit_fraction"] = [float(x) for x in lim.mean(axis=0)]
        out["limit_fraction_any"] = float(lim.any(axis=1).mean())
    if "force_cmd" in s:
        out["max_leg_force_cmd_N"] = float(np.abs(s["force_cmd"][:, :6]).max())
        if force_limit is not None and np.isfinite(force_limit).any():
            cmd = s["force_cmd"][:-1] if len(s["force_cmd"]) > 1 else s["force_cmd"]
            clipped = np.abs(cmd) >= np.asarray(force_limit) * (1.0 - 1e-9)
            out["command_clip_fraction"] = [float(x) for x in clipped.mean(axis=0)]
            out["command_clip_fraction_any"] = float(clipped.any(axis=1).mean())
    return out


def timing(r: Run) -> dict:
    """The wall-clock figures of a run."""
    ga = np.asarray(r.timing.get("ga_time", np.zeros(len(r.series["t"]))))
    active = r.series["scm_active"]
    sim = float(r.series["t"][-1] - r.series["t"][0])
    return {
        "wall_s": float(r.timing["wall_s"]),
        "plan_s": float(r.timing["plan_s"]),
        "simulated_s": sim,
        "wall_per_simulated_s": float(r.timing["wall_s"]) / sim if sim > 0 else None,
        "ga_total_s": float(ga.sum()),
        "ga_median_ms": float(np.median(ga[active]) * 1e3) if active.any() else None,
        "machine": platform.processor() or platform.machine(),
    }
