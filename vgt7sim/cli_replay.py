"""The ``view`` and ``export`` subcommands: a recorded run looked at in MuJoCo's viewer or exported to rerun (a thin
layer over :mod:`vgt7sim.output.viewer` and :mod:`vgt7sim.output.rerun_export`, kept apart from :mod:`vgt7sim.cli`
for its size). Each function imports what it needs inside it, as :mod:`vgt7sim.cli` does.
"""

from __future__ import annotations

import argparse


def cmd_view(args: argparse.Namespace) -> int:
    from vgt7sim import gl

    gl.prefer_window()  # a window, where vgt7sim's own default is offscreen EGL (before MuJoCo is imported)
    from vgt7sim.output.viewer import view

    view(args.run_dir, speed=args.speed, loop=args.loop)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from vgt7sim.output.rerun_export import export_rerun

    print(f"wrote {export_rerun(args.run_dir, args.rerun)} (open it with: rerun {args.rerun})")
    return 0


def add_parsers(sub) -> None:
    p = sub.add_parser("view", help="replay a recorded run in MuJoCo's interactive viewer (needs a display)")
    p.add_argument("run_dir", help="a run directory written by `vgt7sim run`")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed (default 1: real time; up/down keys)")
    p.add_argument("--loop", action="store_true", help="start again at the end")
    p.set_defaults(func=cmd_view)
    p = sub.add_parser("export", help="export a recorded run: its series and 3D scene on one timeline (rerun)")
    p.add_argument("run_dir", help="a run directory written by `vgt7sim run`")
    p.add_argument("--rerun", required=True, metavar="FILE.rrd", help="the rerun recording to write")
    p.set_defaults(func=cmd_export)
