"""The main job: the paper's case studies with every shipped controller, the table beside the paper's numbers
and the comparison figures."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from functools import partial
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
    remove_partial_runs,
    run_directories,
    write_run,
)
from vgt7sim.planning.planner import JointPlan
from vgt7sim.sim import rollout
from vgt7sim.sim.metrics import summarize, timing
from vgt7sim.sim.plans import PlanCache
from vgt7sim.sim.run import run
from vgt7sim.sim.spec import RunSpec, check_controller
from vgt7sim.studies.execution import Pool, check_picklable, usable_workers
from vgt7sim.studies.tables import results_table
from vgt7sim.tasks.cases import case_study
from vgt7sim.tasks.registry import MAIN_JOB_HARDWARE_TASKS, MAIN_JOB_TASKS

#: The controllers of the main job.
MAIN_CONTROLLERS = ("cfc", "scm", "scm-smooth", "dob", "dob-hw", "dob-kf")
#: The main job's runs on real hardware: (profile, controllers) pairs, on Case 2 with forces and on each task (the
#: rigid drive of ``industrial``, then dob-hw on its drive train, known to it).
MAIN_HARDWARE = (("industrial", ("cfc", "dob-hw")), ("industrial-drive", ("dob-hw",)))
#: The tasks of the main job, after the case studies.
MAIN_TASKS = MAIN_JOB_TASKS


def default_runs(cases: Sequence[int] = (1, 2), controllers: Sequence[str] = MAIN_CONTROLLERS,
                 forces: bool | None = None, seed: int = 0, tasks: Sequence[str] = (), force_plans: bool = False,
                 hardware_runs: bool = False, **kwargs) -> list[RunSpec]:
    """The main job's runs: each case with each controller; Case 2 also with forces; then each task with each
    controller (with the task's forces unless ``forces`` is False).

    Args:
        forces: None for each case's variants (Case 2: with and without), or force on/off for all.
        tasks: tasks by name, file or ``FILE.py:Class`` (:mod:`vgt7sim.tasks.registry`).
        force_plans: also CFC on force-optimal plans (``redundancy="forces"``) of each case's last force
            variant (Case 1 without forces, Case 2 with them), when CFC is among the controllers.
        hardware_runs: also the controllers of :data:`MAIN_HARDWARE` on their profiles, on Case 2 with forces (when
            Case 2 is among the cases) and on each task; and, with the main job's tasks, the tasks it runs on
            limited hardware only (:data:`~vgt7sim.tasks.registry.MAIN_JOB_HARDWARE_TASKS`).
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
            specs.append(RunSpec(task=task, controller=ctl, forces=forces is not False, seed=seed, **task_kwargs))
    for profile, ctls in MAIN_HARDWARE if hardware_runs else ():
        extra = {**task_kwargs, "hardware": profile}
        for ctl in ctls:
            if 2 in cases and forces is not False:
                specs.append(RunSpec(case=2, controller=ctl, forces=True, seed=seed, **extra))
            for task in tasks:
                specs.append(RunSpec(task=task, controller=ctl, forces=forces is not False, seed=seed, **extra))
    if hardware_runs and forces is not False and list(tasks) == list(MAIN_TASKS):
        for task, profile, ctls in MAIN_JOB_HARDWARE_TASKS:
            for ctl in ctls:
                specs.append(RunSpec(task=task, controller=ctl, forces=True, seed=seed,
                                     **{**task_kwargs, "hardware": profile}))
    return specs


def _run_one(spec: RunSpec, plan: JointPlan, directory: Path, figures: bool,
             progress: Callable[[float, str], None] | None = None) -> dict:
    """One run, written to its directory; returns its summary with timing (runs in a worker process too)."""
    r = run(spec, plan=plan, progress=progress)
    summ = summarize(r)
    write_run(r, directory, figures=figures, summary=summ)
    return {**summ, "timing": timing(r)}


def _cost(spec: RunSpec) -> tuple:
    """Sort key, longest first: GA runs with forces (tasks first), then the longer paths (tasks, Case 1)."""
    name = registry.controller_name(spec.controller)
    return (not (spec.forces and name.startswith("scm")), spec.task is None, spec.case != 1)


def _done_line(summ: dict, directory: Path) -> str:
    return (f"    {summ['label']}: max |e| = {summ['max_error_mm']:.4g} mm, RMS {summ['rms_error_mm']:.4g} mm, "
            f"SCM steps {summ['scm_active_steps']}, wall {summ['timing']['wall_s']:.1f} s -> {directory}")


def _check_feasible(jobs, labels, say, plans, *, strict: bool, reserve: float | None) -> None:
    """Each plan on limited hardware against its drives: a one-line warning where it is beyond them, or with
    ``strict`` a :class:`~vgt7sim.errors.FeasibilityError` naming the fix (:func:`~vgt7sim.sim.feasibility.fix_for`)."""
    from vgt7sim.sim.feasibility import check_plan

    reserve = _reserve(reserve)
    for i, spec, plan in jobs:
        if not spec.resolved.hardware.ideal:
            _verdict(spec, labels[i], check_plan(spec, plan, reserve=reserve), say, plans, strict=strict, reserve=reserve)


def _reserve(reserve: float | None) -> float:
    from vgt7sim.sim.feasibility import DEFAULT_RESERVE

    return DEFAULT_RESERVE if reserve is None else reserve


def _verdict(spec: RunSpec, label: str, report, say, plans, *, strict: bool, reserve: float) -> None:
    """A plan's feasibility report said: nothing where it fits, else a warning, or with ``strict`` the error."""
    from vgt7sim.errors import FeasibilityError
    from vgt7sim.sim.fixes import fix_for

    if report.feasible:
        return
    if strict:
        say(f"{label}: beyond the hardware; looking for a plan that fits ...")
        advice, _ = fix_for(spec, reserve=reserve, plans=plans)
        raise FeasibilityError(f"{label}: {report.line()}. Fix: {advice}")
    say(f"warning: {label}: {report.line()} (vgt7sim analyze --feasibility says what fits; --strict refuses)")


def _plan_job(spec: RunSpec, limited: Sequence[RunSpec], reserve: float) -> tuple:
    """In a worker: the plan of ``spec``, the feasibility reports of the runs on limited hardware that share it,
    and the planner's progress lines."""
    from vgt7sim.sim.feasibility import check_plan
    from vgt7sim.sim.run import plan_run

    lines: list[str] = []
    plan = plan_run(spec, progress=lines.append if spec.redundancy == "forces" else None)
    return plan, [check_plan(s, plan, reserve=reserve) for s in limited], lines


def _plan_cost(spec: RunSpec) -> tuple:
    """Sort key of plans: the longest first (a force-optimal plan of Case 1), then the tasks' (their runs are the
    longest), the other force-optimal plans, Case 1, Case 2."""
    return (not (spec.redundancy == "forces" and spec.case == 1), spec.task is None, spec.redundancy != "forces",
            spec.case != 1)


def _run_cost(spec: RunSpec, plan: JointPlan) -> tuple:
    """Sort key of runs whose plans came back together: GA runs with forces first, then the longest plans."""
    return (_cost(spec)[0], -float(plan.t[-1] - plan.t[0]))


def _pooled(specs: Sequence[RunSpec], plans: PlanCache, out: Path, figures: bool, workers: int, say, finished, *,
            strict: bool, reserve: float | None, beforehand: Callable[[], None] | None) -> None:
    """The plans and the runs on ``workers`` processes: each distinct plan is made in a worker (the longest first)
    and its runs are handed over as it comes back (their plan checked against the drives first); with ``strict``
    no run starts before every plan is in and fits. The runs wait for the compiled period's kernel where it is
    being compiled beside the planning (:func:`vgt7sim.sim.rollout.compiling`)."""
    reserve = _reserve(reserve)
    labels = [s.label for s in specs]
    check_picklable([(spec,) for spec in specs], lambda i: f"the run {labels[i]}")
    users: dict[tuple, list[int]] = {}
    for i, spec in enumerate(specs):
        users.setdefault(spec.plan_key, []).append(i)
    keys = sorted(users, key=lambda k: _plan_cost(specs[users[k][0]]))
    ready: list[int] = []
    planned, start, last = 0, time.perf_counter(), time.perf_counter()
    say(f"planning {len(keys)} path{'s' if len(keys) > 1 else ''} and running {len(specs)} runs, {workers} at a time, "
        "the longest first")
    with Pool(workers) as pool:
        for k in keys:
            limited = [specs[i] for i in users[k] if not specs[i].resolved.hardware.ideal]
            pool.submit(("plan", k), _plan_job, specs[users[k][0]], limited, reserve)
        if beforehand is not None:
            beforehand()
        while len(pool) or ready:
            if ready and (not strict or planned == len(keys)) and not rollout.compiling():
                for i in sorted(ready, key=lambda i: _run_cost(specs[i], plans.get(specs[i]))):
                    pool.submit(("run", i), _run_one, specs[i], plans.get(specs[i]), out / labels[i], figures)
                ready.clear()
            if not len(pool):  # every plan in, the runs waiting for the period's kernel
                time.sleep(0.5)
            done = pool.finished(timeout=0.5 if ready else 15.0)
            for (what, x), result in done:
                if what == "run":
                    finished(x, result)
                    continue
                plan, reports, lines = result
                first = specs[users[x][0]]
                say(_planning_line(first).replace("planning", "planned", 1).rstrip(" ."))
                for line in lines:
                    say(f"    {line}")
                plans.put(first, plan)
                planned += 1
                limited = [i for i in users[x] if not specs[i].resolved.hardware.ideal]
                for i, report in zip(limited, reports, strict=True):
                    _verdict(specs[i], labels[i], report, say, plans, strict=strict, reserve=reserve)
                ready += users[x]
            now = time.perf_counter()
            if done:
                last = now
            elif now - last >= 15.0:
                last = now
                say(f"    {now - start:.0f} s: " + ", ".join(
                    labels[x] if what == "run" else _planning_line(specs[users[x][0]]).rstrip(" .")
                    for what, x in pool.running()) + (f"; {len(pool) - len(pool.running())} waiting"
                                                      if len(pool) > workers else ""))


def _planning_line(spec: RunSpec) -> str:
    what = f"the task {spec.resolved.task.name}" if spec.task is not None else f"case {spec.case}" + (
        f" on the path of {spec.path}" if spec.path else "")
    if spec.redundancy == "forces":
        what += " for low forces" + (" with the cutting force" if spec.forces else "")
    return f"planning {what} ..."


def run_all(specs: Sequence[RunSpec], out: Path | str, *, figures: bool = True,
            progress: Callable[[str], None] | None = None,
            on_run: Callable[[dict, Path], None] | None = None, workers: int = 1, strict: bool = False,
            reserve: float | None = None, beforehand: Callable[[], None] | None = None) -> list[dict]:
    """Run specs (validated all before the first one runs), writing each run and the comparison.

    Args:
        specs: the runs.
        out: the output directory (one run directory per spec, the table and the comparison figures).
        figures: write the PNG figures.
        progress: called with status lines.
        on_run: called with (summary, run directory) as each run is written (in the calling process).
        workers: runs at a time, each in its own process (1: one after the other, here). The results do not
            depend on it: each run is seeded by its spec.
        strict: refuse (:class:`~vgt7sim.errors.FeasibilityError`, before any run) a plan that is not feasible
            (:mod:`vgt7sim.planning.feasibility`, with ``reserve``, None: its default), naming the fix; otherwise
            such a run is warned of in one line.
        beforehand: called in this process before the first run (with workers: while they make the plans), for
            the command line's checks (:func:`vgt7sim.cli.common.warn_unstable`).

    Returns the list of summaries (with timing) in ``specs`` order.
    """
    say = progress or (lambda _m: None)
    built = set()
    for s in specs:
        s.validate()
        key = (s.controller, repr(sorted(s.controller_options.items())), s.body_set, s.model_params, s.case, s.task)
        if key not in built:  # a controller whose constructor fails is named before any planning
            check_controller(s)
            built.add(key)
    workers = usable_workers(workers, say)
    labels = [s.label for s in specs]
    twice = sorted({x for x in labels if labels.count(x) > 1})
    if twice:
        raise ParameterError(f"two runs would write the same directory {twice[0]!r}: each run of a job must differ "
                             "(controller, case, task, forces or hardware)")
    out, plans = Path(out), PlanCache()
    results: list[dict | None] = [None] * len(specs)

    def finished(i: int, summ: dict) -> None:
        results[i] = summ
        d = out / labels[i]
        say(_done_line(summ, d))
        if on_run is not None:
            on_run(summ, d)

    pooled = workers > 1 and len(specs) > 1
    try:
        if not pooled:
            if beforehand is not None:
                beforehand()
            jobs = []
            for i, spec in enumerate(specs):
                if spec not in plans:
                    say(_planning_line(spec))
                jobs.append((i, spec, plans.get(spec, progress=(lambda m: say(f"    {m}")) if spec.redundancy == "forces"
                                                else None)))
            _check_feasible(jobs, labels, say, plans, strict=strict, reserve=reserve)
            rollout.wait_compiled()  # the compiled period's kernel, where the warm-up compiles it beside the planning
            for i, spec, plan in jobs:
                say(f"[{i + 1}/{len(specs)}] running {labels[i]}")
                finished(i, _run_one(spec, plan, out / labels[i], figures, lambda f, m: say(f"    {m} ({f:.0%})")))
        else:
            _pooled(specs, plans, out, figures, workers, say, finished, strict=strict, reserve=reserve,
                    beforehand=beforehand)
    except BaseException:  # an error, Ctrl-C or SIGTERM: what a killed worker was writing goes, finished runs stay
        remove_partial_runs(out, labels)
        raise
    everything = _all_runs(out, results)  # type: ignore[arg-type]
    atomic_write_json(out / SUMMARY_FILE, [{k: v for k, v in r.items() if k != "timing"} for r in everything])
    atomic_write_json(out / TIMING_FILE, {r["label"]: r.get("timing", {}) for r in everything})
    mine = set(labels)
    atomic_write_text(out / "results.md", results_table(everything, earlier=[r["label"] for r in everything
                                                                             if r["label"] not in mine]))
    if figures:
        _final_figures([s for s in specs if s.task is not None], everything, out, workers if pooled else 1)
    return results  # type: ignore[return-value]


def _final_figures(task_specs: Sequence[RunSpec], results: Sequence[dict], out: Path, workers: int) -> None:
    """The comparison figures and each task's own, drawn by ``workers`` processes together."""
    if workers == 1:
        _figures_part(task_specs, results, out, None)
        return
    with Pool(workers) as pool:
        for k in range(workers):
            pool.submit(k, _figures_part, task_specs, results, out, (k, workers))
        while len(pool):
            pool.finished()


def _figures_part(task_specs: Sequence[RunSpec], results: Sequence[dict], out: Path,
                  part: tuple[int, int] | None) -> None:
    """The figures of ``part`` (:func:`vgt7sim.output.figures.select`) of the comparison figures and the tasks'."""
    series = {res["label"]: load_series(out / res["label"]) for res in results}
    for path, make in fig.select(fig.comparison_list(out, results, series) + _task_figures(task_specs, results, series,
                                                                                             out), part):
        figure = make()
        if figure is not None:  # a task may have no figure
            fig.save_figure(figure, path)


def _task_figures(task_specs: Sequence[RunSpec], results: Sequence[dict], series: dict[str, dict],
                  out: Path) -> list[tuple[Path, Callable]]:
    """Each task's own figure (:meth:`~vgt7sim.tasks.base.Task.figure`) of its runs with forces, by controller, as
    (path, a function that draws it or returns None)."""
    figures: list[tuple[Path, Callable]] = []
    tasks = {s.resolved.task.name: s.resolved.task for s in task_specs}
    for name, task in tasks.items():
        rs = [r for r in results if r.get("task_name") == name and r.get("task_metrics") and r["forces"]]
        if not rs:
            continue
        names = {r["label"]: r["controller"].upper() + fig.hardware_suffix(r) for r in rs}
        figures.append((out / f"fig_{name}.png", partial(
            task.figure, {names[r["label"]]: series[r["label"]] for r in rs},
            {names[r["label"]]: r["task_metrics"] for r in rs}, fig.run_color)))
    return figures


def _order(summary: dict) -> tuple:
    ctl = summary["controller"]
    hw = (summary.get("hardware") or {}).get("name", "ideal")
    return (summary.get("task") or "", summary["case"], summary["forces"], summary.get("redundancy") == "forces",
            hw != "ideal", hw, MAIN_CONTROLLERS.index(ctl) if ctl in MAIN_CONTROLLERS else 99, summary["label"])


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
