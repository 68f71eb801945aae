"""vgt7sim: a MuJoCo-validated simulator of the 7-DOF VGT hybrid manipulator."""

from vgt7sim import gl as _gl

# Headless by default (vgt7sim.gl): MuJoCo reads MUJOCO_GL when it is first imported, so this comes first.
_gl.choose_default()

from vgt7sim._version import __version__
from vgt7sim.control.base import Action, Controller, Diagnostic, HardwareInfo, Observation, Setup
from vgt7sim.control.registry import CONTROLLERS
from vgt7sim.errors import (
    AssemblyError,
    ControllerError,
    DivergenceError,
    HardwareError,
    JointLimitError,
    ParameterError,
    RunDirectoryError,
    TaskError,
    UnknownNameError,
    UnreachableError,
    Vgt7Error,
    Vgt7Warning,
)
from vgt7sim.hardware import (
    ActuatorChain,
    ActuatorStage,
    ComputationDelay,
    Encoders,
    ForceLag,
    ForceLimit,
    Hardware,
    IdealActuator,
    IdealSensor,
    PartInfo,
    Sensor,
    load_hardware,
)
from vgt7sim.model.dynamics import DynamicsModel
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
from vgt7sim.options import Option
from vgt7sim.params import ACTUATED_NAMES, PASSIVE_NAMES, Params
from vgt7sim.planning.ik import IKSolution, ik_solve
from vgt7sim.planning.paths import FunctionPath, Lissajous, TipPath, Waypoints, WithAxis
from vgt7sim.planning.planner import JointPlan, plan
from vgt7sim.sim.settings import PlantSettings

#: The base class of an actuator stage (:class:`~vgt7sim.hardware.part.ActuatorStage`), by its older name.
Actuator = ActuatorStage
from vgt7sim.sim.spec import RunSpec
from vgt7sim.sim.tracker import Tracker
from vgt7sim.tasks.base import Column, ForceModel, ForceStatistics, Overlay, Task, TipState, ToolForce
from vgt7sim.tasks.cases import CaseStudy, case_study
from vgt7sim.tasks.registry import load_task


def __getattr__(name: str):
    # Deliberately lazy (not a hidden cycle): the MuJoCo side loads on first use (the controller side must import
    # without MuJoCo, architecture rule 1), and so do the results on disk (matplotlib).
    if name == "Plant":
        from vgt7sim.sim import plant as module
    elif name == "ClosedLoop":
        from vgt7sim.sim import loop as module
    elif name in ("Run", "run", "plan_run"):
        from vgt7sim.sim import run as module
    elif name == "summarize":
        from vgt7sim.sim import metrics as module
    elif name in ("load_run", "write_run", "RunRecord"):
        from vgt7sim.output import run_dir as module
    else:
        raise AttributeError(f"module 'vgt7sim' has no attribute {name!r}")
    return getattr(module, name)


__all__ = [
    "ACTUATED_NAMES",
    "CONTROLLERS",
    "PASSIVE_NAMES",
    "Action",
    "Actuator",
    "ActuatorChain",
    "ActuatorStage",
    "AssemblyError",
    "CaseStudy",
    "ClosedLoop",
    "Column",
    "ComputationDelay",
    "Controller",
    "ControllerError",
    "Diagnostic",
    "DivergenceError",
    "DynamicsModel",
    "Encoders",
    "ForceLag",
    "ForceLimit",
    "ForceModel",
    "ForceStatistics",
    "FunctionPath",
    "Hardware",
    "HardwareError",
    "HardwareInfo",
    "IKSolution",
    "IdealActuator",
    "IdealSensor",
    "JointLimitError",
    "JointPlan",
    "Lissajous",
    "Observation",
    "Option",
    "Overlay",
    "ParameterError",
    "Params",
    "PartInfo",
    "Plant",
    "PlantSettings",
    "Pose",
    "Run",
    "RunDirectoryError",
    "RunRecord",
    "RunSpec",
    "Sensor",
    "Setup",
    "Task",
    "TaskError",
    "TipJets",
    "TipPath",
    "TipState",
    "ToolForce",
    "Tracker",
    "UnknownNameError",
    "UnreachableError",
    "Vgt7Error",
    "Vgt7Warning",
    "Waypoints",
    "WithAxis",
    "__version__",
    "case_study",
    "forward_kinematics",
    "frame_motion",
    "ik_solve",
    "load_hardware",
    "load_run",
    "load_task",
    "passive_jacobian",
    "passive_joints",
    "passive_motion",
    "plan",
    "plan_run",
    "run",
    "summarize",
    "tip_bias",
    "tip_jacobian",
    "tip_jets",
    "write_run",
]
