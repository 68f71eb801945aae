"""Command-line interface: a thin layer over functions that are also callable from Python.

    vgt7sim info                      load the plant and print its summary
    vgt7sim mjcf [--out DIR]          regenerate mjcf/vgt7.xml and mjcf/scene.xml from Params
    vgt7sim crosscheck [--engine mujoco|pinocchio] [--states N] [--seed S] [--json FILE]
                                      dynamics model vs MuJoCo's inverse dynamics (or Pinocchio's)
    vgt7sim run [--case 1|2] [--controller NAME|FILE.py:Class] [--task NAME|FILE] [--hardware NAME|FILE]
                [--forces|--no-forces] [--seed N] [--out DIR] [--render]
                                      the case studies and tasks (default: the main job), table and figures
    vgt7sim analyze [--controller C] [--hardware H] [--case 1|2] [--json FILE] [--bound [--task T]]
                                      linear stability of the sampled loop (exit 3 if one is unstable)
    vgt7sim render RUN_DIR [--camera NAME] [--fps 30] [--size 640x480] [--speed X] [--out FILE.mp4] [--still T]
                                      offscreen video (or still) of a recorded run
    vgt7sim calibrate ... (vgt7sim.cli_calibrate) · view RUN_DIR · export RUN_DIR --rerun FILE (vgt7sim.cli_replay)
    vgt7sim mismatch [STUDY.toml] [--factor F --levels=A:B:N] [--case] [--controllers] [--hardware]
                     [--perturb plant|model|both] [--workers N] [--scheduler ADDR] [--out DIR]
                                      model-mismatch sweeps and Monte Carlo (resumable)
"""

# Each subcommand imports what it needs inside its function, on purpose (not to hide a cycle): `vgt7sim --help` or
# `vgt7sim mismatch --list-factors` should not pay for MuJoCo, matplotlib, scipy and Dask (the import test counts them).

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence

from vgt7sim import cli_bound, cli_calibrate, cli_crosscheck, cli_replay, gl
from vgt7sim.errors import Interrupts, ParameterError, Terminated, Vgt7Error, Vgt7Warning, status, stopped_by


def _cmd_info(args: argparse.Namespace) -> int:
    from vgt7sim.model.kinematics import forward_kinematics
    from vgt7sim.params import Params
    from vgt7sim.sim.plant import Plant

    params = Params.nominal()
    plant = Plant(params)
    print(plant.summary())
    pose = forward_kinematics(params.q_home, params)
    print(f"home q = {params.q_home.round(6).tolist()}")
    print(f"tip at home: closed form {pose.tip.round(9).tolist()} m, MuJoCo {plant.tip.round(9).tolist()} m")
    print(f"loop-closure violation at home: {plant.loop_violation():.3g} m")
    return 0


def _cmd_mjcf(args: argparse.Namespace) -> int:
    from vgt7sim.files import check_writable_dir
    from vgt7sim.sim.mjcf import MJCF_DIR, write_mjcf

    for path in write_mjcf(check_writable_dir(args.out or MJCF_DIR)):
        print(f"wrote {path}")
    return 0


def _warm_up() -> None:
    """Compile (first run) or load the numba kernels before any work, saying so when it is a compile."""
    from vgt7sim.kernels import warm_up

    seconds = warm_up(notify=status)
    if seconds > 1.0:
        status(f"kernels ready in {seconds:.0f} s")


def _settings_from(args: argparse.Namespace):
    from vgt7sim.sim.settings import PlantSettings

    s = PlantSettings()
    if getattr(args, "timestep", None) is not None:
        s = s.replace(timestep=args.timestep, eq_timeconst=2 * args.timestep)
    return s


#: The command line's flags that set a controller option: flag (its argparse name) -> option. A flag, like each
#: ``--option NAME=VALUE``, applies to every run whose controller declares the option; it is an error when none does.
OPTION_FLAGS = {"ga_latency": "latency", "ga_horizon": "horizon"}


def _option_value(text: str) -> tuple[str, object]:
    """``NAME=VALUE`` of ``--option``, the value read as a TOML value (``8``, ``2.5``, ``true``, ``"text"``; a bare
    word is a string)."""
    from vgt7sim.files import toml_value

    name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or not name.isidentifier():
        raise ParameterError(f"--option {text!r} must look like NAME=VALUE (e.g. --option bandwidth_hz=50)")
    return name, toml_value(raw)


def _with_options(specs: list, args: argparse.Namespace) -> list:
    """The runs with the controller options the command line gives (:data:`OPTION_FLAGS`, ``--option``) set on the
    controllers that declare them."""
    from vgt7sim.sim.spec import with_options

    given = [(f"--{flag.replace('_', '-')}", option, getattr(args, flag)) for flag, option in OPTION_FLAGS.items()
             if getattr(args, flag, None) is not None]
    given += [(f"--option {text}", *_option_value(text)) for text in getattr(args, "option", None) or ()]
    return with_options(specs, given)


def _cmd_run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from vgt7sim.files import check_writable_dir
    from vgt7sim.studies.case_runs import MAIN_CONTROLLERS, MAIN_TASKS, default_runs, run_all

    if args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {args.workers}")
    if args.task is not None and (args.case is not None or args.path is not None):
        raise ParameterError("--task runs a task (it names the case whose gains it uses); give it without "
                             "--case and --path")
    cases = [] if args.task is not None else [args.case] if args.case is not None else [1, 2]
    main_job = args.task is None and args.case is None and args.path is None
    tasks = [args.task] if args.task is not None else list(MAIN_TASKS) if main_job else []
    controllers = [args.controller] if args.controller is not None else list(MAIN_CONTROLLERS)
    extra: dict = {"hardware": args.hardware}
    extra.update(cli_calibrate.robot_fields(args))
    if args.path is not None:
        extra["path"] = args.path
    if args.redundancy != "joint-limits":
        if args.task is not None:
            raise ParameterError("--redundancy forces plans the tip alone; a task holds the tool axis, which leaves "
                                 "one self-motion to eq 12 (leave --redundancy out with --task)")
        extra["redundancy"] = args.redundancy
    specs = default_runs(cases, controllers, forces=args.forces, seed=args.seed, body_set=args.body_set,
                         settings=_settings_from(args), duration=args.duration, tasks=tasks,
                         force_plans=main_job and args.duration is None,
                         hardware_runs=main_job and args.hardware == "ideal" and args.controller is None
                         and not args.plant, **extra)
    specs = _with_options(specs, args)
    for spec in specs:  # every run checked before the first one starts, and the output place too
        spec.validate()
    if not args.out.strip():
        raise ParameterError("--out '' is empty; give the directory the results go to (default: results)")
    out = check_writable_dir(Path(args.out))
    _warn_unstable(specs)
    _warm_up()
    on_run = None
    if args.render:
        from vgt7sim.output.render import render_run

        def on_run(_summary, d):
            path = render_run(d, progress=status)
            status(f"    rendered {path}")
    results = run_all(specs, out, figures=not args.no_figures, progress=status, on_run=on_run, workers=args.workers)
    print((out / "results.md").read_text())
    what = "summary.json, results.md, " + ("figures, " if not args.no_figures else "")
    print(f"results in {out}/ ({len(results)} run{'s' if len(results) != 1 else ''}): {what}one directory per run")
    return 0


def _warn_unstable(specs: list) -> None:
    """One line before the runs for each controller and hardware that the linear analysis calls unstable."""
    from vgt7sim.analysis.report import unstable_warnings

    for line in unstable_warnings(specs):
        print(line, file=sys.stderr, flush=True)


def _cmd_analyze(args: argparse.Namespace) -> int:
    if args.bound:
        return cli_bound.run(args)
    from vgt7sim.analysis.report import analyze_all, markdown, write_json
    from vgt7sim.files import check_writable_file

    if args.json:  # checked before any analysis
        check_writable_file(args.json, suffix=".json")
    reports = analyze_all(args.controller, args.hardware, args.case, lambda specs: _with_options(specs, args))
    print(markdown(reports, args.case))
    if args.json:
        print(f"wrote {write_json(reports, args.json)}")
    return 0 if all(r.stable is not False for r in reports) else 3


def _cmd_render(args: argparse.Namespace) -> int:
    from vgt7sim.output.render import RenderSettings, parse_size, render_run

    width, height = parse_size(args.size)
    settings = RenderSettings(camera=args.camera, fps=args.fps, width=width, height=height, speed=args.speed,
                              magnify=args.magnify)
    path = render_run(args.run_dir, out=args.out, still=args.still, settings=settings, progress=status)
    print(f"wrote {path}")
    return 0


def _cmd_mismatch(args: argparse.Namespace) -> int:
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
    _warm_up()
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


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (the usage is one ``--help`` away), like every other error of the CLI."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def _add_run_parser(sub) -> None:
    """The ``run`` subcommand's arguments."""
    p = sub.add_parser("run", help="run the case studies (with no arguments: both cases, every shipped controller; "
                                   "Case 2 with and without forces; the drilling task; and CFC and dob-hw on the "
                                   "industrial hardware, on Case 2 with forces and on drilling)")
    p.add_argument("--case", type=int, choices=[1, 2], default=None, help="case study (default: both)")
    p.add_argument("--controller", default=None, metavar="NAME",
                   help="cfc, scm, scm-smooth, dob, dob-hw, or your own class as path/to/file.py:ClassName or "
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
                   help="the hardware between plant and controller: ideal (default), delay (one control period of "
                        "computation delay), industrial, budget, or a .toml hardware file (a combination that the "
                        "linear analysis calls unstable gets a warning first)")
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
    cli_calibrate.add_robot_arguments(p)
    p.set_defaults(func=_cmd_run)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="vgt7sim", description="Simulator of the VGT-7 hybrid redundant manipulator.")
    ap.add_argument("--debug", action="store_true",
                    help="show the traceback of an error instead of one line (or set VGT7SIM_DEBUG=1)")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("analyze", help="linear stability of the sampled loop of controllers on hardware profiles "
                                       "(exit 3 if one is unstable)")
    p.add_argument("--controller", default=None, metavar="NAME",
                   help="a controller (default: every shipped one); a user's class without linear_variants() has "
                        "no linear model")
    p.add_argument("--hardware", default=None, metavar="NAME|FILE",
                   help="a hardware profile or .toml file (default: every shipped profile)")
    p.add_argument("--case", type=int, choices=[1, 2], default=2, help="whose gains (default 2)")
    p.add_argument("--option", action="append", default=None, metavar="NAME=VALUE",
                   help="set a controller option (as for run)")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the analysis as JSON")
    cli_bound.add_arguments(p)
    p.set_defaults(func=_cmd_analyze, ga_latency=None, ga_horizon=None)
    sub.add_parser("info", help="load the plant and print its summary").set_defaults(func=_cmd_info)
    p = sub.add_parser("mjcf", help="regenerate the MJCF files from Params")
    p.add_argument("--out", default=None, help="directory (default: ./mjcf)")
    p.set_defaults(func=_cmd_mjcf)
    cli_crosscheck.add_parser(sub)
    _add_run_parser(sub)
    cli_calibrate.add_parser(sub)
    cli_replay.add_parsers(sub)
    p = sub.add_parser("render", help="render a recorded run to MP4 (or a PNG still), headless")
    p.add_argument("run_dir", help="a run directory written by `vgt7sim run`")
    p.add_argument("--camera", default="front", help="camera preset: front, side, top, follow (default front)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second of the video (default 30)")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT (default 640x480)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed (default 1: real time)")
    p.add_argument("--magnify", type=float, default=1.0, help="draw the trace with the error magnified")
    p.add_argument("--out", default=None,
                   help="output file: .mp4 for a video, .png for a still (default: RUN_DIR/video_CAMERA.mp4, "
                        "RUN_DIR/still_CAMERA_Ts.png)")
    p.add_argument("--still", type=float, default=None, metavar="T", help="write a PNG at time T [s] instead")
    p.set_defaults(func=_cmd_render)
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
    p.add_argument("--hardware", default="ideal", metavar="NAME|FILE", help="the hardware of every trial: ideal "
                   "(default), delay, industrial, budget, or a .toml hardware file")
    p.add_argument("--model-params", default=None, metavar="FILE", help="every trial's model from a calibrated file")
    p.add_argument("--out", default=None, help="results directory (resumes a study it already holds)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--list-factors", action="store_true", help="list the factors and exit")
    p.set_defaults(func=_cmd_mismatch)
    return ap


def debug_requested(flag: bool = False) -> bool:
    """``--debug``, or ``VGT7SIM_DEBUG`` set to 1, true, yes or on (0, false, no, off and empty leave it off)."""
    value = os.environ.get("VGT7SIM_DEBUG", "").strip().lower()
    if value not in ("", "0", "false", "no", "off", "1", "true", "yes", "on"):
        print(f"vgt7sim: note: VGT7SIM_DEBUG={value!r} is not one of 1, true, yes, on, 0, false, no, off; taken as off",
              file=sys.stderr)
    return flag or value in ("1", "true", "yes", "on")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A vgt7sim warning as one line on stderr (``vgt7sim: warning: ...``); others as Python shows them."""
    if issubclass(category, Vgt7Warning):
        print(f"vgt7sim: warning: {message}", file=sys.stderr if file is None else file)
    else:
        _PYTHON_SHOW(message, category, filename, lineno, file, line)


_PYTHON_SHOW = warnings.showwarning


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vgt7sim`` console script.

    Every expected failure (a vgt7sim error: bad input, an unreachable path, a diverging simulation, a damaged
    input file, a user's controller or task that raised; an OS error on a path the user gave) ends in one line on
    stderr and exit code 2. Ctrl-C ends it with one line and exit code 130, SIGTERM with exit code 143, the worker
    processes gone and nothing half-written. ``--debug`` (or ``VGT7SIM_DEBUG=1``) shows the traceback instead; an
    unexpected error always shows its own.
    """
    args = build_parser().parse_args(argv)
    debug = debug_requested(args.debug)
    warnings.showwarning = _show_warning
    bad_gl = gl.check()
    if bad_gl:  # MuJoCo itself would refuse it with a traceback at its first import
        print(f"vgt7sim: error: {bad_gl}", file=sys.stderr)
        return 2
    import signal
    import threading

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, Terminated.raise_it) if main_thread else None
    previous_int = signal.signal(signal.SIGINT, Interrupts.handler) if main_thread else None
    Interrupts.clear()
    try:
        code = int(args.func(args) or 0)
        return Interrupts.check() or code  # a Ctrl-C swallowed on the way (in a compiled library's callback) counts
    except (Vgt7Error, OSError) as exc:
        if debug:
            raise
        print(f"vgt7sim: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except BaseException as exc:
        how = stopped_by(exc)
        if how is None or debug:
            raise
        print(f"vgt7sim: {how}", file=sys.stderr)
        return 130 if how == "interrupted" else 143
    finally:
        Interrupts.clear()
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and not isinstance(exc, Vgt7Error):
        where = f": {exc.filename}" if exc.filename else ""
        return f"{exc.strerror or type(exc).__name__}{where}"
    return " ".join(str(exc).split())


if __name__ == "__main__":
    sys.exit(main())
