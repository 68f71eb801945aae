"""Command-line interface: a thin layer over functions that are also callable from Python.

    vgt7sim info                      load the plant and print its summary
    vgt7sim mjcf [--out DIR]          regenerate mjcf/vgt7.xml and mjcf/scene.xml from Params
    vgt7sim crosscheck [--states N] [--seed S] [--json FILE]
                                      dynamics model vs MuJoCo's inverse dynamics
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from vgt7sim.errors import ParameterError, Vgt7Error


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


def _cmd_crosscheck(args: argparse.Namespace) -> int:
    from vgt7sim.crosscheck import crosscheck
    from vgt7sim.results import atomic_write_json

    if args.states < 1:
        raise ParameterError(f"--states must be >= 1, got {args.states}")
    report = crosscheck(states=args.states, seed=args.seed)
    print(report.table())
    if args.json:
        atomic_write_json(args.json, report.summary())
        print(f"wrote {args.json}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="vgt7sim", description="Simulator of the VGT-7 hybrid redundant manipulator.")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="load the plant and print its summary")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("mjcf", help="regenerate the MJCF files from Params")
    p.add_argument("--out", default=None, help="directory (default: ./mjcf)")
    p.set_defaults(func=_cmd_mjcf)
    p = sub.add_parser("crosscheck", help="compare the virtual-work dynamics model with MuJoCo's inverse dynamics")
    p.add_argument("--states", type=int, default=200, help="number of random states (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states (default 0)")
    p.add_argument("--json", default=None, help="also write the summary to this JSON file")
    p.set_defaults(func=_cmd_crosscheck)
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
