"""The ``calibrate`` subcommand, and ``--plant`` (a robot as built) for ``run`` and ``calibrate``: a thin layer over
:mod:`vgt7sim.calibration`, kept apart from :mod:`vgt7sim.cli` for its size.

Each function imports what it needs inside it, as :mod:`vgt7sim.cli` does (``vgt7sim --help`` pays for nothing).
"""

from __future__ import annotations

import argparse

from vgt7sim.errors import ParameterError, check_seed, status


def plant_from(items, hardware):
    """The robot as built from ``--plant`` items (``NAME=LEVEL`` mismatch factor levels [mm, mrad], or a calibrated
    parameter file whose [plant] table holds them): ``(plant_params, hardware, levels)``."""
    from vgt7sim.calibration import load_plant_levels
    from vgt7sim.files import toml_value
    from vgt7sim.hardware import load_hardware
    from vgt7sim.params import Params
    from vgt7sim.studies.factors import factor, perturb, perturb_hardware

    levels: dict[str, float] = {}
    for item in items or ():
        if "=" not in item:
            levels.update(load_plant_levels(item))
            continue
        name, _, text = item.partition("=")
        value = toml_value(text)
        f = factor(name.strip())
        if isinstance(value, bool) or not isinstance(value, int | float) or not f.low <= value <= f.high:
            raise ParameterError(f"--plant {item}: the level of {f.name} must be a number in [{f.low:g}, {f.high:g}] "
                                 f"{f.unit}, got {text!r}")
        levels[f.name] = float(value)
    for name in levels:
        factor(name)  # a file's unknown factor is named too
    base = load_hardware(hardware)
    hw = perturb_hardware(base, levels)
    if hw is not base:
        hw = hw.renamed(f"{base.name}-asbuilt")
    return perturb(Params.nominal(), levels), hw, levels


def robot_fields(args: argparse.Namespace) -> dict:
    """The RunSpec fields of ``run``'s ``--model-params`` and ``--plant``: a parameter file's ``[drive]`` (``vgt7sim
    identify``) is what the controller is told of the drives, in the profile of ``--hardware``."""
    fields: dict = {}
    if args.model_params is not None:
        from vgt7sim.calibration import load_model_drive, load_model_params
        from vgt7sim.hardware import Drive, load_hardware

        fields["model_params"] = load_model_params(args.model_params)
        drive = load_model_drive(args.model_params)
        if drive is not None:
            told = load_hardware(args.hardware)
            fields["controller_hardware"] = told.with_part(told.find(Drive), drive)
    if args.plant:
        fields["plant_params"], fields["hardware"], _ = plant_from(args.plant, args.hardware)
        if "controller_hardware" not in fields:  # the controller is told the profile, not the robot as built
            from vgt7sim.hardware import load_hardware

            fields["controller_hardware"] = load_hardware(args.hardware)
    return fields


def add_robot_arguments(p: argparse.ArgumentParser) -> None:
    """``run``'s ``--model-params`` and ``--plant``."""
    p.add_argument("--model-params", default=None, metavar="FILE",
                   help="the controller's model and planner from a calibrated parameter file (vgt7sim calibrate): "
                        "its geometry and the encoder offsets it corrects by (default: the nominal model)")
    p.add_argument("--plant", action="append", default=None, metavar="NAME=LEVEL|FILE",
                   help="the robot as built: a mismatch factor level (b1=0.8, leg3_offset=-0.4 [mm, mrad]; "
                        "repeatable), or a calibrated parameter file's [plant] (the robot it calibrated)")


def cmd_calibrate(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from vgt7sim.calibration import calibrate, random_robot, write_calibration
    from vgt7sim.files import atomic_write_json, check_writable_file
    from vgt7sim.sim.tracker import Tracker

    out = check_writable_file(args.out, suffix=".toml")
    check_writable_file(out.with_suffix(".json"), suffix=".json")  # the report beside it, before any work
    check_seed(args.seed)
    if args.random_robot is not None:
        try:
            check_seed(args.random_robot)
        except ParameterError:
            raise ParameterError(f"--random-robot must be a non-negative integer seed, got {args.random_robot}") from None
    if args.random_robot is not None and args.plant:
        raise ParameterError("give --random-robot SEED or --plant NAME=LEVEL, not both")
    if args.random_robot is not None:
        plant_params, hw, levels = random_robot(np.random.default_rng(args.random_robot), hardware=args.hardware)
    else:
        plant_params, hw, levels = plant_from(args.plant, args.hardware)
    rng = np.random.default_rng(np.random.SeedSequence([args.seed, 1]))
    noise = args.tracker_noise
    if not (noise >= 0 and noise < 1e5):
        raise ParameterError(f"--tracker-noise must be a number of micrometres in [0, 1e5), got {noise!r}")
    tracker = Tracker.placed_at_random(rng, noise=noise * 1e-6, rate_hz=args.tracker_rate,
                                       latency_s=args.tracker_latency)
    fix = tuple(f.strip() for f in args.fix.split(",") if f.strip()) if args.fix else ()
    task_joints = None
    if args.for_case is not None or args.for_task is not None:
        if args.for_case is not None and args.for_task is not None:
            raise ParameterError("give --for-case N or --for-task NAME|FILE, not both")
        if args.selection != "i-optimal":
            raise ParameterError("--for-case and --for-task choose the poses for a path: they go with --selection "
                                 "i-optimal")
        from vgt7sim.sim.run import plan_run
        from vgt7sim.sim.spec import RunSpec

        spec = RunSpec(case=args.for_case) if args.for_case is not None else RunSpec(task=args.for_task)
        task_joints = plan_run(spec).q[::10]
    cal = calibrate(plant_params, hw, tracker, poses=args.poses, selection=args.selection,
                    validation_poses=args.validation_poses, seed=args.seed, fix=fix, samples=args.samples,
                    task_joints=task_joints, progress=status)
    print(cal.report())
    record = cal.as_dict()
    record["plant_levels"] = levels
    write_calibration(out, cal.params, plant_levels=levels or None,
                      report={k: record[k] for k in ("poses", "selection", "noise_um", "residual_rms_um",
                                                      "condition_number", "fixed", "weakest", "validation_rms_um")})
    report = Path(out).with_suffix(".json")
    atomic_write_json(report, json.loads(json.dumps(record, default=float)))
    print(f"wrote {out} (the calibrated model: vgt7sim run --model-params {out}) and {report}")
    return 0



def cmd_identify(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from vgt7sim.calibration import load_model_drive, load_model_params, write_calibration
    from vgt7sim.calibration.drive_procedure import identify_drive, random_drive_robot
    from vgt7sim.files import atomic_write_json, check_writable_file

    out = check_writable_file(args.out, suffix=".toml")
    check_writable_file(out.with_suffix(".json"), suffix=".json")
    check_seed(args.seed)
    if not (args.duration >= 5.0 and args.duration <= 120.0):
        raise ParameterError(f"--duration must be a number of seconds in [5, 120], got {args.duration!r}")
    if not (args.cutoff > 0.0 and args.cutoff <= 100.0):
        raise ParameterError(f"--cutoff must be a frequency in (0, 100] Hz, got {args.cutoff!r}")
    if not 1 <= args.candidates <= 1000:
        raise ParameterError(f"--candidates must be a whole number in [1, 1000], got {args.candidates!r}")
    base = None
    if args.model_params is not None:
        base = load_model_params(args.model_params)
        load_model_drive(args.model_params)  # a damaged [drive] is named, though identify replaces it
    truth = None
    if args.random_robot is not None:
        if args.plant:
            raise ParameterError("give --random-robot SEED or --plant NAME=LEVEL, not both")
        try:
            check_seed(args.random_robot)
        except ParameterError:
            raise ParameterError(f"--random-robot must be a non-negative integer seed, got {args.random_robot}") from None
        plant_params, hw, truth = random_drive_robot(np.random.default_rng(args.random_robot), base=None,
                                                     hardware=args.hardware)
    else:
        plant_params, hw, _ = plant_from(args.plant, args.hardware)
    result = identify_drive(plant_params, hw, base=base, duration=args.duration, candidates=args.candidates,
                            seed=args.seed, cutoff_hz=args.cutoff, truth=truth, progress=status)
    print(result.report())
    write_calibration(out, result.params, drive=result.drive(),
                      report={"condition_number": result.fit.condition_number, "weakest": result.fit.weakest,
                              "duration_s": result.duration, "rows": result.fit.rows})
    report = Path(out).with_suffix(".json")
    atomic_write_json(report, json.loads(json.dumps(result.as_dict(), default=float)))
    print(f"wrote {out} (the identified model: vgt7sim run --hardware {args.hardware} --model-params {out}) and "
          f"{report}")
    return 0


def add_identify_parser(sub) -> None:
    """The ``identify`` subcommand's arguments."""
    p = sub.add_parser("identify", help="dynamic identification of a simulated robot's drives (reflected inertia, "
                                        "viscous and dry friction) and payload from one excitation run; writes the "
                                        "model for --model-params")
    p.add_argument("--random-robot", type=int, default=None, metavar="SEED",
                   help="a robot with random drives and payload (vgt7sim.calibration.drive_procedure.DRAWS)")
    p.add_argument("--plant", action="append", default=None, metavar="NAME=LEVEL|FILE",
                   help="or the robot as mismatch factor levels (drive_inertia=2, drive_friction=10, payload_mass=0.3; "
                        "repeatable)")
    p.add_argument("--hardware", default="ideal", metavar="NAME|FILE",
                   help="the robot's hardware (a profile or a file, its [drive] included; default ideal)")
    p.add_argument("--model-params", default=None, metavar="FILE",
                   help="the geometry to identify on (a calibrated file from vgt7sim calibrate); kept in the output")
    p.add_argument("--duration", type=float, default=20.0, help="the excitation's plant time [s], in [5, 120] (default 20)")
    p.add_argument("--candidates", type=int, default=8,
                   help="random excitations to choose among by condition number, in [1, 1000] (default 8)")
    p.add_argument("--cutoff", type=float, default=8.0, metavar="HZ",
                   help="the low pass on the readings and commands [Hz], in (0, 100] (default 8)")
    p.add_argument("--seed", type=int, default=0, help="seed of the excitations and the run")
    p.add_argument("--out", default="identified.toml",
                   help="the parameter file (default identified.toml; a .json report beside it)")
    p.set_defaults(func=cmd_identify)


def add_parser(sub) -> None:
    """The ``calibrate`` (and ``identify``) subcommands' arguments."""
    add_identify_parser(sub)
    p = sub.add_parser("calibrate", help="kinematic calibration of a simulated robot as built, from an external "
                                         "tracker's readings of the tip; writes the calibrated model")
    p.add_argument("--random-robot", type=int, default=None, metavar="SEED",
                   help="a robot as built with random errors: b, d, h1 1 mm, the legs' encoder offsets 0.5 mm, the "
                        "twist's 1 mrad (standard deviations)")
    p.add_argument("--plant", action="append", default=None, metavar="NAME=LEVEL|FILE",
                   help="or the robot's errors as mismatch factor levels (b1=0.8, leg2_offset=-0.3 [mm, mrad]; "
                        "repeatable)")
    p.add_argument("--hardware", default="ideal", metavar="NAME|FILE",
                   help="the robot's hardware: its encoders read the poses (default ideal)")
    p.add_argument("--poses", type=int, default=50, help="poses of the fit (default 50): at least 6 for the 17 "
                   "parameters a tip sees (3 equations a pose; fewer with --fix), at most the 2000 candidate poses")
    p.add_argument("--selection", default="d-optimal", choices=["d-optimal", "i-optimal", "random"],
                   help="how the poses are chosen: d-optimal (every parameter alike, default), i-optimal (the tip's "
                        "predicted error over the workspace, or over --for-case's path), random")
    p.add_argument("--for-case", type=int, choices=[1, 2], default=None,
                   help="i-optimal: choose the poses for the accuracy along this case's planned path")
    p.add_argument("--for-task", default=None, metavar="NAME|FILE",
                   help="i-optimal: ... or along a task's planned path (a task's name, a task file, FILE.py:Class)")
    p.add_argument("--validation-poses", type=int, default=30, help="random poses to validate on (default 30)")
    p.add_argument("--tracker-noise", type=float, default=10.0, metavar="UM",
                   help="the tracker's white noise per axis [um] (default 10)")
    p.add_argument("--tracker-rate", type=float, default=None, metavar="HZ", help="the tracker's sample rate [Hz]")
    p.add_argument("--tracker-latency", type=float, default=0.0, metavar="S", help="the tracker's latency [s]")
    p.add_argument("--samples", type=int, default=1, metavar="K",
                   help="the tracker's samples averaged at each pose (default 1; the noise falls as 1/sqrt(K))")
    p.add_argument("--fix", default=None, metavar="NAMES", help="parameters to hold at nominal, comma-separated")
    p.add_argument("--seed", type=int, default=0, help="seed of the poses, the tracker's pose and the noises")
    p.add_argument("--out", default="calibration.toml",
                   help="the calibrated parameter file (default calibration.toml; a .json report beside it)")
    p.set_defaults(func=cmd_calibrate)
