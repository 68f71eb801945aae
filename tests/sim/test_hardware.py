"""The hardware stage between plant and controller: a sensor of a user's own, defined in this file alone, is what
the controller sees; a computation delay shifts the applied force by exactly one period; true and measured series
both reach the run directory; a profile comes by name, from a file or from Python."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from vgt7sim import (
    ComputationDelay,
    DynamicsModel,
    Hardware,
    Params,
    RunSpec,
    Setup,
    load_hardware,
    load_run,
    plan_run,
    run,
    write_run,
)
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.errors import HardwareFileError, ParameterError, UnknownNameError

STEP = 1e-6  # [m] of the legs' encoders
TWIST_STEP = 2 * np.pi / 4096  # [rad] of the twist's


def quantize(q: np.ndarray) -> np.ndarray:
    steps = np.array([STEP] * 6 + [TWIST_STEP])
    return np.round(q / steps) * steps


@dataclass
class Encoders:
    """Quantized positions, and the velocity as the backward difference of the quantized positions."""

    period: float = 1e-3
    _last: np.ndarray | None = None

    def reset(self, rng) -> None:
        self._last = None

    def measure(self, t, q, qd):
        qm = quantize(q)
        vel = np.zeros(7) if self._last is None else (qm - self._last) / self.period
        self._last = qm
        return qm, vel


@dataclass
class Noisy:
    """White noise on q from the run's random source."""

    std: float = 1e-6
    _rng: np.random.Generator | None = None

    def reset(self, rng) -> None:
        self._rng = rng

    def measure(self, t, q, qd):
        return q + self._rng.normal(0.0, self.std, 7), qd


def test_a_users_sensor_is_what_the_controller_sees(tmp_path) -> None:
    spec = RunSpec(case=2, controller="cfc", duration=0.3, hardware=Hardware(name="encoders", sensor=Encoders()))
    r = run(spec)
    s = r.series
    assert spec.label == "case2_cfc_encoders"
    np.testing.assert_array_equal(s["q_meas"], quantize(s["q"]))  # every sample, the last one included
    vel = np.diff(s["q_meas"], axis=0) / 1e-3
    np.testing.assert_allclose(s["qd_meas"][1:], vel, rtol=0, atol=1e-9)
    assert np.abs(s["q_meas"] - s["q"]).max() > 0.1 * STEP  # it does quantize
    # the command is CFC's law of the measured joints, not of the true ones
    ctl = ComputedForceControl(DynamicsModel(Params.nominal()), 1e-3, Setup(kp=r.resolved.kp, kv=r.resolved.kv))
    qdd = plan_run(spec).qdd
    for k in (5, 120, 250):
        want, _ = ctl.law(s["q_meas"][k], s["qd_meas"][k], s["q_des"][k], s["qd_des"][k], qdd[k], ctl.kp, ctl.kv)
        np.testing.assert_allclose(s["force_cmd"][k], want, rtol=1e-12, atol=1e-9)
        true, _ = ctl.law(s["q"][k], s["qd"][k], s["q_des"][k], s["qd_des"][k], qdd[k], ctl.kp, ctl.kv)
        assert np.abs(true - want).max() > 1e-3
    np.testing.assert_array_equal(s["force"], s["force_cmd"])  # an ideal actuator applies the command
    files = load_run(write_run(r, tmp_path / "enc", figures=False))
    for key in ("q", "qd", "q_meas", "qd_meas", "force", "force_cmd"):
        np.testing.assert_array_equal(files.series[key], s[key])
    header = (files.dir / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert {"q_meas_0", "qd_meas_6", "force_cmd_3"} <= set(header)
    assert files.summary["hardware"]["name"] == "encoders"


def test_the_sensor_draws_from_the_runs_seeded_source() -> None:
    def once(seed: int) -> np.ndarray:
        r = run(RunSpec(case=1, duration=0.05, seed=seed, hardware=Hardware(name="noisy", sensor=Noisy())))
        return r.series["q_meas"] - r.series["q"]

    a, b, c = once(0), once(0), once(1)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert 0.8e-6 < a.std() < 1.2e-6


def test_a_one_period_delay_shifts_the_applied_force_by_exactly_one_period() -> None:
    r = run(RunSpec(case=2, controller="cfc", duration=0.3, hardware="delay"))
    s = r.series
    assert r.spec.label == "case2_cfc_delay"
    # the run starts in a steady state: before the first command arrives, the actuators apply it
    np.testing.assert_array_equal(s["force"][0], s["force_cmd"][0])
    np.testing.assert_array_equal(s["force"][1:-1], s["force_cmd"][:-2])
    np.testing.assert_array_equal(s["q_meas"], s["q"])  # an ideal sensor
    ideal = run(RunSpec(case=2, controller="cfc", duration=0.3))
    assert "force_cmd" not in ideal.series and "q_meas" not in ideal.series  # ideal hardware records no copies
    assert not np.array_equal(ideal.series["err"], s["err"])
    # CFC at Case 2's gains holds under one period: from its primed start it tracks as it does without the delay
    # (within 2 %; before the drives were primed, a period of zero force cost a 22.6 um start-up sag)
    assert s["err"].max() < 1.05 * ideal.series["err"].max()
    late = s["t"] >= 0.25
    assert s["err"][late].max() < 1.02 * ideal.series["err"][late].max()


def test_a_hardware_file_and_the_controllers_knowledge_of_it(tmp_path) -> None:
    f = tmp_path / "rig.toml"
    f.write_text('[hardware]\nname = "rig"\n[actuator]\ndelay_periods = 2\n')
    hw = load_hardware(str(f))
    assert hw.name == "rig" and hw.info().delay_periods == 2 and not hw.ideal
    seen = {}

    class Knows(ComputedForceControl):
        name = "knows"

        def __init__(self, model, period, setup) -> None:
            super().__init__(model, period, setup)
            seen["delay"] = setup.hardware.delay_periods

    r = run(RunSpec(case=1, controller=Knows, duration=0.05, hardware=str(f)))
    assert seen["delay"] == 2
    np.testing.assert_array_equal(r.series["force"][2:-1], r.series["force_cmd"][:-3])
    np.testing.assert_array_equal(r.series["force"][:2], np.tile(r.series["force_cmd"][0], (2, 1)))
    assert load_hardware("ideal").ideal and load_hardware("delay").info().delay_periods == 1


@pytest.mark.parametrize(("text", "match"), [
    ("[actuator]\ndelay_periods = 1.5\n", r"\[actuator\] delay_periods must be an integer, got 1.5"),
    ("[actuator]\ndelay_periods = -1\n", r"delay_periods must be an integer in \[0, 100\], got -1"),
    ("[actuator]\nlag = 1\n", r"\[actuator\] has no key 'lag'; valid: delay_periods, leg_force_limit_N"),
    ("[sensor]\nkind = \"magic\"\n", r"\[sensor\] kind = 'magic' is not one of ideal"),
    ("[hardware\n", "is not valid TOML"),
])
def test_a_malformed_hardware_file_is_named(tmp_path, text, match) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(HardwareFileError, match=match):
        load_hardware(str(f))


def test_bad_hardware_is_named() -> None:
    with pytest.raises(UnknownNameError, match="unknown hardware profile 'perfect'; valid: ideal, delay, industrial, budget"):
        RunSpec(hardware="perfect").validate()
    with pytest.raises(ParameterError, match="the sensor must have reset"):
        Hardware(name="x", sensor=object())
    with pytest.raises(ParameterError, match=r"computation delay must be an integer in \[1, 100\]"):
        ComputationDelay(0)
    with pytest.raises(ParameterError, match="hardware name must be a word of at most 64"):
        Hardware(name="../up")
