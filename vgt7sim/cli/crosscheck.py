"""``vgt7sim crosscheck``: the dynamics model against MuJoCo's inverse dynamics (:mod:`vgt7sim.validation.crosscheck`)
or, with ``--engine pinocchio``, Pinocchio as a second engine against MuJoCo and the model
(:mod:`vgt7sim.validation.pinocchio_check`)."""

from __future__ import annotations

import argparse

from vgt7sim.errors import ParameterError, status

ENGINES = ("mujoco", "pinocchio")


def run(args: argparse.Namespace) -> int:
    from vgt7sim.errors import check_seed
    from vgt7sim.files import atomic_write_json, check_writable_file

    if args.engine == "pinocchio":
        from vgt7sim.validation.pinocchio_check import MAX_STATES
        from vgt7sim.validation.pinocchio_check import pinocchio_crosscheck as check
    else:
        from vgt7sim.validation.crosscheck import MAX_STATES
        from vgt7sim.validation.crosscheck import crosscheck as check
    states = args.states if args.states is not None else (20 if args.engine == "pinocchio" else 200)
    if not 1 <= states <= MAX_STATES:
        raise ParameterError(f"--states must be in [1, {MAX_STATES}] with --engine {args.engine}, got {states}")
    check_seed(args.seed, "--seed")
    if args.json:
        check_writable_file(args.json, suffix=".json")
    report = check(states=states, seed=args.seed, progress=status)
    print(report.table())
    if args.json:
        atomic_write_json(args.json, report.summary())
        print(f"wrote {args.json}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("crosscheck", help="compare the virtual-work dynamics model with MuJoCo's inverse dynamics "
                                          "(--engine pinocchio: Pinocchio against MuJoCo and the model)")
    p.add_argument("--engine", choices=ENGINES, default="mujoco",
                   help="mujoco: the model's terms against mj_inverse; pinocchio: the second engine's forward and "
                        "inverse dynamics (needs the pin extra)")
    p.add_argument("--states", type=int, default=None, help="number of random states (default 200; 20 with pinocchio)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states (default 0)")
    p.add_argument("--json", default=None, help="also write the summary to this JSON file")
    p.set_defaults(func=run)
