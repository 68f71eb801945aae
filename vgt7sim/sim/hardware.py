"""The hardware between the plant and the controller: a :class:`Sensor` turns the plant's true joints into what the
controller observes, an :class:`Actuator` turns the controller's command into the force that reaches the plant.

The loop (:class:`~vgt7sim.sim.loop.ClosedLoop`) measures through the sensor and acts through the actuator and
nothing else (architecture rule 8), as Drake joins a zero-order hold or a saturation to a plant: each non-ideality
is a part of its own, not a branch in the loop. A :class:`Hardware` profile names one sensor and one actuator.

* ``ideal`` (the default): the controller reads MuJoCo's exact q and q-dot at the instant it computes, and its
  force reaches the plant at once; every run is then what it was before the hardware stage existed, bit for bit.
* ``delay``: a whole control period of computation delay (:class:`~vgt7sim.sim.actuators.ComputationDelay`): the
  force computed from the measurement at t_k reaches the plant at t_k+1.
* ``industrial``: 0.1 um linear encoders (2^20 counts per revolution on the twist), q-dot the backward difference
  of the counts, one period of delay, +-200 N on the legs (+-20 N m on the twist), a 300 Hz first-order force lag.
* ``budget``: 1 um encoders (2^16 counts per revolution), differenced q-dot, one period of delay, +-100 N (+-10 N
  m), a 100 Hz lag.

The parts are in :mod:`vgt7sim.sim.sensors` (encoders, velocity estimates) and :mod:`vgt7sim.sim.actuators`
(delay, force limits, force lag); the limits and the lag act inside MuJoCo (an actuator part declares its MJCF
attributes). A profile is named (:data:`PROFILES`; the shipped ones are TOML files in ``sim/profiles/``), read
from a user's TOML file (:func:`load_hardware`), or built in Python from parts, shipped or a user's own. A
controller knows of its hardware only what :meth:`Hardware.info` tells it through its
:class:`~vgt7sim.control.base.Setup`, never the plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from vgt7sim.control.base import HardwareInfo
from vgt7sim.errors import HardwareFileError, ParameterError, UnknownNameError
from vgt7sim.files import TomlTable, read_toml
from vgt7sim.sim.actuators import ActuatorChain, ComputationDelay, ForceLag, ForceLimit, merge_mjcf_attributes
from vgt7sim.sim.sensors import VELOCITY_ESTIMATES, Encoders

__all__ = ["PROFILES", "PROFILE_DIR", "Actuator", "ActuatorChain", "ComputationDelay", "Encoders", "ForceLag",
           "ForceLimit", "Hardware", "IdealActuator", "IdealSensor", "Sensor", "load_hardware"]

#: Where the shipped profiles' files are.
PROFILE_DIR = Path(__file__).with_name("profiles")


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
        """What a controller may know of this hardware (its :class:`~vgt7sim.control.base.Setup`): what each part's
        ``info()`` says (a user's part without one tells nothing)."""
        fields: dict = {}
        for part in (self.sensor, self.actuator):
            if callable(getattr(part, "info", None)):
                fields.update(part.info())
        known = set(HardwareInfo.__dataclass_fields__) - {"name"}
        return HardwareInfo(name=self.name, **{k: v for k, v in fields.items() if k in known})

    def mjcf_attributes(self) -> list[dict[str, str]] | None:
        """The MJCF attributes of the seven actuators that the actuator's parts realise in MuJoCo (None: none)."""
        return merge_mjcf_attributes([self.actuator])

    def describe(self) -> dict[str, str]:
        """For the run's summary: the profile's name and its parts."""
        return {"name": self.name, "sensor": repr(self.sensor), "actuator": repr(self.actuator)}


def rebuild(hardware: Hardware, *, name: str | None = None, **changes) -> Hardware:
    """A profile built again from what ``hardware.info()`` says, with some of it changed (the
    :class:`~vgt7sim.control.base.HardwareInfo` fields: ``resolution``, ``noise``, ``velocity``,
    ``velocity_cutoff_hz``, ``offset``, ``delay_periods``, ``lag_time_constant``, ``force_limit``). The parts are the shipped
    ones: a user's own part, which tells nothing of itself, is not carried over."""
    info = hardware.info()
    unknown = sorted(set(changes) - (set(HardwareInfo.__dataclass_fields__) - {"name"}))
    if unknown:
        raise ParameterError(f"rebuild() has no field {unknown[0]!r}; valid: "
                             + ", ".join(sorted(set(HardwareInfo.__dataclass_fields__) - {"name"})))
    f = {**{k: getattr(info, k) for k in HardwareInfo.__dataclass_fields__}, **changes}
    resolution, noise = np.asarray(f["resolution"], float), np.asarray(f["noise"], float)
    offset = np.asarray(f["offset"], float)
    exact = not resolution.any() and not noise.any() and not offset.any() and f["velocity"] == "true"
    sensor = IdealSensor() if exact else Encoders(resolution=resolution, noise=noise, velocity=f["velocity"],
                                                  cutoff_hz=f["velocity_cutoff_hz"], offset=offset)
    tau = np.asarray(f["lag_time_constant"], float)
    lag_hz = np.where(tau > 0, 1.0 / (2.0 * math.pi * np.where(tau > 0, tau, 1.0)), math.inf)
    actuator = _actuator(int(f["delay_periods"]), np.asarray(f["force_limit"], float), lag_hz)
    return Hardware(name=name or hardware.name, sensor=sensor, actuator=actuator)


def _actuator(delay: int, limit: np.ndarray, lag_hz: np.ndarray) -> Actuator:
    """The shipped parts for a delay [periods], force limits and lag bandwidths (7,) [Hz] (inf: none): ideal when
    there is nothing, the delay alone, or a chain."""
    parts: list = []
    if delay:
        parts.append(ComputationDelay(delay))
    if np.isfinite(limit).any():
        parts.append(ForceLimit(limit))
    if np.isfinite(lag_hz).any():
        parts.append(ForceLag(lag_hz))
    if not parts:
        return IdealActuator()
    return parts[0] if len(parts) == 1 and isinstance(parts[0], ComputationDelay) else ActuatorChain(tuple(parts))


#: The hardware file's keys: section -> key -> what it is.
HARDWARE_KEYS = {
    "hardware": {"name": "the profile's name", "description": "one line"},
    "sensor": {"kind": "ideal | encoders", "leg_resolution_um": "linear encoder count on a leg [um]",
               "twist_counts_per_rev": "rotary encoder counts per revolution of the twist",
               "leg_noise_um": "RMS white noise on a leg [um]", "twist_noise_urad": "RMS white noise on the twist [urad]",
               "leg_offset_um": "zero offset of each leg's encoder, 6 numbers [um]",
               "twist_offset_urad": "zero offset of the twist's encoder [urad]",
               "velocity": " | ".join(VELOCITY_ESTIMATES), "velocity_cutoff_hz": "low pass of the filtered velocity [Hz]"},
    "actuator": {"delay_periods": "whole control periods of computation delay",
                 "leg_force_limit_N": "most force of a leg [N]", "twist_torque_limit_Nm": "most twist torque [N m]",
                 "leg_lag_hz": "first-order force lag bandwidth of a leg [Hz]",
                 "twist_lag_hz": "first-order torque lag bandwidth of the twist [Hz]"},
}


def _sensor_from(table: TomlTable | None) -> Sensor:
    if table is None:
        return IdealSensor()
    table.check_keys(set(HARDWARE_KEYS["sensor"]))
    kind = table.string("kind", "encoders", choices=("ideal", "encoders"))
    if kind == "ideal":
        extra = sorted(set(table.keys()) - {"kind"})
        if extra:
            raise table.fail(f"kind = \"ideal\" takes no {extra[0]}")
        return IdealSensor()
    leg_um = table.number("leg_resolution_um", 0.0, lower=0.0, upper=1e4)
    counts = table.integer("twist_counts_per_rev", 0, lower=0, upper=2**40)
    leg_noise = table.number("leg_noise_um", 0.0, lower=0.0, upper=1e4)
    twist_noise = table.number("twist_noise_urad", 0.0, lower=0.0, upper=1e6)
    velocity = table.string("velocity", "true", choices=VELOCITY_ESTIMATES)
    cutoff = table.number("velocity_cutoff_hz", None, positive=True, upper=1e6) \
        if velocity == "filtered" else None
    if velocity != "filtered" and table.get("velocity_cutoff_hz") is not None:
        raise table.fail(f"velocity_cutoff_hz is for velocity = \"filtered\" only (velocity is {velocity!r})")
    if velocity == "filtered" and cutoff is None:
        raise table.fail("velocity = \"filtered\" needs velocity_cutoff_hz [Hz]")
    twist = 2.0 * math.pi / counts if counts else 0.0
    legs_off = table.vector("leg_offset_um", 6, (0.0,) * 6)
    if any(abs(x) > 1e5 for x in legs_off):
        raise table.fail(f"leg_offset_um must be within +-1e5 um, got {list(legs_off)}")
    twist_off = table.number("twist_offset_urad", 0.0, lower=-1e5, upper=1e5)
    return Encoders(resolution=np.array([leg_um * 1e-6] * 6 + [twist]),
                    noise=np.array([leg_noise * 1e-6] * 6 + [twist_noise * 1e-6]), velocity=velocity, cutoff_hz=cutoff,
                    offset=np.array([x * 1e-6 for x in legs_off] + [twist_off * 1e-6]))


def _actuator_from(table: TomlTable | None) -> Actuator:
    if table is None:
        return IdealActuator()
    table.check_keys(set(HARDWARE_KEYS["actuator"]))
    delay = table.integer("delay_periods", 0, lower=0, upper=1000)
    leg_limit = table.number("leg_force_limit_N", math.inf, positive=True, upper=1e9)
    twist_limit = table.number("twist_torque_limit_Nm", math.inf, positive=True, upper=1e9)
    leg_lag = table.number("leg_lag_hz", math.inf, positive=True, upper=1e9)
    twist_lag = table.number("twist_lag_hz", math.inf, positive=True, upper=1e9)
    return _actuator(delay, np.array([leg_limit] * 6 + [twist_limit]), np.array([leg_lag] * 6 + [twist_lag]))


def read_hardware_file(path: Path) -> Hardware:
    """A hardware profile from a TOML file (see :func:`load_hardware`)."""
    doc = read_toml(path, what="hardware file", error=HardwareFileError)
    doc.check_keys(set(HARDWARE_KEYS))
    head = doc.table("hardware", None)
    name = path.stem
    if head is not None:
        head.check_keys(set(HARDWARE_KEYS["hardware"]))
        name = head.string("name", path.stem)
        head.string("description", "")
    try:
        return Hardware(name=name, sensor=_sensor_from(doc.table("sensor", None)),
                        actuator=_actuator_from(doc.table("actuator", None)))
    except ParameterError as exc:
        raise HardwareFileError(f"hardware file {path}: {exc}") from None


def _shipped() -> dict[str, Hardware]:
    out = {"ideal": Hardware()}
    order = {"delay": 0, "industrial": 1, "budget": 2}
    for f in sorted(PROFILE_DIR.glob("*.toml"), key=lambda f: (order.get(f.stem, 9), f.stem)):
        out[f.stem] = read_hardware_file(f)
    return out


#: The shipped hardware profiles, by name: ``ideal`` and the files in ``sim/profiles/``.
PROFILES: dict[str, Hardware] = _shipped()


def load_hardware(hardware: str | Path | Hardware) -> Hardware:
    """A hardware profile by name (:data:`PROFILES`), from a TOML file, or as given.

    A hardware file (every key optional; a missing section is ideal)::

        [hardware]
        name = "my_rig"              # the profile's name (default: the file's stem)
        description = "..."
        [sensor]
        kind = "encoders"            # or "ideal"
        leg_resolution_um = 0.1      # linear encoder count on the legs [um] (0: not quantized)
        twist_counts_per_rev = 1048576
        leg_noise_um = 0.0           # RMS white noise [um]
        twist_noise_urad = 0.0       # [urad]
        leg_offset_um = [0, 0, 0, 0, 0, 0]   # each leg's encoder reads its length plus this [um]
        twist_offset_urad = 0.0      # [urad]
        velocity = "difference"      # true | difference | filtered
        velocity_cutoff_hz = 200.0   # the low pass of "filtered" [Hz]
        [actuator]
        delay_periods = 1            # whole control periods of computation delay (0: none)
        leg_force_limit_N = 200.0    # (inf or absent: unlimited)
        twist_torque_limit_Nm = 20.0
        leg_lag_hz = 300.0           # first-order force lag bandwidth (absent: none)
        twist_lag_hz = 300.0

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
    return read_hardware_file(Path(key))
