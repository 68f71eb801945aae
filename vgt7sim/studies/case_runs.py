"""The main job: the paper's case studies with every shipped controller, the table beside the paper's numbers
and the comparison figures."""

from __future__ import annotations

from collections.abc import Callable, Sequence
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
from vgt7sim.sim.metrics import TRANSIENT, summarize, timing
from vgt7sim.sim.plans import PlanCache
from vgt7sim.sim.run import run
from vgt7sim.sim.spec import RunSpec, check_controller
from vgt7sim.studies.execution import check_picklable, run_pool, usable_workers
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
    from vgt7sim.errors import FeasibilityError
    from vgt7sim.sim.feasibility import DEFAULT_RESERVE, check_plan
    from vgt7sim.sim.fixes import fix_for

    reserve = DEFAULT_RESERVE if reserve is None else reserve
    for i, spec, plan in jobs:
        if spec.resolved.hardware.ideal:
            continue
        report = check_plan(spec, plan, reserve=reserve)
        if report.feasible:
            continue
        if strict:
            say(f"{labels[i]}: beyond the hardware; looking for a plan that fits ...")
            advice, _ = fix_for(spec, reserve=reserve, plans=plans)
            raise FeasibilityError(f"{labels[i]}: {report.line()}. Fix: {advice}")
        say(f"warning: {labels[i]}: {report.line()} (vgt7sim analyze --feasibility says what fits; --strict refuses)")


def _planning_line(spec: RunSpec) -> str:
    what = f"the task {spec.resolved.task.name}" if spec.task is not None else f"case {spec.case}" + (
        f" on the path of {spec.path}" if spec.path else "")
    if spec.redundancy == "forces":
        what += " for low forces" + (" with the cutting force" if spec.forces else "")
    return f"planning {what} ..."


def run_all(specs: Sequence[RunSpec], out: Path | str, *, figures: bool = True,
            progress: Callable[[str], None] | None = None,
            on_run: Callable[[dict, Path], None] | None = None, workers: int = 1, strict: bool = False,
            reserve: float | None = None) -> list[dict]:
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
    jobs = []
    for i, spec in enumerate(specs):
        if spec not in plans:
            say(_planning_line(spec))
        jobs.append((i, spec, plans.get(spec, progress=(lambda m: say(f"    {m}")) if spec.redundancy == "forces"
                                        else None)))
    _check_feasible(jobs, labels, say, plans, strict=strict, reserve=reserve)
    results: list[dict | None] = [None] * len(specs)

    def finished(i: int, summ: dict) -> None:
        results[i] = summ
        d = out / labels[i]
        say(_done_line(summ, d))
        if on_run is not None:
            on_run(summ, d)

    rollout.wait_compiled()  # the compiled period's kernel, where the warm-up compiles it beside the planning
    try:
        if workers == 1 or len(specs) == 1:
            for i, spec, plan in jobs:
                say(f"[{i + 1}/{len(specs)}] running {labels[i]}")
                finished(i, _run_one(spec, plan, out / labels[i], figures, lambda f, m: say(f"    {m} ({f:.0%})")))
        else:
            jobs.sort(key=lambda job: _cost(job[1]))
            check_picklable([(spec,) for _, spec, _ in jobs], lambda j: f"the run {labels[jobs[j][0]]}")
            say(f"running {len(specs)} runs, {workers} at a time, the longest first")
            run_pool(_run_one, [(spec, plan, out / labels[i], figures) for i, spec, plan in jobs], workers=workers,
                     on_result=lambda j, summ: finished(jobs[j][0], summ),  # type: ignore[arg-type]
                     on_idle=lambda s, running, waiting: say(
                         f"    {s:.0f} s: running " + ", ".join(labels[jobs[j][0]] for j in running)
                         + (f"; {waiting} waiting" if waiting else "")))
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
        series = {res["label"]: load_series(out / res["label"]) for res in everything}
        fig.comparison_figures(out, everything, series)
        _task_figures(specs, everything, series, out)
    return results  # type: ignore[return-value]


def _task_figures(specs: Sequence[RunSpec], results: Sequence[dict], series: dict[str, dict], out: Path) -> list[Path]:
    """Each task's own figure (:meth:`~vgt7sim.tasks.base.Task.figure`) of its runs with forces, by controller."""
    written = []
    tasks = {s.resolved.task.name: s.resolved.task for s in specs if s.task is not None}
    for name, task in tasks.items():
        rs = [r for r in results if r.get("task_name") == name and r.get("task_metrics") and r["forces"]]
        if not rs:
            continue
        names = {r["label"]: r["controller"].upper() + fig.hardware_suffix(r) for r in rs}
        figure = task.figure({names[r["label"]]: series[r["label"]] for r in rs},
                             {names[r["label"]]: r["task_metrics"] for r in rs}, fig.run_color)
        if figure is not None:
            written.append(fig.save_figure(figure, out / f"fig_{name}.png"))
    return written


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


def _fmt(x, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _sig(x, digits: int = 4) -> str:
    """Errors from nanometres to millimetres, in mm with ``digits`` significant digits."""
    return "-" if x is None else f"{x:.{digits}g}"


def _limits(r: dict) -> str:
    """How often the plant's limit bound and how often the controller's own command sat at its limit (the
    summary's ``limit_fraction_any`` and ``command_clip_fraction_any``) [%], ``-`` where there is no limit."""
    hw = r.get("hardware") or {}
    plant, command = hw.get("limit_fraction_any"), hw.get("command_clip_fraction_any")
    if plant is None and command is None:
        return "-"
    return f"{_fmt(None if plant is None else 100 * plant, 1)}, {_fmt(None if command is None else 100 * command, 1)}"


def results_table(results: Sequence[dict], *, earlier: Sequence[str] = ()) -> str:
    """Markdown table of our figures next to the paper's (``earlier``: runs of the table found in the output directory
    from an earlier call, named in a footer)."""
    lines = [f"| run | hardware | max abs(e) [mm] | paper [mm] | RMS [mm] | max after {TRANSIENT:g} s [mm] | "
             f"SCM steps (episodes) | GA time [s] | max leg force [N] | leg force after {TRANSIENT:g} s: max, RMS [N] | "
             "at a limit: plant, command [%] | max loop violation [um] |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        if r.get("task"):
            continue
        p = case_study(r["case"]).paper
        hw = (r.get("hardware") or {}).get("name", "ideal")
        if r["controller"] not in ("cfc", "scm") or r.get("path") or r.get("redundancy", "joint-limits") != "joint-limits" \
                or hw != "ideal":
            # the paper has only these two, on its paths, with eq 12, on ideal hardware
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
        lines.append(f"| {r['label']} | {hw} | {_sig(r['max_error_mm'])} | {paper_txt} | {_sig(r['rms_error_mm'])} | "
                     f"{_sig(r['max_error_after_transient_mm'])} | {r['scm_active_steps']} ({r['scm_activations']}) | "
                     f"{_fmt(ga, 1)} | {_fmt(r['max_leg_force_N'], 1)} | {_fmt(r.get('max_leg_force_after_transient_N'), 1)}, "
                     f"{_fmt(r.get('rms_leg_force_after_transient_N'), 1)} | {_limits(r)} | "
                     f"{_fmt(r['max_loop_violation_um'], 3)} |")
    if len(lines) == 2:  # task runs only
        lines = []
    names = sorted({r["task_name"] for r in results if r.get("task") and r.get("task_metrics") and r.get("task_table")})
    for name in names:
        rs = [r for r in results if r.get("task") and r.get("task_name") == name and r.get("task_metrics")]
        lines += ([""] if lines else []) + [task_table(rs).rstrip("\n")]
    feasible = feasibility_table(results)
    if feasible:
        lines += ([""] if lines else []) + [feasible.rstrip("\n")]
    if earlier:
        lines += ["", f"Also in this directory, from earlier runs (not run now): {', '.join(sorted(earlier))}."]
    return "\n".join(lines) + "\n"


def feasibility_table(results: Sequence[dict]) -> str:
    """Markdown table of each limited-hardware run's plan against its drives (the summaries' ``plan.feasibility``,
    :mod:`vgt7sim.planning.feasibility`), empty where no run has one."""
    rs = [r for r in results if (r.get("plan") or {}).get("feasibility", {}).get("limited")]
    if not rs:
        return ""
    rule = rs[0]["plan"]["feasibility"]["rule"]
    lines = [f"Plans against their drives ({rule}; `vgt7sim analyze --feasibility`):", "",
             "| run | hardware | verdict | least headroom [N, N m] | share of the force at rest | where | why |",
             "|---|---|---|---:|---:|---|---|"]
    for r in rs:
        f = r["plan"]["feasibility"]
        hw = (r.get("hardware") or {}).get("name", "ideal")
        lines.append(f"| {r['label']} | {hw} | {f['verdict']} | {f['least_headroom']:.1f} | "
                     f"{f['least_headroom_share']:.0%} | {f['joint']} at {f['at_s']:.3f} s | {f['why']} |")
    return "\n".join(lines) + "\n"


def task_table(results: Sequence[dict]) -> str:
    """Markdown table of a task's metrics (its summaries' ``task_metrics``, in the columns of their ``task_table``)."""
    columns = results[0]["task_table"]
    lines = ["| task run | hardware | " + " | ".join(header for _, header, _ in columns)
             + " | at a limit: plant, command [%] |", "|---|---|" + "---:|" * (len(columns) + 1)]
    for r in results:
        m = r["task_metrics"]
        hw = (r.get("hardware") or {}).get("name", "ideal")
        lines.append(f"| {r['label']} | {hw} | " + " | ".join(_fmt(m.get(key), digits) for key, _, digits in columns)
                     + f" | {_limits(r)} |")
    return "\n".join(lines) + "\n"
