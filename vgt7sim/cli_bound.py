"""``vgt7sim analyze --bound``: the minimum-variance bound of a task on hardware profiles
(:mod:`vgt7sim.analysis.bound`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The bound's arguments on ``analyze``'s parser."""
    p.add_argument("--bound", action="store_true",
                   help="print the minimum-variance bound of the RMS tip error (and the estimate of the largest "
                        "error) of a task under each profile, instead of the stability analysis")
    p.add_argument("--task", default=None, metavar="NAME|FILE",
                   help="the bound's task: a shipped task's name, a task file or FILE.py:ClassName (default: the case's path "
                        "with eq 16's forces)")
    p.add_argument("--points", type=int, default=11, metavar="N",
                   help="instants along the plan the bound averages over (default 11)")


def run(args: argparse.Namespace) -> int:
    """Print the bound of ``args.task`` (or the case) under ``args.hardware`` (or every shipped profile)."""
    from vgt7sim.analysis.bound import bound, bound_table, write_bounds
    from vgt7sim.files import check_writable_file
    from vgt7sim.hardware import PROFILES
    from vgt7sim.sim.spec import RunSpec

    if args.json:
        check_writable_file(args.json, suffix=".json")
    profiles = [args.hardware] if args.hardware else list(PROFILES)
    out = []
    for hw in profiles:
        print(f"bound: {hw} ...", file=sys.stderr, flush=True)
        spec = RunSpec(case=args.case, task=args.task, hardware=hw, forces=True)
        out.append(bound(spec, points=args.points))
    print(bound_table(out))
    if args.json:
        print(f"wrote {write_bounds(out, Path(args.json))}")
    return 0
