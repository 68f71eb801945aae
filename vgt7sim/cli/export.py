"""``vgt7sim export``: a recorded run's series and 3D scene on one timeline (rerun)."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> int:
    from vgt7sim.output.rerun_export import export_rerun

    print(f"wrote {export_rerun(args.run_dir, args.rerun)} (open it with: rerun {args.rerun})")
    return 0


def register(sub) -> None:
    p = sub.add_parser("export", help="export a recorded run: its series and 3D scene on one timeline (rerun)")
    p.add_argument("run_dir", help="a run directory written by `vgt7sim run`")
    p.add_argument("--rerun", required=True, metavar="FILE.rrd", help="the rerun recording to write")
    p.set_defaults(func=run)
