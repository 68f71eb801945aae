"""``vgt7sim mjcf``: regenerate ``mjcf/vgt7.xml`` and ``mjcf/scene.xml`` from ``Params``."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> int:
    from vgt7sim.files import check_writable_dir
    from vgt7sim.sim.mjcf import MJCF_DIR, write_mjcf

    for path in write_mjcf(check_writable_dir(args.out or MJCF_DIR)):
        print(f"wrote {path}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("mjcf", help="regenerate the MJCF files from Params")
    p.add_argument("--out", default=None, help="directory (default: ./mjcf)")
    p.set_defaults(func=run)
