"""Hardware profiles from TOML files: the shipped ones (``hardware/profiles/*.toml``) and a user's own, with the
user's own parts named by ``kind = "FILE.py:Class"``.

A hardware file (every key optional; a missing section is ideal)::

    [hardware]
    name = "my_rig"              # the profile's name (default: the file's stem)
    description = "..."
    [sensor]
    kind = "encoders"            # "ideal", "encoders", or a part of one's own: "my_sensor.py:MySensor"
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
    [drive]                      # the drive train behind each joint (absent: none; hardware/drive.py)
    source = "..."               # where the numbers come from
    leg_rotor_inertia_kgm2 = 2e-5    # a leg motor's rotor [kg m^2], through a ball screw of
    leg_lead_mm = 5.0                # lead [mm]: J (2 pi / lead)^2 = 31.6 kg (or leg_reflected_inertia_kg)
    twist_rotor_inertia_kgm2 = 1e-6  # with twist_gear (or twist_reflected_inertia_kgm2) [kg m^2]
    twist_gear = 50.0
    leg_viscous_Ns_per_m = 0.0       # added to the legs' own viscous friction [N s/m]
    leg_coulomb_N = 10.0             # dry friction [N] (twist_viscous_Nms_per_rad, twist_coulomb_Nm)
    motor_torque_constant_NmA = 0.1  # the motors (optional, all three): a force limit that falls with speed,
    motor_resistance_ohm = 1.0       # k_t G (V - k_t G v) / R (hardware/motor.py), before the drive train
    motor_supply_voltage_V = 48.0
    leg_screw_stiffness_N_per_um = 50.0  # the screw's axial give (optional): a spring joint between nut and rod,
    leg_screw_damping_Ns_per_m = 200.0   # the drive's inertia on the nut's side; encoder = "leg" | "motor"
    [[actuator.stage]]           # a stage of one's own (any number, in order), after the delay, before the drives
    kind = "my_motor.py:DcMotor" # its other keys are the options the class declares (``options``)
    supply_voltage_V = 48.0

A part of one's own (:mod:`vgt7sim.hardware.part`): a file path is read relative to the hardware file's folder; the
other keys of its table are checked against the ``options`` its class declares (typed, with defaults) and passed
to its constructor.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from vgt7sim.errors import HardwareFileError, ParameterError, UnknownNameError
from vgt7sim.files import TomlTable, read_toml
from vgt7sim.hardware.actuators import (
    MAX_DELAY_PERIODS,
    ActuatorChain,
    ComputationDelay,
    ForceLag,
    ForceLimit,
    IdealActuator,
)
from vgt7sim.hardware.drive import Drive, reflected_inertia
from vgt7sim.hardware.motor import DriveMotor
from vgt7sim.hardware.part import ActuatorStage, Sensor
from vgt7sim.hardware.profile import Hardware
from vgt7sim.hardware.sensors import VELOCITY_ESTIMATES, Encoders, IdealSensor
from vgt7sim.options import declared_options, resolve_options
from vgt7sim.params import legs_and_twist
from vgt7sim.plugins import is_reference, load_class

__all__ = ["HARDWARE_KEYS", "PROFILES", "PROFILE_DIR", "load_hardware", "load_part", "read_hardware_file", "shipped_kinds"]

#: Where the shipped profiles' files are.
PROFILE_DIR = Path(__file__).with_name("profiles")


#: The hardware file's keys: section -> key -> what it is.
HARDWARE_KEYS = {
    "hardware": {"name": "the profile's name", "description": "one line",
                 "extends": "a profile's name or a .toml file (relative to this one) whose sections this file's complete "
                            "or replace"},
    "sensor": {"kind": "ideal | encoders | FILE.py:Class", "leg_resolution_um": "linear encoder count on a leg [um]",
               "twist_counts_per_rev": "rotary encoder counts per revolution of the twist",
               "leg_noise_um": "RMS white noise on a leg [um]", "twist_noise_urad": "RMS white noise on the twist [urad]",
               "leg_offset_um": "zero offset of each leg's encoder, 6 numbers [um]",
               "twist_offset_urad": "zero offset of the twist's encoder [urad]",
               "velocity": " | ".join(VELOCITY_ESTIMATES), "velocity_cutoff_hz": "low pass of the filtered velocity [Hz]"},
    "actuator": {"delay_periods": "whole control periods of computation delay",
                 "leg_force_limit_N": "most force of a leg [N]", "twist_torque_limit_Nm": "most twist torque [N m]",
                 "leg_lag_hz": "first-order force lag bandwidth of a leg [Hz]",
                 "twist_lag_hz": "first-order torque lag bandwidth of the twist [Hz]",
                 "stage": "stages of one's own, [[actuator.stage]] tables with kind = \"FILE.py:Class\""},
    "drive": {"source": "where the numbers come from (a motor's and a screw's datasheet)",
              "leg_rotor_inertia_kgm2": "a leg motor's rotor inertia [kg m^2] (with leg_lead_mm)",
              "leg_lead_mm": "the legs' ball-screw lead [mm]",
              "leg_reflected_inertia_kg": "or the inertia reflected onto a leg directly [kg]",
              "twist_rotor_inertia_kgm2": "the twist motor's rotor inertia [kg m^2] (with twist_gear)",
              "twist_gear": "the twist's gear ratio",
              "twist_reflected_inertia_kgm2": "or the inertia reflected onto the twist directly [kg m^2]",
              "leg_viscous_Ns_per_m": "a leg drive's viscous friction [N s/m]",
              "twist_viscous_Nms_per_rad": "the twist drive's viscous friction [N m s/rad]",
              "leg_coulomb_N": "a leg drive's dry friction [N]", "twist_coulomb_Nm": "the twist drive's dry friction [N m]",
              "motor_torque_constant_NmA": "the motors' torque constant [N m/A] (with the two below: a force limit "
                                           "that falls with speed, hardware/motor.py; needs leg_lead_mm, twist_gear)",
              "motor_resistance_ohm": "the motors' winding resistance [ohm]",
              "motor_supply_voltage_V": "the motors' supply voltage [V]",
              "leg_screw_stiffness_N_per_um": "a leg screw's axial stiffness [N/um] (absent or 0: rigid; a spring "
                                              "joint of its own)",
              "leg_screw_damping_Ns_per_m": "a leg screw's axial damping [N s/m]",
              "encoder": "where the encoders read a compliant leg: \"leg\" (default) or \"motor\""},
}


def shipped_kinds(base: type) -> dict[str, type]:
    """The shipped parts of ``base`` (:class:`~vgt7sim.hardware.part.Sensor` or
    :class:`~vgt7sim.hardware.part.ActuatorStage`) by ``kind``: every class of this package's modules that declares
    one (each module imported by name: a new shipped stage is one module, found here)."""
    import importlib

    for module in sorted(Path(__file__).parent.glob("*.py")):
        if not module.stem.startswith("_"):
            importlib.import_module(f"vgt7sim.hardware.{module.stem}")
    out, todo = {}, list(base.__subclasses__())
    while todo:
        cls = todo.pop()
        todo += cls.__subclasses__()
        if cls.__module__.startswith("vgt7sim.hardware.") and cls.__dict__.get("kind"):
            out[cls.__dict__["kind"]] = cls
    return out


def load_part(table: TomlTable, base: type, *, folder: Path, what: str) -> object:
    """A part from its table: a shipped one by its kind (``kind = "force-lag"``: :func:`shipped_kinds`), or a
    user's, ``kind = "FILE.py:Class"`` (a path relative to ``folder``) or ``"package.module:Class"``; its other keys
    the options the class declares, passed to its ``from_options`` (a shipped part's: its file keys to its fields)
    or its constructor. One door for both."""
    ref = table.string("kind")
    shipped = shipped_kinds(base)
    if ref in shipped:
        cls = shipped[ref]
    elif ref == "drive":
        raise table.fail("kind = 'drive' is the profile's transmission, not an actuator stage: give it as the [drive] "
                         "section (its keys: " + ", ".join(sorted(HARDWARE_KEYS["drive"])) + ")")
    elif not is_reference(ref):
        raise table.fail(f"kind = {ref!r} is neither a shipped {what} ({', '.join(sorted(shipped))}) nor a class of "
                         "your own (FILE.py:Class or package.module:Class)")
    else:
        where, _, cls_name = ref.rpartition(":")
        if where.endswith(".py") and not Path(where).expanduser().is_absolute():
            ref = f"{folder / where}:{cls_name}"
        cls = load_class(ref, what=what, error=HardwareFileError)
    needed = ("reset", "measure") if base is Sensor else ("reset", "apply")
    if not all(callable(getattr(cls, m, None)) for m in needed):
        article = "an" if what[0] in "aeiou" else "a"
        raise HardwareFileError(f"{table.name('kind')}: {cls.__name__} is not {article} {what}: it must have "
                                f"{' and '.join(needed)} (subclass vgt7sim.hardware.{base.__name__})")
    declared = declared_options(cls)
    given = {k: table.get(k) for k in table.keys() if k != "kind"}
    try:
        options = resolve_options(f"{what} {cls.__name__}", declared, given)
        build = getattr(cls, "from_options", None)
        return build(**options) if callable(build) else cls(**options)
    except ParameterError as exc:
        raise HardwareFileError(f"{table.name()}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - whatever a user's constructor raises, named
        raise HardwareFileError(f"{table.name()}: {what} {cls.__name__}(**options) raised "
                                f"{type(exc).__name__}: {exc}") from None


def _sensor_from(table: TomlTable | None, folder: Path) -> object:
    if table is None:
        return IdealSensor()
    if is_reference(table.get("kind")):
        return load_part(table, Sensor, folder=folder, what="sensor")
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
    return Encoders(resolution=legs_and_twist(leg_um * 1e-6, twist),
                    noise=legs_and_twist(leg_noise * 1e-6, twist_noise * 1e-6), velocity=velocity, cutoff_hz=cutoff,
                    offset=np.array([x * 1e-6 for x in legs_off] + [twist_off * 1e-6]))


def _actuator_from(table: TomlTable | None, folder: Path) -> object:
    if table is None:
        return IdealActuator()
    table.check_keys(set(HARDWARE_KEYS["actuator"]))
    delay = table.integer("delay_periods", 0, lower=0, upper=MAX_DELAY_PERIODS)
    leg_limit = table.number("leg_force_limit_N", math.inf, positive=True, upper=1e9)
    twist_limit = table.number("twist_torque_limit_Nm", math.inf, positive=True, upper=1e9)
    leg_lag = table.number("leg_lag_hz", math.inf, positive=True, upper=1e9)
    twist_lag = table.number("twist_lag_hz", math.inf, positive=True, upper=1e9)
    own = [load_part(t, ActuatorStage, folder=folder, what="actuator stage") for t in table.tables("stage")] \
        if "stage" in table else []
    limit, lag = legs_and_twist(leg_limit, twist_limit), legs_and_twist(leg_lag, twist_lag)
    parts = ([ComputationDelay(delay)] if delay else []) + own + ([ForceLimit(limit)] if np.isfinite(limit).any()
                                                                   else []) \
        + ([ForceLag(lag)] if np.isfinite(lag).any() else [])
    return ActuatorChain(tuple(parts)) if parts else IdealActuator()


MOTOR_KEYS = ("motor_torque_constant_NmA", "motor_resistance_ohm", "motor_supply_voltage_V")


def _reflected(table: TomlTable, joint: str, unit: str, ratio_key: str, ratio_name: str) -> float:
    """A joint's reflected inertia: given directly, or from the rotor's inertia through the screw or the gear."""
    direct, rotor = f"{joint}_reflected_inertia_{unit}", f"{joint}_rotor_inertia_kgm2"
    motor = any(k in table for k in MOTOR_KEYS)  # the motor needs the screw and the gear whatever the inertia
    if direct in table and (rotor in table or (ratio_key in table and not motor)):
        raise table.fail(f"give {direct}, or {rotor} with {ratio_key}, not both")
    if direct in table:
        return table.number(direct, lower=0.0, upper=1e6)
    if (rotor in table) != (ratio_key in table) and not (motor and ratio_key in table):
        raise table.fail(f"{rotor} and {ratio_key} go together (the rotor's inertia through the {ratio_name})")
    if rotor not in table:
        return 0.0
    j = table.number(rotor, lower=0.0, upper=1.0)
    ratio = table.number(ratio_key, positive=True, upper=1e6)
    return reflected_inertia(j, lead=ratio * 1e-3) if joint == "leg" else reflected_inertia(j, gear=ratio)


def _motor_from(table: TomlTable) -> DriveMotor | None:
    given = [k for k in MOTOR_KEYS if k in table]
    if not given:
        return None
    missing = [k for k in (*MOTOR_KEYS, "leg_lead_mm", "twist_gear") if k not in table]
    if missing:
        raise table.fail(f"the motor ({', '.join(given)}) needs {', '.join(missing)} too: its force limit is "
                         "k_t G (V - k_t G v) / R through the screw's lead and the twist's gear")
    transmission = np.array([2.0 * math.pi / (table.number("leg_lead_mm", positive=True, upper=1e6) * 1e-3)] * 6
                            + [table.number("twist_gear", positive=True, upper=1e6)])
    return DriveMotor(torque_constant=table.number("motor_torque_constant_NmA", positive=True, upper=1e3),
                      resistance=table.number("motor_resistance_ohm", positive=True, upper=1e6),
                      supply_voltage=table.number("motor_supply_voltage_V", positive=True, upper=1e5),
                      transmission=transmission)


def _drive_from(table: TomlTable | None) -> tuple:
    """The ``[drive]`` section's stages: its motor (if it names one) and the drive train, in the order they act."""
    if table is None:
        return ()
    table.check_keys(set(HARDWARE_KEYS["drive"]))
    table.string("source", "")
    leg = _reflected(table, "leg", "kg", "leg_lead_mm", "ball screw")
    twist = _reflected(table, "twist", "kgm2", "twist_gear", "gear")
    motor = _motor_from(table)

    def number(key: str) -> float:
        return table.number(key, 0.0, lower=0.0, upper=1e6)

    drive = Drive(reflected_inertia=legs_and_twist(leg, twist),
                  viscous=legs_and_twist(number("leg_viscous_Ns_per_m"), number("twist_viscous_Nms_per_rad")),
                  coulomb=legs_and_twist(number("leg_coulomb_N"), number("twist_coulomb_Nm")),
                  screw_stiffness=legs_and_twist(number("leg_screw_stiffness_N_per_um") * 1e6, 0.0),
                  screw_damping=legs_and_twist(number("leg_screw_damping_Ns_per_m"), 0.0),
                  encoder=table.string("encoder", "leg", choices=("leg", "motor")))
    return (() if motor is None else (motor,)) + (drive,)


def _extended(doc: TomlTable, path: Path, seen: tuple[Path, ...] = ()) -> TomlTable:
    """The file's tables on those of the profile it ``extends`` (``[hardware] extends = "industrial"`` or a file):
    a section it gives is the base's with its keys set over them, or replaces the base's whole where it names
    another ``kind``; ``[hardware]``'s name and description are its own."""
    head = doc.data.get("hardware")
    ref = head.get("extends") if isinstance(head, dict) else None
    if ref is None:
        return doc
    if not isinstance(ref, str) or not ref.strip():
        raise HardwareFileError(f"{doc.file}: [hardware] extends must be a profile's name or a .toml file, got {ref!r}")
    if ref in _SHIPPED_NAMES:
        base_path = None if ref == "ideal" else PROFILE_DIR / f"{ref}.toml"
    elif ref.lower().endswith(".toml"):
        base_path = (path.parent / ref).resolve()
    else:
        raise HardwareFileError(f"{doc.file}: [hardware] extends = {ref!r} is neither a shipped profile "
                                f"({', '.join(sorted(_SHIPPED_NAMES))}) nor a .toml file")
    if base_path is not None and base_path in seen:
        raise HardwareFileError(f"{doc.file}: [hardware] extends {ref!r}, which extends this file again: a cycle")
    base = {} if base_path is None else _extended(read_toml(base_path, what="hardware file", error=HardwareFileError),
                                                  base_path, (*seen, path.resolve())).data
    merged = {k: v for k, v in base.items() if k != "hardware"}
    for section, value in doc.data.items():
        old = merged.get(section)
        if section == "hardware" or not (isinstance(value, dict) and isinstance(old, dict)) \
                or value.get("kind", old.get("kind")) != old.get("kind"):
            merged[section] = {k: v for k, v in value.items() if k != "extends"} if section == "hardware" else value
        else:
            merged[section] = {**old, **value}
    return TomlTable(merged, "", HardwareFileError, file=doc.file)


def read_hardware_file(path: Path) -> Hardware:
    """A hardware profile from a TOML file (see :func:`load_hardware`)."""
    doc = read_toml(path, what="hardware file", error=HardwareFileError)
    doc.check_keys(set(HARDWARE_KEYS))
    doc = _extended(doc, path)
    head = doc.table("hardware", None)
    name = path.stem
    if head is not None:
        head.check_keys(set(HARDWARE_KEYS["hardware"]))
        name = head.string("name", path.stem)
        head.string("description", "")
    if name in _SHIPPED_NAMES and path.parent.resolve() != PROFILE_DIR.resolve():
        raise HardwareFileError(f"hardware file {path}: its name {name!r} is a shipped profile's; give your profile "
                                "a name of its own ([hardware] name = ...: it labels every run and table)")
    try:
        actuator = _actuator_from(doc.table("actuator", None), path.parent)
        drive = _drive_from(doc.table("drive", None))
        if drive and isinstance(drive[0], DriveMotor):  # the motor's voltage bounds the current loop's command, before
            stages = list(actuator.parts) if isinstance(actuator, ActuatorChain) else []
            at = next((i for i, p in enumerate(stages) if isinstance(p, ForceLimit | ForceLag)), len(stages))
            stages.insert(at, drive[0])  # the drive's limit and lag (as MuJoCo filters the clipped command)
            actuator = ActuatorChain(tuple(stages))
        return Hardware(name=name, sensor=_sensor_from(doc.table("sensor", None), path.parent), actuator=actuator,
                        transmission=drive[-1] if drive else None)
    except ParameterError as exc:
        raise HardwareFileError(f"hardware file {path}: {exc}") from None


#: The names of the shipped profiles (a user's file may not take one).
_SHIPPED_NAMES = frozenset({"ideal", *(f.stem for f in PROFILE_DIR.glob("*.toml"))})


#: The order the shipped profiles are listed in (the others after them, by name).
_ORDER = {"ideal": -1, "delay": 0, "industrial": 1, "budget": 2, "industrial-drive": 3, "budget-drive": 4}


class _Profiles(Mapping):
    """The shipped hardware profiles, by name (``ideal`` and the files in ``hardware/profiles/``), each file read
    the first time a profile is asked for (the names come from the folder: listing them reads nothing)."""

    def __init__(self) -> None:
        self._names = tuple(sorted(_SHIPPED_NAMES, key=lambda n: (_ORDER.get(n, 9), n)))
        self._read: dict[str, Hardware] | None = None

    def _profiles(self) -> dict[str, Hardware]:
        if self._read is None:
            self._read = {n: Hardware() if n == "ideal" else read_hardware_file(PROFILE_DIR / f"{n}.toml")
                          for n in self._names}
        return self._read

    def __getitem__(self, name: str) -> Hardware:
        if name not in self._names:
            raise KeyError(name)
        return self._profiles()[name]

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._names


#: The shipped hardware profiles, by name: ``ideal`` and the files in ``hardware/profiles/``.
PROFILES: Mapping[str, Hardware] = _Profiles()


def load_hardware(hardware: str | Path | Hardware) -> Hardware:
    """A hardware profile by name (:data:`PROFILES`), from a TOML file (the module docstring), or as given.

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
