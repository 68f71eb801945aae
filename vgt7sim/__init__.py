"""vgt7sim: a MuJoCo-validated simulator of the 7-DOF VGT hybrid manipulator."""

import os as _os

# Headless by default: offscreen rendering through EGL (Mesa renders on the CPU) unless the user
# chose a back end. MuJoCo reads MUJOCO_GL when it is first imported, so this comes first.
_USER_MUJOCO_GL = _os.environ.get("MUJOCO_GL")
if _USER_MUJOCO_GL is None:
    _os.environ["MUJOCO_GL"] = "egl"
if _os.environ["MUJOCO_GL"].lower() in ("egl", "osmesa"):  # PyOpenGL must load the matching platform
    _os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"].lower())

from vgt7sim._version import __version__
from vgt7sim.errors import (
    AssemblyError,
    DivergenceError,
    JointLimitError,
    ParameterError,
    UnknownNameError,
    UnreachableError,
    Vgt7Error,
)
from vgt7sim.model.frames import frame_motion
from vgt7sim.model.jets import TipJets
from vgt7sim.model.kinematics import (
    Pose,
    forward_kinematics,
    passive_jacobian,
    passive_joints,
    passive_motion,
    tip_bias,
    tip_jacobian,
    tip_jets,
)
from vgt7sim.params import ACTUATED_NAMES, PASSIVE_NAMES, Params
from vgt7sim.planning.ik import IKSolution, ik_solve
from vgt7sim.planning.paths import FunctionPath, Lissajous, Waypoints
from vgt7sim.planning.planner import JointPlan, plan
from vgt7sim.sim.settings import PlantSettings
from vgt7sim.tasks.cases import CaseStudy, case_study


def __getattr__(name: str):
    # Deliberately lazy (not a hidden cycle): the plant imports mujoco, which the controller side must
    # import without (architecture rule 1); `vgt7sim.Plant` loads it on first use.
    if name == "Plant":
        from vgt7sim.sim.plant import Plant

        return Plant
    raise AttributeError(f"module 'vgt7sim' has no attribute {name!r}")



__all__ = [
    "ACTUATED_NAMES",
    "PASSIVE_NAMES",
    "AssemblyError",
    "CaseStudy",
    "DivergenceError",
    "FunctionPath",
    "IKSolution",
    "JointLimitError",
    "JointPlan",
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
    "__version__",
    "case_study",
    "forward_kinematics",
    "frame_motion",
    "ik_solve",
    "passive_jacobian",
    "passive_joints",
    "passive_motion",
    "plan",
    "tip_bias",
    "tip_jacobian",
    "tip_jets",
]
