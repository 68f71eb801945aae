"""The hardware between the plant and the controller, as parts: sensors, actuator stages and the profiles that join
them (:mod:`~vgt7sim.hardware.part` is the contract; :mod:`~vgt7sim.hardware.files` reads the TOML profiles)."""

from vgt7sim.hardware.actuators import (
    ActuatorChain,
    ComputationDelay,
    DelayInfo,
    ForceLag,
    ForceLimit,
    IdealActuator,
    LagInfo,
    LimitInfo,
)
from vgt7sim.hardware.contract import HardwareInfo, PartInfo
from vgt7sim.hardware.drive import Drive, DriveInfo, reflected_inertia
from vgt7sim.hardware.files import PROFILES, load_hardware
from vgt7sim.hardware.motor import DriveMotor, DriveMotorInfo
from vgt7sim.hardware.part import ActuatorStage, Sensor, Transmission
from vgt7sim.hardware.profile import Hardware
from vgt7sim.hardware.sensors import VELOCITY_ESTIMATES, EncoderInfo, Encoders, IdealSensor
from vgt7sim.lti import LinearJoint, static

__all__ = [
    "PROFILES", "VELOCITY_ESTIMATES", "ActuatorChain", "ActuatorStage", "ComputationDelay", "DelayInfo", "Drive",
    "DriveInfo", "DriveMotor", "DriveMotorInfo", "EncoderInfo", "Encoders", "ForceLag", "ForceLimit", "Hardware",
    "HardwareInfo", "IdealActuator", "IdealSensor", "LagInfo", "LimitInfo", "LinearJoint", "PartInfo", "Sensor",
    "Transmission", "load_hardware", "reflected_inertia", "static"
]
