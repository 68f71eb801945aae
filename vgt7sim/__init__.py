"""vgt7sim: a MuJoCo-validated simulator of the 7-DOF VGT hybrid manipulator."""

from vgt7sim.errors import (
    AssemblyError,
    DivergenceError,
    JointLimitError,
    ParameterError,
    UnknownNameError,
    UnreachableError,
    Vgt7Error,
)
from vgt7sim.kinematics import (
    Pose,
    forward_kinematics,
    frame_motion,
    passive_jacobian,
    passive_joints,
    passive_motion,
    tip_bias,
    tip_jacobian,
)
from vgt7sim.params import ACTUATED_NAMES, PASSIVE_NAMES, Params

__version__ = "0.1.0"

__all__ = [
    "ACTUATED_NAMES", "PASSIVE_NAMES", "AssemblyError", "DivergenceError", "JointLimitError",
    "ParameterError", "Params", "Pose", "UnknownNameError", "UnreachableError", "Vgt7Error",
    "forward_kinematics", "frame_motion", "passive_jacobian", "passive_joints", "passive_motion",
    "tip_bias", "tip_jacobian",
]
