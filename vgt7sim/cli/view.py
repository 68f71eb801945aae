"""``vgt7sim view``: a recorded run replayed in MuJoCo's interactive viewer (needs a display)."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> int:
    from vgt7sim import gl

    gl.prefer_window()  # a window, where vgt7sim's own default is offscreen EGL (before MuJoCo is imported)
    from vgt7sim.output.viewer import view

    view(args.run_dir, speed=args.speed, loop=args.loop)
    return 0


def register(sub) -> None:
    p = sub.add_parser("view", help="replay a recorded run in MuJoCo's interactive viewer (needs a display)")
    p.add_argument("run_dir", help="a run directory written by `vgt7sim run`")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed (default 1: real time; up/down keys)")
    p.add_argument("--loop", action="store_true", help="start again at the end")
    p.set_defaults(func=run)
