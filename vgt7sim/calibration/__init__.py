"""Kinematic calibration: the geometry and the encoders' zero offsets identified from an external tracker's
readings of the tool tip (:func:`calibrate`), written as a parameter file that runs take as the controller's model
(:func:`load_model_params`, ``--model-params``).

The identification (:mod:`.model`, :mod:`.identify`, :mod:`.poses`) is pure numpy on the controller's kinematics
and never reaches MuJoCo; only the measurement (:mod:`.measure`) steps the plant.
"""

from vgt7sim.calibration.files import FORMAT, load_model_drive, load_model_params, load_plant_levels, write_calibration
from vgt7sim.calibration.identify import Identifiability, Identification, identifiability, identify, kabsch
from vgt7sim.calibration.model import PARAMETER_NAMES, measurement_jacobian, pack, predict, unpack
from vgt7sim.calibration.poses import SELECTIONS, candidate_poses, observability, select_poses


def __getattr__(name: str):
    # Deliberately lazy (not a hidden cycle): the measurement steps the MuJoCo plant, and the identification must
    # import without it (architecture rule 1), as the package root does.
    if name in ("Measurements", "measure_poses"):
        from vgt7sim.calibration import measure as module
    elif name in ("AS_BUILT", "Calibration", "calibrate", "model_tip_error", "random_robot"):
        from vgt7sim.calibration import procedure as module
    elif name in ("DriveIdentification", "identify_drive", "random_drive_robot"):
        from vgt7sim.calibration import drive_procedure as module
    else:
        raise AttributeError(f"module 'vgt7sim.calibration' has no attribute {name!r}")
    return getattr(module, name)


__all__ = [
    "AS_BUILT",
    "FORMAT",
    "PARAMETER_NAMES",
    "SELECTIONS",
    "Calibration",
    "DriveIdentification",
    "Identifiability",
    "Identification",
    "Measurements",
    "calibrate",
    "candidate_poses",
    "identifiability",
    "identify",
    "identify_drive",
    "kabsch",
    "load_model_drive",
    "load_model_params",
    "load_plant_levels",
    "measure_poses",
    "measurement_jacobian",
    "model_tip_error",
    "observability",
    "pack",
    "predict",
    "random_drive_robot",
    "random_robot",
    "select_poses",
    "unpack",
    "write_calibration",
]
