"""The main job's tables: each run's figures beside the paper's numbers, the tasks' metrics and the plans against
their drives (markdown, from the runs' summaries)."""

from __future__ import annotations

from collections.abc import Sequence

from vgt7sim.sim.metrics import TRANSIENT
from vgt7sim.tasks.cases import case_study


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
