"""``vgt7sim run``: the case studies and tasks (the main job with no arguments), their table and figures."""

from __future__ import annotations

import argparse

from vgt7sim.cli.common import controller_names, hardware_help, settings_from, warm_up, warn_unstable, with_options
from vgt7sim.cli.robot import add_robot_arguments, robot_fields
from vgt7sim.errors import ParameterError, status


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from vgt7sim.files import check_writable_dir
    from vgt7sim.studies.case_runs import MAIN_CONTROLLERS, MAIN_TASKS, default_runs, run_all

    if args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {args.workers}")
    from vgt7sim.sim import rollout

    rollout.compile_in_background()  # the longest compile, beside the checks (their own compiles) and the planning
    if args.reserve is not None:
        from vgt7sim.planning.feasibility import check_reserve

        check_reserve(args.reserve)  # before anything is planned
    if args.task is not None and (args.case is not None or args.path is not None):
        raise ParameterError("--task runs a task (it names the case whose gains it uses); give it without "
                             "--case and --path")
    cases = [] if args.task is not None else [args.case] if args.case is not None else [1, 2]
    main_job = args.task is None and args.case is None and args.path is None
    tasks = [args.task] if args.task is not None else list(MAIN_TASKS) if main_job else []
    controllers = [args.controller] if args.controller is not None else list(MAIN_CONTROLLERS)
    extra: dict = {"hardware": args.hardware}
    extra.update(robot_fields(args))
    if args.path is not None:
        extra["path"] = args.path
    if args.redundancy != "joint-limits":
        if args.task is not None:
            raise ParameterError("--redundancy forces plans the tip alone; a task holds the tool axis, which leaves "
                                 "one self-motion to eq 12 (leave --redundancy out with --task)")
        extra["redundancy"] = args.redundancy
    specs = default_runs(cases, controllers, forces=args.forces, seed=args.seed, body_set=args.body_set,
                         settings=settings_from(args), duration=args.duration, tasks=tasks,
                         force_plans=main_job and args.duration is None,
                         hardware_runs=main_job and args.hardware == "ideal" and args.controller is None
                         and not args.plant, **extra)
    specs = with_options(specs, args)
    for spec in specs:  # every run checked before the first one starts, and the output place too
        spec.validate()
    if not args.out.strip():
        raise ParameterError("--out '' is empty; give the directory the results go to (default: results)")
    out = check_writable_dir(Path(args.out))
    warm_up(background=True)  # run_all waits for the period's kernel before its runs
    on_run = None
    if args.render:
        from vgt7sim.output.render import render_run

        def on_run(_summary, d):
            path = render_run(d, progress=status)
            status(f"    rendered {path}")
    results = run_all(specs, out, figures=not args.no_figures, progress=status, on_run=on_run, workers=args.workers,
                      strict=args.strict, reserve=args.reserve, beforehand=lambda: warn_unstable(specs))
    print((out / "results.md").read_text())
    what = "summary.json, results.md, " + ("figures, " if not args.no_figures else "")
    print(f"results in {out}/ ({len(results)} run{'s' if len(results) != 1 else ''}): {what}one directory per run")
    return 0


def register(sub) -> None:
    """The ``run`` subcommand's arguments."""
    p = sub.add_parser("run", help="run the case studies (with no arguments: both cases, every shipped controller; "
                                   "Case 2 with and without forces; the drilling task; and CFC and dob-hw on the "
                                   "industrial hardware, on Case 2 with forces and on drilling)")
    p.add_argument("--case", type=int, choices=[1, 2], default=None, help="case study (default: both)")
    p.add_argument("--controller", default=None, metavar="NAME",
                   help=f"{', '.join(controller_names())}, or your own class as path/to/file.py:ClassName or "
                        "package.module:ClassName (default: cfc, scm, scm-smooth, dob and dob-hw)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--forces", dest="forces", action="store_true", default=None,
                   help="apply the cutting and disturbance forces (default: Case 1 without, Case 2 both ways)")
    g.add_argument("--no-forces", dest="forces", action="store_false", help="no external forces in any case")
    p.add_argument("--seed", type=int, default=0, help="seed of the disturbance and the GA (default 0)")
    p.add_argument("--out", default="results", help="output directory (default: results)")
    p.add_argument("--body-set", default="lumped", choices=["lumped", "full"], help="controller's model")
    p.add_argument("--timestep", type=float, default=None, help="plant time step [s] (solref follows at 2 dt)")
    p.add_argument("--duration", type=float, default=None, help="simulate only the first T seconds")
    p.add_argument("--render", action="store_true", help="also render a video of each run")
    p.add_argument("--workers", type=int, default=2, help="runs at a time, each in its own process (default 2; 1: "
                   "one after the other, with progress inside each run); the results do not depend on it")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--hardware", default="ideal", metavar="NAME|FILE",
                   help=hardware_help() + " (a combination that the linear analysis calls unstable gets a warning "
                   "first)")
    p.add_argument("--option", action="append", default=None, metavar="NAME=VALUE",
                   help="set a controller option, e.g. --option bandwidth_hz=50 (repeatable; on every controller that "
                        "declares it; the value as in TOML: 8, 2.5, true, \"text\")")
    p.add_argument("--ga-latency", type=int, default=None, metavar="L",
                   help="SCM: apply the gains the GA chose at period k from period k + L, as with the GA on its own "
                        "core beside the loop (default 0)")
    p.add_argument("--path", default=None, metavar="FILE",
                   help="follow the tip path of a .csv (t, x, y, z) or .toml (waypoints) file instead of the case's; "
                        "the case gives the gains and forces")
    p.add_argument("--task", default=None, metavar="NAME|FILE",
                   help="run a task instead of the cases: 'drilling', a task file (.toml; see "
                        "vgt7sim/tasks/data/drilling.toml) or your own class as FILE.py:ClassName, with its forces "
                        "unless --no-forces")
    p.add_argument("--redundancy", default="joint-limits", choices=["joint-limits", "forces"],
                   help="what the plan spends the self-motion on: the joint limits (eq 12, default) or the actuator "
                        "forces over the whole path")
    p.add_argument("--ga-horizon", type=int, default=None, metavar="H",
                   help="SCM: the GA's prediction horizon in control periods (default 16)")
    p.add_argument("--strict", action="store_true",
                   help="refuse a plan that asks more of its drives than the hardware gives (naming a slower feed or "
                        "the force-optimal plan that fits), instead of warning of it")
    p.add_argument("--reserve", type=float, default=None, metavar="SHARE",
                   help="the share of each force limit a plan must leave the controller (default 0.1), beside 3 sigma "
                        "of the task's random force")
    add_robot_arguments(p)
    p.set_defaults(func=run)
