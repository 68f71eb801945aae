"""The drives' current loops as a second first-order lag behind each joint's force: a user's own actuator stage with
a linear model, in one file, run with no edit to vgt7sim.

A current-controlled drive follows its force command through its current loop, of bandwidth ``bandwidth_hz``; the
stage steps it as MuJoCo steps a lag (``filterexact``): in every plant sub-step of ``h`` the force is the loop's
state at the sub-step's start, and the state moves ``f <- r f + (1 - r) a``, ``r = exp(-h / tau)``, ``tau = 1 / (2
pi bandwidth_hz)``. It starts in the steady state of its first command, as the plant's own lags do.

Its linear model is the same formula (:func:`vgt7sim.lti.lag_step`) and is its whole effect (``linear_exact``), so
``vgt7sim analyze``, ``vgt7sim analyze --bound`` and ``vgt7sim identify`` compose it exactly; dob-hw designs for the
sum of the two lags (its one-lag model).
Use it from a hardware file (``current_loop.toml`` beside this file)::

    [[actuator.stage]]
    kind = "current_loop.py:CurrentLoop"
    bandwidth_hz = 500.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from vgt7sim import ParameterError, PartInfo
from vgt7sim.hardware import ActuatorStage, LinearJoint
from vgt7sim.lti import lag_retention, lag_step, lag_time_constant
from vgt7sim.options import option


def _positive(x) -> str | None:
    return None if x > 0 else "must be > 0"


@dataclass(frozen=True)
class CurrentLoopInfo(PartInfo):
    """What a controller may know of the current loops: each joint's time constant (7,) [s]. The field's name is
    the one :class:`~vgt7sim.HardwareInfo` reads, so a controller's ``lag_time_constant`` adds it (dob-hw designs
    for the chain's lag at low frequency, the sum of the two)."""

    kind: ClassVar[str] = "current-loop"
    acts: ClassVar[str] = "substep"
    linear_exact: ClassVar[bool] = True
    lag_time_constant: tuple[float, ...] = (0.0,) * 7

    def linearize(self, period: float, substeps: int) -> tuple[LinearJoint, ...]:
        return tuple(lag_step(tau, period / substeps) for tau in self.lag_time_constant)


@dataclass
class CurrentLoop(ActuatorStage):
    """A first-order lag of bandwidth ``bandwidth_hz`` [Hz] on every joint's force, in every plant sub-step."""

    acts: ClassVar[str] = "substep"
    uses_state: ClassVar[bool] = False

    # each setting declared once: a field that is its option too (the hardware file's key, typed, with its unit)
    bandwidth_hz: float = option(500.0, "Hz", "the current loop's bandwidth", check=_positive)
    substep_s: float = option(1e-4, "s", "the plant's sub-step (PlantSettings.timestep: set it with the plant's)",
                              check=_positive)
    _state: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("bandwidth_hz", "substep_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
                raise ParameterError(f"current loop: {name} must be a finite number > 0, got {value!r}")
        self._r = lag_retention(self.substep_s, lag_time_constant(self.bandwidth_hz))

    def reset(self) -> None:
        self._state = None

    def apply(self, t: float, command: np.ndarray, q: np.ndarray | None = None,
              qd: np.ndarray | None = None) -> np.ndarray:
        if self._state is None:  # the steady state of the first command
            self._state = np.array(command, dtype=float)
        out = self._state.copy()
        self._state = self._r * self._state + (1.0 - self._r) * np.asarray(command, dtype=float)
        return out

    def describe(self) -> CurrentLoopInfo:
        return CurrentLoopInfo(lag_time_constant=(lag_time_constant(self.bandwidth_hz),) * 7)
