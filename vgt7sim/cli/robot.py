"""A robot as built for ``run``, ``calibrate`` and ``identify``: ``--plant`` (mismatch factor levels or a calibrated
file's ``[plant]``) and ``--model-params`` (what the controller is told)."""

from __future__ import annotations

import argparse

from vgt7sim.errors import ParameterError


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
