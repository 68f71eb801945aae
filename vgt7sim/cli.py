"""Command-line interface: a thin layer over functions that are also callable from Python.

    vgt7sim info                      load the plant and print its summary
    vgt7sim mjcf [--out DIR]          regenerate mjcf/vgt7.xml and mjcf/scene.xml from Params
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from vgt7sim.errors import Vgt7Error


def _cmd_info(args: argparse.Namespace) -> int:
    from vgt7sim.kinematics import forward_kinematics
    from vgt7sim.params import Params
    from vgt7sim.plant import Plant

    params = Params.nominal()
    plant = Plant(params)
    print(plant.summary())
    pose = forward_kinematics(params.q_home, params)
    print(f"home q = {params.q_home.round(6).tolist()}")
    print(f"tip at home: closed form {pose.tip.round(9).tolist()} m, MuJoCo {plant.tip.round(9).tolist()} m")
    print(f"loop-closure violation at home: {plant.loop_violation():.3g} m")
    return 0


def _cmd_mjcf(args: argparse.Namespace) -> int:
    from vgt7sim.mjcf import MJCF_DIR, write_mjcf

    for path in write_mjcf(args.out or MJCF_DIR):
        print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="vgt7sim", description="Simulator of the VGT-7 hybrid redundant manipulator.")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="load the plant and print its summary")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("mjcf", help="regenerate the MJCF files from Params")
    p.add_argument("--out", default=None, help="directory (default: ./mjcf)")
    p.set_defaults(func=_cmd_mjcf)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vgt7sim`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except Vgt7Error as exc:
        print(f"vgt7sim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vgt7sim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
