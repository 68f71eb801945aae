"""The calibrated parameter file: what ``vgt7sim calibrate`` writes and ``--model-params`` (and
:func:`load_model_params`) reads back as the controller's model.

A TOML file, SI units, floats written to round-trip exactly::

    format = "vgt7sim-calibration/1"

    [model]                       # the calibrated model: what the controller and planner use
    b1 = 0.0991979...             # [m]  (b1, d1, b2, d2, h1)
    encoder_offset = [...]        # the encoders' zero offsets it corrects by [m x 6, rad]

    payload_mass = 0.25           # [kg] (vgt7sim identify; optional)

    [drive]                       # the drives found (vgt7sim identify; optional): 7 numbers each
    reflected_inertia = [...]     # [kg x 6 legs, kg m^2 twist]
    viscous = [...]               # [N s/m, N m s/rad]
    coulomb = [...]               # [N, N m]

    [plant]                       # simulation only: the robot this calibrated, as mismatch factor levels
    b1 = -0.80                    # [mm], [mrad] for twist_offset (``vgt7sim run --plant FILE``)

    [report]                      # what the fit said (read by people; ignored on load)

Only ``format``, ``[model]`` and ``[drive]`` are read back (:func:`load_model_params`, :func:`load_model_drive`;
``--model-params`` tells the controller the drive); another format is a named error, so is a key that is not one of the
calibrated parameters.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vgt7sim.calibration.model import GEOMETRY_NAMES
from vgt7sim.errors import CalibrationError, ParameterError
from vgt7sim.files import atomic_write_text, read_toml
from vgt7sim.params import Module, Params, Payload

#: The keys of the ``[drive]`` table, 7 numbers each (the fields of :class:`~vgt7sim.hardware.Drive`).
DRIVE_KEYS = ("reflected_inertia", "viscous", "coulomb")
#: The format this version reads and writes.
FORMAT = "vgt7sim-calibration/1"


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else '"nan"'
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def calibration_toml(params: Params, *, plant_levels: dict[str, float] | None = None,
                     report: dict | None = None, drive=None) -> str:
    """The text of a calibrated parameter file (module docstring)."""
    lines = ["# vgt7sim calibrated model parameters (vgt7sim calibrate); read with --model-params FILE",
             f"format = {_toml(FORMAT)}", "", "[model]  # [m]; encoder_offset [m x 6 legs, rad twist]"]
    m1, m2 = params.module1, params.module2
    for name, value in zip(GEOMETRY_NAMES, (m1.b, m1.d, m2.b, m2.d, params.h1), strict=True):
        lines.append(f"{name} = {_toml(value)}")
    lines.append(f"encoder_offset = {_toml(list(params.encoder_offset))}")
    if drive is not None:  # a vgt7sim.hardware.Drive
        lines.append(f"payload_mass = {_toml(float(params.payload.mass))}  # [kg]")
        lines += ["", "[drive]  # [kg x 6, kg m^2]; [N s/m x 6, N m s/rad]; [N x 6, N m]"]
        lines += [f"{k} = {_toml([float(x) for x in getattr(drive, k)])}" for k in DRIVE_KEYS]
    if plant_levels:
        lines += ["", "[plant]  # simulation only: the robot calibrated, as mismatch factor levels [mm, mrad]"]
        lines += [f"{k} = {_toml(v)}" for k, v in plant_levels.items()]
    if report:
        lines += ["", "[report]  # what the fit said; not read back"]
        lines += [f"{k} = {_toml(v)}" for k, v in report.items() if isinstance(v, int | float | str | list)]
    return "\n".join(lines) + "\n"


def write_calibration(path: Path | str, params: Params, *, plant_levels: dict[str, float] | None = None,
                      report: dict | None = None, drive=None) -> Path:
    """Write a calibrated parameter file atomically (with ``drive``, a :class:`~vgt7sim.hardware.Drive`: its
    ``[drive]`` table and the payload's mass)."""
    return atomic_write_text(path, calibration_toml(params, plant_levels=plant_levels, report=report, drive=drive))


def _read(path: Path | str):
    doc = read_toml(path, what="calibrated parameter file", error=CalibrationError)
    fmt = doc.get("format")
    if fmt != FORMAT:
        raise CalibrationError(f"{path} is a file of another format (format = {fmt!r}); a calibrated parameter file "
                               f"says format = \"{FORMAT}\" (written by vgt7sim calibrate)")
    doc.check_keys({"format", "model", "drive", "plant", "report"})
    return doc


def load_model_params(path: Path | str, base: Params | None = None) -> Params:
    """The calibrated model of a parameter file: ``base`` (nominal if None) with its geometry and encoder offsets.

    Raises:
        CalibrationError: not a calibrated parameter file (another ``format``), an unknown key, a bad value.
    """
    model = _read(path).table("model")
    model.check_keys(set(GEOMETRY_NAMES) | {"encoder_offset", "payload_mass"})
    missing = [k for k in (*GEOMETRY_NAMES, "encoder_offset") if k not in model]
    if missing:  # a damaged (truncated) file: every key of the format is written, so every one is read
        raise CalibrationError(f"{path}: [model] lacks {', '.join(missing)}; a {FORMAT} file holds "
                               f"{', '.join(GEOMETRY_NAMES)} and encoder_offset (is it truncated?)")
    base = base or Params.nominal()
    values = {n: model.number(n, positive=True, upper=10.0) for n in GEOMETRY_NAMES}
    offset = model.vector("encoder_offset", 7)
    payload = base.payload
    if "payload_mass" in model:
        payload = Payload(model.number("payload_mass", lower=0.0, upper=100.0), payload.offset)
    try:
        return base.replace(module1=Module(b=values["b1"], d=values["d1"]), module2=Module(b=values["b2"],
                            d=values["d2"]), h1=values["h1"], encoder_offset=offset, payload=payload)
    except ParameterError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


def load_model_drive(path: Path | str):
    """The drives of a parameter file's ``[drive]`` table (``vgt7sim identify``) as a
    :class:`~vgt7sim.hardware.Drive`, or None when it has none."""
    from vgt7sim.hardware import Drive

    table = _read(path).table("drive", None)
    if table is None:
        return None
    table.check_keys(set(DRIVE_KEYS))
    values = {}
    for key in DRIVE_KEYS:
        if key not in table:
            raise CalibrationError(f"{path}: [drive] lacks {key}; it holds {', '.join(DRIVE_KEYS)} (7 numbers each)")
        values[key] = np.array(table.vector(key, 7))
        if not (values[key] >= 0).all():
            raise CalibrationError(f"{path}: [drive] {key} must be 7 numbers >= 0, got {values[key].tolist()}")
    try:
        return Drive(**values)
    except ParameterError as exc:
        raise CalibrationError(f"{path}: [drive]: {exc}") from None


def load_plant_levels(path: Path | str) -> dict[str, float]:
    """The ``[plant]`` factor levels of a calibrated parameter file (the robot it calibrated; {} if none)."""
    doc = _read(path)
    plant = doc.table("plant", None)
    if plant is None:
        raise CalibrationError(f"{path} has no [plant] table: it does not say which simulated robot it calibrated")
    return {k: plant.number(k) for k in plant.keys()}
