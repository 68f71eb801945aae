"""``vgt7sim identify``: the dynamic identification of a simulated robot's drives and payload from one excitation
run."""

from __future__ import annotations

import argparse

from vgt7sim.cli.common import hardware_help
from vgt7sim.cli.robot import plant_from
from vgt7sim.errors import ParameterError, check_seed, status


def run(args: argparse.Namespace) -> int:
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


def register(sub) -> None:
    p = sub.add_parser("identify", help="dynamic identification of a simulated robot's drives (reflected inertia, "
                                        "viscous and dry friction) and payload from one excitation run; writes the "
                                        "model for --model-params")
    p.add_argument("--random-robot", type=int, default=None, metavar="SEED",
                   help="a robot with random drives and payload (vgt7sim.calibration.drive_procedure.DRAWS)")
    p.add_argument("--plant", action="append", default=None, metavar="NAME=LEVEL|FILE",
                   help="or the robot as mismatch factor levels (drive_inertia=2, drive_friction=10, payload_mass=0.3; "
                        "repeatable)")
    p.add_argument("--hardware", default="ideal", metavar="NAME|FILE",
                   help=hardware_help("the robot's hardware, its [drive] included"))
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
    p.set_defaults(func=run)
