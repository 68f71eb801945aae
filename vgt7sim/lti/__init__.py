"""Linear systems: the state-space type, the blocks a sampled loop is built from (hold, lag, delay, gain), their
composition over the joints with the plant's sub-steps, the Riccati and Kalman designs, frequency response and
margins. numpy and scipy only; nothing here knows a controller, a part or MuJoCo (the hardware parts' linear models
are written in these types, :mod:`vgt7sim.hardware.contract`).

Each formula is in one place: ``blocks`` (ZOH, lag, delay, static, the joint under computed-force control),
``compose`` (the loop and the open plant from the parts' models), ``coupled`` (the seven joints' sampled plant of
the bound, scaled), ``riccati`` (the DARE and the Kalman filter), ``frequency`` (response, margins), ``design``
(pole placement).
"""

from vgt7sim.lti.blocks import (
    delay_line,
    difference_blend,
    joint_plant,
    lag_bandwidth_hz,
    lag_retention,
    lag_step,
    lag_time_constant,
    static,
    zoh,
)
from vgt7sim.lti.compose import HardwareModel, compose_loop, hardware_model, loop_systems, open_plant
from vgt7sim.lti.coupled import Sampled, composed_plant, continuous_plant, sampled_plant
from vgt7sim.lti.design import continuous_poles, place_siso
from vgt7sim.lti.frequency import CONVENTION_MS, convention_margins, margins, peak_sensitivity, response
from vgt7sim.lti.riccati import dare, filter_covariance
from vgt7sim.lti.statespace import LinearJoint, linear_map

__all__ = [
    "CONVENTION_MS",
    "HardwareModel",
    "LinearJoint",
    "Sampled",
    "compose_loop",
    "composed_plant",
    "continuous_plant",
    "continuous_poles",
    "convention_margins",
    "dare",
    "delay_line",
    "difference_blend",
    "filter_covariance",
    "hardware_model",
    "joint_plant",
    "lag_bandwidth_hz",
    "lag_retention",
    "lag_step",
    "lag_time_constant",
    "linear_map",
    "loop_systems",
    "margins",
    "open_plant",
    "peak_sensitivity",
    "place_siso",
    "response",
    "sampled_plant",
    "static",
    "zoh",
]
