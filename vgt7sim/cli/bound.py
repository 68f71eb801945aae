"""``vgt7sim analyze --bound``: the minimum-variance bound of a task on hardware profiles
(:mod:`vgt7sim.analysis.bound`)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from vgt7sim.files import atomic_write_json


def add_bound_arguments(p: argparse.ArgumentParser) -> None:
    """The bound's arguments on ``analyze``'s parser."""
    p.add_argument("--bound", action="store_true",
                   help="print the minimum-variance bound of the RMS tip error (and the estimate of the largest "
                        "error) of a task under each profile, instead of the stability analysis")
    p.add_argument("--task", default=None, metavar="NAME|FILE",
                   help="the bound's task: a shipped task's name, a task file or FILE.py:ClassName (default: the case's path "
                        "with eq 16's forces)")
    p.add_argument("--points", type=int, default=11, metavar="N",
                   help="instants along the plan the bound averages over (default 11, at most 101: each costs about 2 s)")


def run_bound(args: argparse.Namespace) -> int:
    """Print the bound of ``args.task`` (or the case) under ``args.hardware`` (or every shipped profile)."""
    from vgt7sim.analysis.bound import bound
    from vgt7sim.analysis.bound_inputs import MAX_POINTS
    from vgt7sim.errors import ParameterError
    from vgt7sim.files import check_writable_file
    from vgt7sim.hardware import PROFILES
    from vgt7sim.sim.spec import RunSpec

    given = [f"--{k}" for k in ("controller", "option") if getattr(args, k, None)]
    if given:
        raise ParameterError(f"analyze --bound takes no {given[0]}: the bound is the least RMS error of any controller "
                             "(run vgt7sim analyze without --bound for a controller's margins)")
    if args.json:
        check_writable_file(args.json, suffix=".json")
    if not 2 <= args.points <= MAX_POINTS:
        raise ParameterError(f"--points must be in [2, {MAX_POINTS}] (each costs about 2 s on 2 cores), got {args.points}")
    profiles = [args.hardware] if args.hardware else list(PROFILES)
    out = []
    for hw in profiles:
        print(f"bound: {hw} ...", file=sys.stderr, flush=True)
        spec = RunSpec(case=args.case, task=args.task, hardware=hw, forces=True)
        out.append(bound(spec, points=args.points,
                         progress=lambda m, hw=hw: print(f"bound: {hw}: {m}", file=sys.stderr, flush=True)))
    print(bound_table(out))
    if args.json:
        print(f"wrote {write_bounds(out, Path(args.json))}")
    return 0


def bound_table(bounds: list) -> str:
    """The bounds as people read them: one row per profile, then what they rest on."""
    out = ["Minimum-variance bound of the RMS tip error (any causal controller; the force held to the budget), its "
           "parts as the hardware's elements are added, and the estimate of the largest error from the task's step",
           "", "| task | hardware | bound RMS [um] | sampling | + lag | + delay | + sensor | exact plant [um] | "
           "across the step [um] | force budget, legs [N] | step [N] | largest error, law unknown / known [um] |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for b in bounds:
        p = b.parts_um
        lat = "-" if b.lateral_rms_um is None else f"{b.lateral_rms_um:.2f}"
        budget = max(b.force_budget_N[:6])
        out.append(f"| {b.task} | {b.hardware} | **{b.rms_um:.2f}** | {p['sampling']:.2f} | {p['lag']:.2f} | "
                   f"{p['delay']:.2f} | {p['sensor']:.2f} | {b.exact_um:.2f} | {lat} | "
                   f"{'none' if not math.isfinite(budget) else f'{budget:.0f}'} | {b.step_N:.1f} | "
                   f"{b.max_estimate_um:.1f} / {b.max_estimate_known_um:.1f} |")
    if bounds:
        b = bounds[0]
        out += ["", f"The step: {b.step_name or 'none declared'}, through the blind time (1 + D) T, on the tip's "
                f"apparent mass along it. The bound rests on:", *(f"- {a}" for a in b.assumptions)]
    return "\n".join(out)


def write_bounds(bounds: list, path) -> Path:
    """The bounds as JSON (atomically)."""
    return atomic_write_json(path, [b.as_dict() for b in bounds])
