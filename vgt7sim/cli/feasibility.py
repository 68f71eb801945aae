"""``vgt7sim analyze --feasibility``: whether a task's plan fits the drives of each hardware profile, before any run
(:mod:`vgt7sim.planning.feasibility`), and where one does not, what fits."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_feasibility_arguments(p: argparse.ArgumentParser) -> None:
    """The feasibility report's arguments on ``analyze``'s parser (``--task`` is the bound's)."""
    p.add_argument("--feasibility", action="store_true",
                   help="report whether the plan of a task (or the case, with its forces) fits the drives of each "
                        "profile: the least headroom, where and why, and what fits where it does not")
    p.add_argument("--redundancy", default="joint-limits", choices=["joint-limits", "forces"],
                   help="--feasibility: the plan's redundancy (as for run)")
    p.add_argument("--reserve", type=float, default=None, metavar="SHARE",
                   help="--feasibility: the share of each force limit kept for the controller (default 0.1)")
    p.add_argument("--no-fix", action="store_true", help="--feasibility: do not look for a plan that fits")


def run_feasibility(args: argparse.Namespace) -> int:
    """Print the report for ``args.task`` (or the case) under ``args.hardware`` (or every shipped profile); exit 4
    where a plan is beyond its hardware."""
    from vgt7sim.files import atomic_write_text, check_writable_file
    from vgt7sim.hardware import PROFILES
    from vgt7sim.planning.feasibility import DEFAULT_RESERVE, check_reserve
    from vgt7sim.sim.feasibility import check_plan
    from vgt7sim.sim.fixes import fix_for
    from vgt7sim.sim.plans import PlanCache
    from vgt7sim.sim.spec import RunSpec

    if args.json:
        check_writable_file(args.json, suffix=".json")
    reserve = check_reserve(DEFAULT_RESERVE if args.reserve is None else args.reserve)
    profiles = [args.hardware] if args.hardware else [p for p in PROFILES if p != "ideal"]
    plans = PlanCache()
    rows, out = [], []
    for hw in profiles:
        spec = RunSpec(case=args.case, task=args.task, hardware=hw, forces=True, redundancy=args.redundancy)
        print(f"feasibility: {spec.label} ...", file=sys.stderr, flush=True)
        report = check_plan(spec, plans.get(spec), reserve=reserve)
        entry = {"run": spec.label, "hardware": hw, **report.summary()}
        advice = "-"
        if not report.feasible and not args.no_fix:
            print(f"feasibility: {spec.label}: looking for a plan that fits ...", file=sys.stderr, flush=True)
            advice, _ = fix_for(spec, reserve=reserve, plans=plans)
            entry["fix"] = advice
        out.append(entry)
        least = entry.get("least_headroom")
        rows.append(f"| {spec.label} | {hw} | {'yes' if report.feasible else '**no**'} | "
                    + ("-" if least is None else f"{least:.1f} ({entry['least_headroom_share']:.0%})") + " | "
                    + (f"{entry['joint']} at {entry['at_s']:.3f} s" if least is not None else "-") + " | "
                    + (report.why if least is not None else "no force limit") + f" | {advice} |")
    print(f"Plans against their drives under {report.rule} (headroom: least force [N, N m] beyond the need and its "
          "margin, and as a share of the joint's force at rest)\n")
    print("| plan | hardware | fits | least headroom | where | why | what fits |\n|---|---|---|---:|---|---|---|")
    print("\n".join(rows))
    if args.json:
        atomic_write_text(Path(args.json), json.dumps(out, indent=1))
        print(f"wrote {args.json}")
    return 0 if all(e["feasible"] for e in out) else 4
