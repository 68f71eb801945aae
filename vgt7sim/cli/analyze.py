"""``vgt7sim analyze``: the linear stability of the sampled loop of controllers on hardware profiles (exit 3 if
one is unstable); with ``--bound``, the minimum-variance bound (:mod:`vgt7sim.cli.bound`); with ``--feasibility``,
whether a plan fits its drives (:mod:`vgt7sim.cli.feasibility`)."""

from __future__ import annotations

import argparse

from vgt7sim.cli.bound import add_bound_arguments, run_bound
from vgt7sim.cli.common import profile_names, with_options
from vgt7sim.cli.feasibility import add_feasibility_arguments, run_feasibility


def run(args: argparse.Namespace) -> int:
    if args.bound and args.feasibility:
        from vgt7sim.errors import ParameterError

        raise ParameterError("analyze takes --bound or --feasibility, not both")
    if args.bound:
        return run_bound(args)
    if args.feasibility:
        return run_feasibility(args)
    from vgt7sim.analysis.report import analyze_all, markdown, write_json
    from vgt7sim.files import check_writable_file

    if args.json:  # checked before any analysis
        check_writable_file(args.json, suffix=".json")
    reports = analyze_all(args.controller, args.hardware, args.case, lambda specs: with_options(specs, args))
    print(markdown(reports, args.case))
    if args.json:
        print(f"wrote {write_json(reports, args.json)}")
    return 0 if all(r.stable is not False for r in reports) else 3


def register(sub) -> None:
    p = sub.add_parser("analyze", help="linear stability of the sampled loop of controllers on hardware profiles "
                                       "(exit 3 if one is unstable)")
    p.add_argument("--controller", default=None, metavar="NAME",
                   help="a controller (default: every shipped one); a user's class without linear_variants() has "
                        "no linear model")
    p.add_argument("--hardware", default=None, metavar="NAME|FILE",
                   help=f"a hardware profile ({', '.join(profile_names())}) or a .toml file (default: every shipped "
                        "profile)")
    p.add_argument("--case", type=int, choices=[1, 2], default=2, help="whose gains (default 2)")
    p.add_argument("--option", action="append", default=None, metavar="NAME=VALUE",
                   help="set a controller option (as for run)")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the analysis as JSON")
    add_bound_arguments(p)
    add_feasibility_arguments(p)
    p.set_defaults(func=run, ga_latency=None, ga_horizon=None)
