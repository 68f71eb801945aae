"""The hardware between the plant and the controller: a :class:`Sensor` turns the plant's true joints into what the
controller observes, an :class:`Actuator` turns the controller's command into the force that reaches the plant.

The loop (:class:`~vgt7sim.sim.loop.ClosedLoop`) measures through the sensor and acts through the actuator and
nothing else (architecture rule 8), as Drake joins a zero-order hold or a saturation to a plant: each non-ideality
is a part of its own, not a branch in the loop. A :class:`Hardware` profile names one sensor and one actuator.

* ``ideal`` (the default): the controller reads MuJoCo's exact q and q-dot at the instant it computes, and its
  force reaches the plant at once; every run is then what it was before the hardware stage existed, bit for bit.
* ``delay``: a whole control period of computation delay (:class:`ComputationDelay`): the force computed from the
  measurement at t_k reaches the plant at t_k+1.

A profile is named (:data:`PROFILES`), read from a TOML file (:func:`load_hardware`), or built in Python from a
user's own parts. A controller knows of its hardware only what :meth:`Hardware.info` tells it through its
:class:`~vgt7sim.control.base.Setup`, never the plant.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from vgt7sim.control.base import HardwareInfo
from vgt7sim.errors import HardwareFileError, ParameterError, UnknownNameError
from vgt7sim.files import read_toml


@runtime_checkable
class Sensor(Protocol):
    """What the controller observes of the plant's actuated joints.

    ``reset(rng)`` starts a run (``rng``: the run's own random source for the sensor, seeded); ``measure`` is
    called once per control period with the time and the plant's true q, q-dot (7,) and returns the measured ones.
    """

    def reset(self, rng: np.random.Generator) -> None: ...

    def measure(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@runtime_checkable
class Actuator(Protocol):
    """What reaches the plant of the controller's command.

    ``reset()`` starts a run; ``apply`` is called once per control period with the time and the commanded forces
    (7,) [N, N m] and returns the forces applied to the plant over the period.
    """

    def reset(self) -> None: ...

    def apply(self, t: float, command: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class IdealSensor:
    """The plant's exact joints, at the instant of the control step."""

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to reset."""

    def measure(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return q, qd


@dataclass(frozen=True)
class IdealActuator:
    """The command, applied at once and in full."""

    def reset(self) -> None:
        """Nothing to reset."""

    def apply(self, t: float, command: np.ndarray) -> np.ndarray:
        return command


@dataclass
class ComputationDelay:
    """A whole number of control periods between a measurement and the force computed from it reaching the plant.

    The command of period k is applied over period k + ``periods``; before the first command arrives the actuators
    apply ``initial`` (zero force: nothing has been computed yet).

    Attributes:
        periods: the delay [control periods], an integer >= 1.
    """

    periods: int = 1
    _queue: deque = field(default_factory=deque, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.periods, bool) or not isinstance(self.periods, int | np.integer) or self.periods < 1:
            raise ParameterError(f"computation delay must be an integer >= 1 [control periods], got {self.periods!r}")
        self.reset()

    def reset(self) -> None:
        self._queue = deque(np.zeros(7) for _ in range(self.periods))

    def apply(self, t: float, command: np.ndarray) -> np.ndarray:
        self._queue.append(np.array(command, dtype=float))
        return self._queue.popleft()


@dataclass(frozen=True)
class Hardware:
    """A hardware profile: the sensor and the actuator between the plant and the controller.

    The loop copies both parts at the start of each run, so one profile serves any number of runs.

    Attributes:
        name: the profile's name (run labels carry it when it is not ``ideal``, and summaries record it).
        sensor: a :class:`Sensor`.
        actuator: an :class:`Actuator`.
    """

    name: str = "ideal"
    sensor: Sensor = field(default_factory=IdealSensor)
    actuator: Actuator = field(default_factory=IdealActuator)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or not all(c.isalnum() or c in "-_." for c in self.name):
            raise ParameterError(f"hardware name must be a non-empty word of letters, digits, '-', '_', '.', "
                                 f"got {self.name!r}")
        if not isinstance(self.sensor, Sensor):
            raise ParameterError(f"hardware {self.name}: the sensor must have reset(rng) and measure(t, q, qd), got "
                                 f"{type(self.sensor).__name__}")
        if not isinstance(self.actuator, Actuator):
            raise ParameterError(f"hardware {self.name}: the actuator must have reset() and apply(t, command), got "
                                 f"{type(self.actuator).__name__}")

    @property
    def ideal(self) -> bool:
        """Both parts ideal: the run records no measured series (they equal the true ones)."""
        return isinstance(self.sensor, IdealSensor) and isinstance(self.actuator, IdealActuator)

    def info(self) -> HardwareInfo:
        """What a controller may know of this hardware (its :class:`~vgt7sim.control.base.Setup`)."""
        return HardwareInfo(name=self.name, delay_periods=int(getattr(self.actuator, "periods", 0)))

    def describe(self) -> dict[str, str]:
        """For the run's summary: the profile's name and its parts."""
        return {"name": self.name, "sensor": repr(self.sensor), "actuator": repr(self.actuator)}


#: The shipped hardware profiles.
PROFILES: dict[str, Hardware] = {
    "ideal": Hardware(),
    "delay": Hardware(name="delay", actuator=ComputationDelay(1)),
}


def load_hardware(hardware: str | Path | Hardware) -> Hardware:
    """A hardware profile by name (:data:`PROFILES`), from a TOML file, or as given.

    A hardware file::

        [hardware]
        name = "my_rig"              # the profile's name (default: the file's stem)
        [actuator]
        delay_periods = 1            # whole control periods of computation delay (0: none)

    Raises:
        UnknownNameError: neither a profile's name nor a ``.toml`` file.
        HardwareFileError: a malformed file (naming the file, the key and what was expected).
    """
    if isinstance(hardware, Hardware):
        return hardware
    if not isinstance(hardware, str | Path):
        raise ParameterError(f"hardware must be a profile's name, a .toml file or a Hardware, got {hardware!r}")
    key = str(hardware)
    if key in PROFILES:
        return PROFILES[key]
    if not key.lower().endswith(".toml"):
        raise UnknownNameError("hardware profile", key, [*PROFILES, "a .toml hardware file"])
    path = Path(key)
    doc = read_toml(path, what="hardware file", error=HardwareFileError)
    doc.check_keys({"hardware", "sensor", "actuator"})
    head = doc.table("hardware", None)
    name = path.stem if head is None else head.string("name", path.stem)
    if head is not None:
        head.check_keys({"name"})
    sensor = doc.table("sensor", None)
    if sensor is not None:
        sensor.check_keys({"kind"})
        sensor.string("kind", "ideal", choices=("ideal",))
    act = doc.table("actuator", None)
    delay = 0
    if act is not None:
        act.check_keys({"delay_periods"})
        delay = act.integer("delay_periods", 0, lower=0, upper=1000)
    try:
        return Hardware(name=name, actuator=ComputationDelay(delay) if delay else IdealActuator())
    except ParameterError as exc:
        raise HardwareFileError(f"hardware file {path}: {exc}") from None
