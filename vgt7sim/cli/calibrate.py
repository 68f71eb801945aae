"""``vgt7sim calibrate``: the kinematic calibration of a simulated robot as built, from an external tracker's
readings of the tip."""

from __future__ import annotations

import argparse

from vgt7sim.cli.robot import plant_from
from vgt7sim.errors import ParameterError, check_seed, status


def run(args: argparse.Namespace) -> int:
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


def register(sub) -> None:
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
    p.set_defaults(func=run)
