"""One door for every part: a shipped stage named by its kind in ``[[actuator.stage]]`` is the part the
``[actuator]`` keys make, a file may extend a profile, and a part whose class and description disagree on where or
as what it acts is refused."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from vgt7sim import load_hardware
from vgt7sim.errors import HardwareFileError, ParameterError
from vgt7sim.hardware import ActuatorChain, ActuatorStage, Hardware, PartInfo
from vgt7sim.hardware.files import shipped_kinds

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "hardware"


def _write(tmp_path: Path, text: str, name: str = "hw.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_shipped_stages_are_found_by_kind() -> None:
    from vgt7sim.hardware import ComputationDelay, ForceLag, ForceLimit

    kinds = shipped_kinds(ActuatorStage)
    assert kinds["computation-delay"] is ComputationDelay
    assert kinds["force-limit"] is ForceLimit and kinds["force-lag"] is ForceLag


def test_a_stage_by_kind_is_the_part_the_actuator_keys_make(tmp_path) -> None:
    by_keys = _write(tmp_path, '[hardware]\nname = "keys"\n[actuator]\ndelay_periods = 2\nleg_force_limit_N = 150.0\n'
                               'twist_torque_limit_Nm = 15.0\nleg_lag_hz = 250.0\ntwist_lag_hz = 400.0\n', "a.toml")
    by_kind = _write(tmp_path, '[hardware]\nname = "kinds"\n'
                               '[[actuator.stage]]\nkind = "computation-delay"\ndelay_periods = 2\n'
                               '[[actuator.stage]]\nkind = "force-limit"\nleg_force_limit_N = 150.0\n'
                               'twist_torque_limit_Nm = 15.0\n'
                               '[[actuator.stage]]\nkind = "force-lag"\nleg_lag_hz = 250.0\ntwist_lag_hz = 400.0\n',
                     "b.toml")
    a, b = load_hardware(by_keys), load_hardware(by_kind)
    assert a.info().parts == b.info().parts
    assert a.mjcf_attributes() == b.mjcf_attributes()
    np.testing.assert_array_equal(b.info().force_limit, [150.0] * 6 + [15.0])


def test_a_stage_by_kind_checks_its_options(tmp_path) -> None:
    bad = _write(tmp_path, '[[actuator.stage]]\nkind = "force-lag"\nleg_lag_hz = 0.5\n')
    with pytest.raises(HardwareFileError, match=r"option leg_lag_hz must be in \[1, 1e\+09\], got 0.5"):
        load_hardware(bad)
    unknown = _write(tmp_path, '[[actuator.stage]]\nkind = "force-lagg"\n')
    with pytest.raises(HardwareFileError, match="kind = 'force-lagg' is neither a shipped actuator stage "
                                                r"\(computation-delay, .*force-lag.*\) nor a class of your own"):
        load_hardware(unknown)
    drive = _write(tmp_path, '[[actuator.stage]]\nkind = "drive"\n', "d.toml")
    with pytest.raises(HardwareFileError, match=r"kind = 'drive' is the profile's transmission, not an actuator stage: "
                                                r"give it as the \[drive\] section"):
        load_hardware(drive)


def test_a_file_extends_a_profile(tmp_path) -> None:
    """``extends = "industrial"``: its sections, with the file's keys over them; the name is the file's own."""
    user = load_hardware(EXAMPLES / "current_loop.toml")
    industrial = load_hardware("industrial")
    assert user.name == "current_loop"
    assert user.info().sensor == industrial.info().sensor
    kinds = [p.kind for p in user.info().parts]
    assert kinds == ["encoders", "computation-delay", "current-loop", "force-limit", "force-lag"]
    slower = load_hardware(_write(tmp_path, '[hardware]\nname = "slower"\nextends = "industrial"\n'
                                            '[actuator]\nleg_lag_hz = 100.0\n'))
    assert slower.info().delay_periods == 1 and slower.info().force_limit == industrial.info().force_limit
    assert slower.info().lag_time_constant[0] == pytest.approx(1 / (2 * np.pi * 100.0))
    assert slower.info().lag_time_constant[6] == industrial.info().lag_time_constant[6]  # twist's kept
    other_sensor = load_hardware(_write(tmp_path, '[hardware]\nname = "ideal_sensor"\nextends = "industrial"\n'
                                                  '[sensor]\nkind = "ideal"\n', "c.toml"))
    assert other_sensor.info().sensor is None  # a section of another kind replaces the base's whole


def test_extends_names_a_profile_or_a_file_and_no_cycle(tmp_path) -> None:
    with pytest.raises(HardwareFileError, match="extends = 'industrail' is neither a shipped profile"):
        load_hardware(_write(tmp_path, '[hardware]\nname = "x"\nextends = "industrail"\n'))
    _write(tmp_path, '[hardware]\nname = "p"\nextends = "q.toml"\n', "p.toml")
    _write(tmp_path, '[hardware]\nname = "q"\nextends = "p.toml"\n', "q.toml")
    with pytest.raises(HardwareFileError, match="a cycle"):
        load_hardware(tmp_path / "p.toml")


@dataclass(frozen=True)
class _PeriodInfo(PartInfo):
    kind: ClassVar[str] = "says-period"


@dataclass
class _SubstepStage(ActuatorStage):
    acts: ClassVar[str] = "substep"

    def describe(self) -> _PeriodInfo:
        return _PeriodInfo()


def test_a_part_whose_description_disagrees_on_where_it_acts_is_refused() -> None:
    with pytest.raises(ParameterError, match="it acts 'substep' but its description _PeriodInfo says 'period'"):
        Hardware(name="mixed", actuator=ActuatorChain((_SubstepStage(),))).info()


def test_a_setting_declared_once_as_a_field_is_the_files_option(tmp_path) -> None:
    """``examples/hardware/current_loop.py`` declares each setting once (``option()``: a field and its option): the
    file's key is typed and checked by it, and the constructor gets it."""
    from vgt7sim.options import declared_options

    base = (EXAMPLES / "current_loop.toml").read_text().replace('name = "current_loop"', 'name = "cl2"')
    stage = next(p for p in load_hardware(EXAMPLES / "current_loop.toml").stages if type(p).__name__ == "CurrentLoop")
    assert set(declared_options(type(stage))) == {"bandwidth_hz", "substep_s"}
    assert declared_options(type(stage))["bandwidth_hz"].unit == "Hz"
    (tmp_path / "current_loop.py").write_text((EXAMPLES / "current_loop.py").read_text())
    ok = load_hardware(_write(tmp_path, base.replace("bandwidth_hz = 500.0", "bandwidth_hz = 800")))
    assert next(p for p in ok.stages if type(p).__name__ == "CurrentLoop").bandwidth_hz == 800.0
    with pytest.raises(HardwareFileError, match=r"option bandwidth_hz must be > 0, got -1\.0"):
        load_hardware(_write(tmp_path, base.replace("bandwidth_hz = 500.0", "bandwidth_hz = -1.0"), "n.toml"))
    with pytest.raises(HardwareFileError, match=r"option bandwidth_hz must be float \[Hz\], got 'fast'"):
        load_hardware(_write(tmp_path, base.replace("bandwidth_hz = 500.0", 'bandwidth_hz = "fast"'), "s.toml"))
