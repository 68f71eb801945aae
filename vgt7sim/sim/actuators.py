"""Actuator parts: a computation delay (in the loop) and the drives' force limits and first-order lag (in MuJoCo).

* :class:`ComputationDelay`: the command computed from the measurement at t_k reaches the actuators at
  t_k+D (a whole number D of control periods).
* :class:`ForceLimit`: each actuator delivers at most ``limit`` [N for a leg, N m for the twist]; MuJoCo's
  ``forcerange`` clamps the force inside every sub-step.
* :class:`ForceLag`: each actuator's force follows its command through a first-order lag of bandwidth
  ``bandwidth_hz``, ``tau F' = F_cmd - F``; MuJoCo's ``dyntype="filterexact"`` integrates it exactly in every
  plant sub-step, so the lag acts within the control period, not as its mean.

The limits and the lag are written into the MJCF of the run's plant (:meth:`mjcf_attributes`), since MuJoCo
models them where they act; the plant then reports the force it applied, averaged over each period, and whether a
limit bound in it. A part that acts in the loop has ``apply``; one that acts in MuJoCo passes the command on.
:class:`ActuatorChain` joins parts in order (the delay first, then the drives).

Every run starts in a steady state: before t = 0 the hardware has been applying the controller's first command
(:meth:`ComputationDelay.apply` fills its queue with it; the plant's lag state starts at it), so a run measures
how the hardware follows the path, not how it starts from zero force.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from vgt7sim.errors import ParameterError
from vgt7sim.sim.sensors import _per_joint


def _positive_per_joint(name: str, value, unit: str, inf_means: str) -> np.ndarray:
    """A (7,) array of numbers > 0 (inf allowed) from a scalar or 7 values, else a named error."""
    arr = _per_joint(name, value, allow_inf=True)
    if (arr <= 0).any():
        i = int(np.flatnonzero(arr <= 0)[0])
        raise ParameterError(f"{name}[{i}] = {float(arr[i])!r} must be > 0 [{unit}] (inf: {inf_means})")
    return arr


@dataclass
class ComputationDelay:
    """A whole number of control periods between a measurement and the force computed from it reaching the plant.

    The command of period k is applied over period k + ``periods``; before the first command arrives the actuators
    apply the first command (the run starts in a steady state).

    Attributes:
        periods: the delay [control periods], an integer >= 1.
    """

    periods: int = 1
    _queue: deque = field(default_factory=deque, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.periods, bool) or not isinstance(self.periods, int | np.integer) or self.periods < 1:
            raise ParameterError(f"computation delay must be an integer >= 1 [control periods], got {self.periods!r}")
        self.periods = int(self.periods)
        self.reset()

    def reset(self) -> None:
        self._queue = deque()

    def apply(self, t: float, command: np.ndarray) -> np.ndarray:
        command = np.array(command, dtype=float)
        if not self._queue:
            self._queue.extend(command.copy() for _ in range(self.periods))
        self._queue.append(command)
        return self._queue.popleft()

    def info(self) -> dict:
        return {"delay_periods": self.periods}


@dataclass(frozen=True)
class ForceLimit:
    """The most force each actuator delivers (MuJoCo's ``forcerange``, inside every sub-step).

    Attributes:
        limit: per actuator (7,) (or one number) [N for a leg, N m for the twist]; ``inf``: unlimited.
    """

    limit: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "limit", _positive_per_joint("force limit", self.limit, "N, N m", "unlimited"))

    def reset(self) -> None:
        """Nothing to reset (MuJoCo applies the limit)."""

    def apply(self, t: float, command: np.ndarray) -> np.ndarray:
        return command

    def mjcf_attributes(self) -> list[dict[str, str]]:
        return [{} if math.isinf(x) else {"forcelimited": "true", "forcerange": f"{-x!r} {x!r}"} for x in self.limit.tolist()]

    def info(self) -> dict:
        return {"force_limit": tuple(self.limit.tolist())}

    def __repr__(self) -> str:
        return "ForceLimit([" + ", ".join(f"{x:g}" for x in self.limit) + "])"


@dataclass(frozen=True)
class ForceLag:
    """A first-order lag from each actuator's command to its force, ``tau F' = F_cmd - F``, ``tau = 1 / (2 pi f)``
    (MuJoCo's ``dyntype="filterexact"``, integrated exactly in every sub-step).

    Attributes:
        bandwidth_hz: per actuator (7,) (or one number) [Hz]; ``inf``: no lag.
    """

    bandwidth_hz: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "bandwidth_hz", _positive_per_joint("force lag bandwidth", self.bandwidth_hz, "Hz",
                                                                     "no lag"))

    @property
    def time_constant(self) -> np.ndarray:
        """tau per actuator (7,) [s] (0: no lag)."""
        return np.where(np.isinf(self.bandwidth_hz), 0.0, 1.0 / (2.0 * math.pi * self.bandwidth_hz))

    def reset(self) -> None:
        """Nothing to reset (MuJoCo integrates the lag)."""

    def apply(self, t: float, command: np.ndarray) -> np.ndarray:
        return command

    def mjcf_attributes(self) -> list[dict[str, str]]:
        return [{} if tau == 0 else {"dyntype": "filterexact", "dynprm": f"{tau!r}"} for tau in self.time_constant.tolist()]

    def info(self) -> dict:
        return {"lag_time_constant": tuple(self.time_constant.tolist())}

    def __repr__(self) -> str:
        return "ForceLag([" + ", ".join(f"{x:g}" for x in self.bandwidth_hz) + "] Hz)"


@dataclass
class ActuatorChain:
    """Actuator parts applied in order (each one's output is the next one's command).

    Attributes:
        parts: the parts, e.g. ``(ComputationDelay(1), ForceLimit(200), ForceLag(300))``.
    """

    parts: tuple

    def __post_init__(self) -> None:
        self.parts = tuple(self.parts)
        for p in self.parts:
            if not (callable(getattr(p, "reset", None)) and callable(getattr(p, "apply", None))):
                raise ParameterError(f"an actuator part must have reset() and apply(t, command), got {p!r}")

    def reset(self) -> None:
        for p in self.parts:
            p.reset()

    def apply(self, t: float, command: np.ndarray) -> np.ndarray:
        for p in self.parts:
            command = p.apply(t, command)
        return command

    def mjcf_attributes(self) -> list[dict[str, str]] | None:
        return merge_mjcf_attributes(self.parts)

    def info(self) -> dict:
        out: dict = {}
        for p in self.parts:
            if callable(getattr(p, "info", None)):
                out.update(p.info())
        return out

    def __repr__(self) -> str:
        return " -> ".join(repr(p) for p in self.parts)


def merge_mjcf_attributes(parts) -> list[dict[str, str]] | None:
    """The MJCF attributes of the seven actuators that ``parts`` declare, merged (None: none declares any)."""
    merged: list[dict[str, str]] | None = None
    for p in parts:
        attrs = p.mjcf_attributes() if callable(getattr(p, "mjcf_attributes", None)) else None
        if attrs is None:
            continue
        if len(attrs) != 7:
            raise ParameterError(f"actuator part {p!r} declares MJCF attributes for {len(attrs)} actuators, not 7")
        merged = [{} for _ in range(7)] if merged is None else merged
        for m, a in zip(merged, attrs, strict=True):
            clash = set(m) & set(a)
            if clash:
                raise ParameterError(f"two actuator parts both set the MJCF attribute {sorted(clash)[0]!r}")
            m.update(a)
    return None if merged is None or not any(merged) else merged
