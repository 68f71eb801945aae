"""The main job: the paper's case studies with every shipped controller, the table beside the paper's numbers
and the comparison figures."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from vgt7sim.control import registry
from vgt7sim.errors import ParameterError, RunDirectoryError
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.output import figures as fig
from vgt7sim.output.run_dir import (
    SUMMARY_FILE,
    TIMING_FILE,
    load_series,
    load_summary,
    load_timing,
    run_directories,
    summarize,
    timing,
    write_run,
)
from vgt7sim.planning.planner import JointPlan
from vgt7sim.sim.loop import RunSpec, plan_run, run
from vgt7sim.tasks.cases import case_study

#: The controllers of the main job.
MAIN_CONTROLLERS = ("cfc", "scm", "scm-smooth", "dob")
#: The tasks of the main job.
MAIN_TASKS = ("drilling",)


def default_runs(cases: Sequence[int] = (1, 2), controllers: Sequence[str] = MAIN_CONTROLLERS,
                 forces: bool | None = None, seed: int = 0, tasks: Sequence[str] = (), force_plans: bool = False,
                 **kwargs) -> list[RunSpec]:
    """The main job's runs: each case with each controller; Case 2 also with forces; then each task with each
    controller (with the task's forces unless ``forces`` is False).

    Args:
        forces: None for each case's variants (Case 2: with and without), or force on/off for all.
        tasks: shipped task names or task files (:mod:`vgt7sim.tasks.drilling`).
        force_plans: also CFC on force-optimal plans (``redundancy="forces"``) of each case's last force
            variant (Case 1 without forces, Case 2 with them), when CFC is among the controllers.
        kwargs: further RunSpec fields.
    """
    specs = []
    for c in cases:
        variants = case_study(c).force_variants if forces is None else (forces,)
        for f in variants:
            for ctl in controllers:
                specs.append(RunSpec(case=c, controller=ctl, forces=f, seed=seed, **kwargs))
    if force_plans and "cfc" in controllers and kwargs.get("redundancy", "joint-limits") == "joint-limits":
        for c in cases:
            f = case_study(c).force_variants[-1] if forces is None else forces
            specs.append(RunSpec(case=c, controller="cfc", forces=f, seed=seed, **{**kwargs, "redundancy": "forces"}))
    task_kwargs = {k: v for k, v in kwargs.items() if k not in ("path", "redundancy")}
    for task in tasks:
        for ctl in controllers:
            specs.append(RunSpec(task=str(task), controller=ctl, forces=forces is not False, seed=seed, **task_kwargs))
    return specs


def _run_one(spec: RunSpec, trajectory: JointPlan, directory: Path, figures: bool,
             progress: Callable[[float, str], None] | None = None) -> dict:
    """One run, written to its directory; returns its summary with timing (runs in a worker process too)."""
    r = run(spec, trajectory=trajectory, progress=progress)
    write_run(r, directory, figures=figures)
    summ = summarize(r)
    summ["timing"] = timing(r)
    return summ


def _cost(spec: RunSpec) -> tuple:
    """Sort key, longest first: GA runs with forces (tasks first), then the longer paths (tasks, Case 1)."""
    name = registry.controller_name(spec.controller)
    return (not (spec.forces and name.startswith("scm")), spec.task is None, spec.case != 1)


def _done_line(summ: dict, directory: Path) -> str:
    return (f"    {summ['label']}: max |e| = {summ['max_error_mm']:.4g} mm, RMS {summ['rms_error_mm']:.4g} mm, "
            f"SCM steps {summ['scm_active_steps']}, wall {summ['timing']['wall_s']:.1f} s -> {directory}")


def _run_parallel(jobs: list[tuple[int, RunSpec, JointPlan]], out: Path, figures: bool, workers: int,
                  say: Callable[[str], None], finished: Callable[[int, dict], None]) -> None:
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending = {pool.submit(_run_one, spec, traj, out / spec.label, figures): (i, spec) for i, spec, traj in jobs}
        try:
            while pending:
                done, _ = wait(pending, timeout=15.0, return_when=FIRST_COMPLETED)
                for f in done:
                    i, _spec = pending.pop(f)
                    finished(i, f.result())
                if not done:
                    say(f"    still running ({time.perf_counter() - start:.0f} s): "
                        + ", ".join(spec.label for _, spec in pending.values()))
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def run_all(specs: Sequence[RunSpec], out: Path | str, *, figures: bool = True,
            progress: Callable[[str], None] | None = None,
            on_run: Callable[[dict, Path], None] | None = None, workers: int = 1) -> list[dict]:
    """Run specs (validated all before the first one runs), writing each run and the comparison.

    Args:
        specs: the runs.
        out: the output directory (one run directory per spec, the table and the comparison figures).
        figures: write the PNG figures.
        progress: called with status lines.
        on_run: called with (summary, run directory) as each run is written (in the calling process).
        workers: runs at a time, each in its own process (1: one after the other, here). The results do not
            depend on it: each run is seeded by its spec.

    Returns the list of summaries (with timing) in ``specs`` order.
    """
    say = progress or (lambda _m: None)
    for s in specs:
        s.validate()
    if workers < 1:
        raise ParameterError(f"workers must be >= 1, got {workers!r}")
    out = Path(out)
    plans: dict[tuple, JointPlan] = {}
    jobs = []
    for i, spec in enumerate(specs):
        key = spec.plan_key
        if key not in plans:
            say(f"planning the task {spec.task}" if spec.task else f"planning case {spec.case}"
                + (f" on the path of {spec.path}" if spec.path else "")
                + (" for low forces" + (" with the cutting force" if spec.forces else "") if spec.redundancy == "forces"
                   else "") + " ...")
            plans[key] = plan_run(spec, progress=(lambda m: say(f"    {m}")) if spec.redundancy == "forces" else None)
        jobs.append((i, spec, plans[key]))
    results: list[dict | None] = [None] * len(specs)

    def finished(i: int, summ: dict) -> None:
        results[i] = summ
        d = out / specs[i].label
        say(_done_line(summ, d))
        if on_run is not None:
            on_run(summ, d)

    if workers == 1 or len(specs) == 1:
        for i, spec, traj in jobs:
            say(f"[{i + 1}/{len(specs)}] running {spec.label}")
            finished(i, _run_one(spec, traj, out / spec.label, figures, lambda f, m: say(f"    {m} ({f:.0%})")))
    else:
        jobs.sort(key=lambda job: _cost(job[1]))
        say(f"running {len(specs)} runs, {workers} at a time: " + ", ".join(spec.label for _, spec, _ in jobs))
        _run_parallel(jobs, out, figures, workers, say, finished)
    everything = _all_runs(out, results)  # type: ignore[arg-type]
    atomic_write_json(out / SUMMARY_FILE, [{k: v for k, v in r.items() if k != "timing"} for r in everything])
    atomic_write_json(out / TIMING_FILE, {r["label"]: r.get("timing", {}) for r in everything})
    atomic_write_text(out / "results.md", results_table(everything))
    if figures:
        series = {res["label"]: load_series(out / res["label"]) for res in everything}
        fig.comparison_figures(out, everything, series)
    return results  # type: ignore[return-value]


def _order(summary: dict) -> tuple:
    ctl = summary["controller"]
    return (summary.get("task") or "", summary["case"], summary["forces"], summary.get("redundancy") == "forces",
            MAIN_CONTROLLERS.index(ctl) if ctl in MAIN_CONTROLLERS else 99, summary["label"])


def _all_runs(out: Path, results: list[dict]) -> list[dict]:
    """This call's runs and every other run directory already in ``out`` (an earlier ``run`` into the same
    place), so that the table and the figures list what the directory holds. A directory of another format
    version is left out of the table, with a line saying so."""
    mine = {r["label"] for r in results}
    others = []
    for d in run_directories(out):
        if d.name in mine:
            continue
        try:
            summ = load_summary(d)
        except RunDirectoryError:
            continue
        others.append({**summ, "timing": load_timing(d)})
    return sorted(results + others, key=_order)


def _fmt(x, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _sig(x, digits: int = 4) -> str:
    """Errors from nanometres to millimetres, in mm with ``digits`` significant digits."""
    return "-" if x is None else f"{x:.{digits}g}"


def results_table(results: Sequence[dict]) -> str:
    """Markdown table of our figures next to the paper's."""
    lines = ["| run | max abs(e) [mm] | paper [mm] | RMS [mm] | max after 0.2 s [mm] | SCM steps (episodes) | "
             "GA time [s] | max leg force [N] | leg force after 0.2 s: max, RMS [N] | max loop violation [um] |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        if r.get("task"):
            continue
        p = case_study(r["case"]).paper
        if r["controller"] not in ("cfc", "scm") or r.get("path") or r.get("redundancy", "joint-limits") != "joint-limits":
            # the paper has only these two, on its paths, with eq 12
            paper = None
        elif r["case"] == 1:
            paper = p.cfc_max_mm if r["controller"] == "cfc" else p.scm_max_mm
        elif r["controller"] == "cfc":
            paper = p.cfc_max_forces_mm if r["forces"] else p.cfc_max_mm
        else:
            bound = p.scm_bound_forces_mm if r["forces"] else p.scm_bound_mm
            paper = None if bound is None else bound
        paper_txt = "-" if paper is None else (f"< {paper:g}" if (r["case"] == 2 and r["controller"] == "scm")
                                               else f"{paper:g}")
        ga = r.get("timing", {}).get("ga_total_s")
        lines.append(f"| {r['label']} | {_sig(r['max_error_mm'])} | {paper_txt} | {_sig(r['rms_error_mm'])} | "
                     f"{_sig(r['max_error_after_transient_mm'])} | {r['scm_active_steps']} ({r['scm_activations']}) | "
                     f"{_fmt(ga, 1)} | {_fmt(r['max_leg_force_N'], 1)} | {_fmt(r.get('max_leg_force_after_transient_N'), 1)}, "
                     f"{_fmt(r.get('rms_leg_force_after_transient_N'), 1)} | {_fmt(r['max_loop_violation_um'], 3)} |")
    if len(lines) == 2:  # task runs only
        lines = []
    drilling = [r for r in results if r.get("drilling")]
    if drilling:
        lines += ([""] if lines else []) + [drilling_table(drilling).rstrip("\n")]
    return "\n".join(lines) + "\n"


def drilling_table(results: Sequence[dict]) -> str:
    """Markdown table of the drilling metrics (:func:`vgt7sim.tasks.drilling.drilling_metrics`) of task runs."""
    lines = ["| task run | lag at breakthrough [um] | plunge [um] | plunge speed [mm/s] | overshoot past plan [um] | "
             "overshoot past depth [um] | depth error at stop [um] | max lateral [um] | max axis error [mrad] | "
             "max thrust [N] | max leg force [N] |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        m = r["drilling"]
        lines.append(f"| {r['label']} | {_fmt(m['lag_at_breakthrough_um'], 1)} | {_fmt(m['plunge_um'], 1)} | "
                     f"{_fmt(m['plunge_speed_mm_s'], 2)} | {_fmt(m['overshoot_past_plan_um'], 2)} | "
                     f"{_fmt(m['overshoot_past_depth_um'], 2)} | {_fmt(m['depth_error_at_stop_um'], 2)} | "
                     f"{_fmt(m['lateral_um'], 2)} | {_fmt(m['axis_error_mrad'], 4)} | {_fmt(m['max_thrust_N'], 1)} | "
                     f"{_fmt(m['max_leg_force_N'], 1)} |")
    return "\n".join(lines) + "\n"

