"""vgt7sim: a MuJoCo-validated simulator of the 7-DOF VGT hybrid manipulator."""

import os as _os

# Headless by default: offscreen rendering through EGL (Mesa renders on the CPU) unless the user
# chose a back end. MuJoCo reads MUJOCO_GL when it is first imported, so this comes first.
_USER_MUJOCO_GL = _os.environ.get("MUJOCO_GL")
if _USER_MUJOCO_GL is None:
    _os.environ["MUJOCO_GL"] = "egl"
if _os.environ["MUJOCO_GL"].lower() in ("egl", "osmesa"):  # PyOpenGL must load the matching platform
    _os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"].lower())

from vgt7sim.cases import CaseStudy, case_study
from vgt7sim.errors import (
    AssemblyError,
    DivergenceError,
    JointLimitError,
    ParameterError,
    UnknownNameError,
    UnreachableError,
    Vgt7Error,
)
from vgt7sim.ik import IKSolution, ik_solve, solve_ik
from vgt7sim.kinematics import (
    Pose,
    TipJets,
    forward_kinematics,
    frame_motion,
    passive_jacobian,
    passive_joints,
    passive_motion,
    tip_bias,
    tip_jacobian,
    tip_jets,
)
from vgt7sim.params import ACTUATED_NAMES, PASSIVE_NAMES, Params
from vgt7sim.planner import JointTrajectory, plan
from vgt7sim.settings import PlantSettings
from vgt7sim.trajectory import FunctionTrajectory, Lissajous, Waypoints


def __getattr__(name: str):
    # The plant imports mujoco; load it on first use so that the controller-side modules stay
    # importable (and fast to import) without it.
    if name == "Plant":
        from vgt7sim.plant import Plant

        return Plant
    raise AttributeError(f"module 'vgt7sim' has no attribute {name!r}")


__version__ = "0.1.0"

__all__ = [
    "ACTUATED_NAMES",
    "PASSIVE_NAMES",
    "AssemblyError",
    "CaseStudy",
    "DivergenceError",
    "FunctionTrajectory",
    "IKSolution",
    "JointLimitError",
    "JointTrajectory",
    "Lissajous",
    "ParameterError",
    "Params",
    "Plant",
    "PlantSettings",
    "Pose",
    "TipJets",
    "UnknownNameError",
    "UnreachableError",
    "Vgt7Error",
    "Waypoints",
    "case_study",
    "forward_kinematics",
    "frame_motion",
    "ik_solve",
    "passive_jacobian",
    "passive_joints",
    "passive_motion",
    "plan",
    "solve_ik",
    "tip_bias",
    "tip_jacobian",
    "tip_jets",
]
