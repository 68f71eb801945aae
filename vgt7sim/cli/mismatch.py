"""``vgt7sim mismatch``: model-mismatch sweeps and Monte Carlo studies (TOML), local or on Dask, resumable."""

from __future__ import annotations

import argparse
import sys

from vgt7sim.cli.common import hardware_help, warm_up
from vgt7sim.errors import status


def run(args: argparse.Namespace) -> int:
    from vgt7sim.errors import StudyFileError
    from vgt7sim.files import check_writable_dir
    from vgt7sim.studies.factors import FACTORS
    from vgt7sim.studies.runner import check_scheduler_address, run_study
    from vgt7sim.studies.spec import Study, load_study, parse_levels

    if args.list_factors:
        for f in FACTORS.values():
            print(f"{f.name:18s} [{f.unit}]  {f.low:g} .. {f.high:g}   {f.description}")
        return 0
    if args.study_file:
        study = load_study(args.study_file)
        if args.factor or args.levels:
            raise StudyFileError("give either a study file or --factor/--levels, not both")
        if args.path or args.task or args.hardware != "ideal":
            raise StudyFileError("a study file names its tip path in [study] path = \"FILE\" (its task in task = "
                                 "\"NAME|FILE\", its hardware in hardware = \"NAME|FILE\"); --path, --task and "
                                 "--hardware are for command-line sweeps")
    else:
        if not args.factor or args.levels is None:
            raise StudyFileError("give a study file, or --factor NAME and --levels START:STOP:COUNT "
                                 "(see --list-factors)")
        if args.task is not None and args.case is not None:
            raise StudyFileError("--task sweeps a task (it names the case whose gains it uses); give it without --case")
        study = Study(kind="sweep", case=1 if args.case is None else args.case,
                      controllers=tuple(c.strip() for c in args.controllers.split(",")),
                      forces=bool(args.forces) or args.task is not None, perturb=args.perturb, seed=args.seed,
                      factor=args.factor, levels=parse_levels(args.levels), duration=args.duration,
                      name=f"{args.factor} sweep", path=args.path, task=args.task, hardware=args.hardware,
                      model_params=args.model_params).validate()
    if args.workers < 1:
        raise StudyFileError(f"--workers must be >= 1, got {args.workers}")
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler)
    out = check_writable_dir(args.out or f"results/mismatch_{study.name.replace(' ', '_') or study.kind}")
    warm_up()
    res = run_study(study, out, workers=args.workers, scheduler=args.scheduler, progress=status,
                    retry_failed=args.retry_failed)
    print((res.out / "summary.md").read_text())
    print(f"{res.ran} trials run, {res.skipped} resumed from {res.out}; table in {res.out / 'results.csv'}")
    failed = [r for r in res.rows if r.get("status") != "ok"]
    if res.rows and len(failed) == len(res.rows):
        print(f"vgt7sim: every trial failed ({len(failed)} of {len(res.rows)}); the first: "
              f"{' '.join(str(failed[0].get('failure', '')).split())[:200]}", file=sys.stderr)
        return 1
    return 0


def register(sub) -> None:
    p = sub.add_parser("mismatch", help="model-mismatch study: a sweep or a Monte Carlo (TOML), local or on Dask")
    p.add_argument("study_file", nargs="?", default=None, help="a TOML study file (see experiments/studies/)")
    p.add_argument("--factor", default=None, help="factor of a single-factor sweep (see --list-factors)")
    p.add_argument("--levels", default=None, help="levels: START:STOP:COUNT or a,b,c (in the factor's unit)")
    p.add_argument("--case", type=int, default=None, help="case study of a command-line sweep: 1 or 2 (default 1)")
    p.add_argument("--controllers", default="cfc,scm",
                   help="comma-separated controllers to compare: cfc, scm, dob, scm-smooth, dob-hw or FILE.py:Class "
                        "(default cfc,scm)")
    p.add_argument("--forces", action="store_true", help="apply the cutting and disturbance forces")
    p.add_argument("--perturb", default="plant",
                   help="what the factor perturbs: plant (MuJoCo or the robot's hardware; the controller keeps its "
                        "nominal model or is told the study's hardware, default), model (the controller's model and "
                        "planner, or what it is told of its hardware) or both (a changed robot the controller knows)")
    p.add_argument("--seed", type=int, default=0, help="seed of the runs and of the Monte Carlo sampling (default 0)")
    p.add_argument("--retry-failed", action="store_true",
                   help="when resuming, run again the trials that failed (otherwise they are kept as failed)")
    p.add_argument("--duration", type=float, default=None, help="simulate only the first T seconds")
    p.add_argument("--path", default=None, metavar="FILE", help="a command-line sweep follows the tip path of a "
                   ".csv or .toml file instead of the case's")
    p.add_argument("--task", default=None, metavar="NAME|FILE",
                   help="sweep on a task instead of the case: 'drilling', a task file (.toml) or FILE.py:ClassName, "
                        "with its forces; its metrics join the table")
    p.add_argument("--hardware", default="ideal", metavar="NAME|FILE", help=hardware_help("the hardware of every trial"))
    p.add_argument("--model-params", default=None, metavar="FILE", help="every trial's model from a calibrated file")
    p.add_argument("--out", default=None, help="results directory (resumes a study it already holds)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--list-factors", action="store_true", help="list the factors and exit")
    p.set_defaults(func=run)
