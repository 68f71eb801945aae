"""Two hardware parts written as a user would, each one file outside the package (``examples/hardware/``): an
encoder with backlash and a DC-motor actuator stage. Each is held to its own reference and runs everywhere a
shipped part goes: ``vgt7sim run --hardware``, a mismatch study with a hardware factor, and ``vgt7sim analyze``."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from vgt7sim import ClosedLoop, RunSpec, load_hardware, plan_run, run, summarize
from vgt7sim.analysis.stability import analyze
from vgt7sim.errors import HardwareFileError, ParameterError
from vgt7sim.hardware import ActuatorChain, ActuatorStage, ForceLag, Hardware
from vgt7sim.params import Params
from vgt7sim.sim.plant import Plant
from vgt7sim.studies.factors import factor

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "hardware"
BACKLASH, DC_MOTOR = EXAMPLES / "backlash.toml", EXAMPLES / "dc_motor.toml"


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vgt7sim", *args], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "MUJOCO_GL": "egl"}, timeout=300)


# ----------------------------------------------------------------------------- the backlash encoder
def _play_reference(q: np.ndarray, width: np.ndarray, res: np.ndarray) -> np.ndarray:
    """Brute force, joint by joint and sample by sample: the scale moves only when the joint pushes it from one
    side of the play or the other; the reading is the scale in whole counts."""
    out = np.empty_like(q)
    for j in range(q.shape[1]):
        scale = q[0, j]
        for k in range(q.shape[0]):
            if q[k, j] > scale + width[j] / 2:  # pushed up from the lower edge
                scale = q[k, j] - width[j] / 2
            elif q[k, j] < scale - width[j] / 2:  # pushed down from the upper edge
                scale = q[k, j] + width[j] / 2
            out[k, j] = round(scale / res[j]) * res[j]
    return out


@pytest.mark.parametrize("dead_band", [0.0, 1.0, 2.5])
def test_the_backlash_reading_equals_a_brute_force_play(dead_band) -> None:
    sensor = load_hardware(BACKLASH).sensor
    sensor = type(sensor)(resolution=sensor.resolution, dead_band_counts=dead_band)
    rng = np.random.default_rng(3)
    res = sensor.resolution
    q = np.cumsum(rng.normal(0.0, 0.7, (4000, 7)) * res, axis=0) + 0.3  # a random walk of about a count a step
    sensor.reset(rng)
    got = np.array([sensor.measure(k * 1e-3, q[k], np.zeros(7))[0] for k in range(len(q))])
    want = _play_reference(q, dead_band * res, res)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * res.max())
    if dead_band:  # a reversal smaller than the dead band is never seen
        sensor.reset(rng)
        wiggle = 0.3 + 0.4 * dead_band * res * np.sin(np.arange(200)[:, None] * 0.3)
        readings = np.array([sensor.measure(k * 1e-3, wiggle[k], np.zeros(7))[0] for k in range(200)])
        assert (readings == readings[0]).all()


def test_the_backlash_part_runs_is_named_by_analyze_and_keeps_under_a_factor(tmp_path) -> None:
    hw = load_hardware(BACKLASH)
    assert type(hw.sensor).__name__ == "BacklashEncoder"
    info = hw.info()
    assert info.sensor.kind == "backlash-encoders" and info.sensor.dead_band_counts == 1.0  # its own field reaches
    assert info.velocity == "difference" and info.resolution[0] == 1e-7  # the fields it shares with encoders
    report = analyze(RunSpec(case=2, controller="dob-hw", forces=True, hardware=str(BACKLASH)))
    assert report.stable is None and "backlash-encoders has no linear model" in report.verdict()
    # a hardware factor changes the part's field, never the part
    coarse = factor("encoder_resolution")(hw, 1.0)
    assert type(coarse.sensor).__name__ == "BacklashEncoder" and coarse.sensor.resolution[0] == 1e-6
    assert coarse.sensor.resolution[6] == hw.sensor.resolution[6]
    delayed = factor("computation_delay")(hw, 2)
    assert delayed.sensor is hw.sensor and delayed.info().delay_periods == 2
    # the CLI, from another folder (the part's file is found beside the hardware file)
    proc = _cli("run", "--case", "2", "--controller", "dob-hw", "--forces", "--hardware", str(BACKLASH),
                "--duration", "0.3", "--no-figures", "--out", str(tmp_path / "runs"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(next((tmp_path / "runs").glob("*/summary.json")).read_text())
    assert summary["hardware"]["sensor"].startswith("BacklashEncoder(")
    assert 0 < summary["max_error_mm"] < 0.1
    proc = _cli("analyze", "--controller", "dob-hw", "--hardware", str(BACKLASH), cwd=tmp_path)
    assert proc.returncode == 0 and "no linear model" in proc.stdout and "Traceback" not in proc.stderr


def test_a_mismatch_study_keeps_the_users_parts(tmp_path) -> None:
    for hw in (BACKLASH, DC_MOTOR):
        out = tmp_path / hw.stem
        proc = _cli("mismatch", "--factor", "computation_delay", "--levels", "1,2", "--case", "2", "--controllers",
                    "dob-hw", "--forces", "--hardware", str(hw), "--duration", "0.2", "--out", str(out), cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        rows = json.loads((out / "results.json").read_text())["rows"]
        assert [r["status"] for r in rows] == ["ok", "ok"], rows
        # level 1 is the file's own delay: the trial is the user's hardware as it is (its part ran), level 2 another
        direct = summarize(run(RunSpec(case=2, controller="dob-hw", forces=True, hardware=str(hw), duration=0.2)))
        by_level = {r["level_computation_delay"]: r["max_error_mm"] for r in rows}
        assert by_level[1.0] == direct["max_error_mm"] != by_level[2.0]


# ----------------------------------------------------------------------------- the DC motor
DRIVE_MOTOR = ('[hardware]\nname = "motor"\n[drive]\nleg_reflected_inertia_kg = 0.5\nleg_lead_mm = 5.0\n'
               "twist_gear = 50.0\nmotor_torque_constant_NmA = 0.05\nmotor_resistance_ohm = 1.0\n"
               "motor_supply_voltage_V = 3.0\n")


@pytest.mark.parametrize("which", ["the example's DcMotor", "the [drive] section's DriveMotor"])
def test_the_dc_motor_force_follows_its_torque_speed_line_at_every_sub_step(which, tmp_path) -> None:
    """A command far beyond the motor's limits, held: at every sub-step MuJoCo applies ``clip(command, F_min(v),
    F_max(v))`` at the joints' true speed there. The reference steps MuJoCo itself, sub-step by sub-step, with the
    formula written out; the plant with the stage must give the same states and the same mean force. Both motors:
    the user's part of the example, and the one a hardware file's ``[drive]`` builds."""
    if which.startswith("the example"):
        motor = next(s for s in load_hardware(DC_MOTOR).stages if type(s).__name__ == "DcMotor")
    else:
        (tmp_path / "motor.toml").write_text(DRIVE_MOTOR)
        motor = next(s for s in load_hardware(str(tmp_path / "motor.toml")).stages if type(s).__name__ == "DriveMotor")
    info = motor.describe()
    kf, ke = np.array(info.force_constant), np.array(info.back_emf)
    volts, ohm = info.supply_voltage_V, info.resistance_ohm
    hw = Hardware(name="motor", actuator=ActuatorChain((motor,)))
    params = Params.nominal()
    attrs = [{} for _ in range(7)]
    plant, ref = Plant(params, actuators=attrs), Plant(params, actuators=attrs)
    command = np.array([400.0, -400.0, 300.0, -300.0, 400.0, 250.0, 20.0])
    substep = hw.actuator.substep
    m, d = ref.model, ref.data
    n = ref.settings.substeps
    bound = False
    for _ in range(30):
        plant.step(command, substep=substep)
        forces = []
        for _ in range(n):
            v = d.qvel[ref._act_v]
            lo, hi = -kf * (volts + ke * v) / ohm, kf * (volts - ke * v) / ohm
            d.ctrl[:] = np.minimum(np.maximum(command, lo), hi)
            bound |= bool((d.ctrl != command).any())
            mujoco.mj_step(m, d, 1)
            np.testing.assert_array_equal(d.actuator_force, d.ctrl)  # MuJoCo applies what the motor gives
            forces.append(d.actuator_force.copy())
        np.testing.assert_array_equal(plant.data.qvel, d.qvel)  # the same states, bit for bit
        np.testing.assert_allclose(plant.applied_force, np.mean(forces, axis=0), rtol=1e-15, atol=1e-12)
        assert plant.at_limit.all()  # every joint's command is beyond its line
    assert bound
    # the limit falls with speed: the legs moved, and their force is below the stall force
    assert (np.abs(plant.applied_force[:6]) < info.stall_force()[:6]).all()


def test_the_dc_motor_runs_tells_the_controller_and_is_analysed(tmp_path) -> None:
    hw = load_hardware(DC_MOTOR)
    told = hw.info().part("dc-motor")
    assert told.supply_voltage_V == 3.0 and told.force_constant[0] == pytest.approx(2 * math.pi / 5e-3 * 0.05)
    report = analyze(RunSpec(case=2, controller="dob-hw", forces=True, hardware=str(DC_MOTOR)))
    assert report.stable is True  # below its limits the motor is the identity
    s = summarize(run(RunSpec(case=2, controller="dob-hw", forces=True, hardware=str(DC_MOTOR), duration=0.6)))
    assert 0 < s["max_error_mm"] < 0.1 and s["hardware"]["actuator"].count("DcMotor(") == 1


# ----------------------------------------------------------------------------- the contract
class _PassOn(ActuatorStage):
    """A stage that acts in every sub-step and passes its command on (forces the plant's sub-step path)."""

    acts = "substep"

    def apply(self, t, command, q, qd):
        return command


def test_the_sub_step_path_records_what_the_closed_form_does() -> None:
    """The plant's generic recording (MuJoCo's actuator_force, sub-step by sub-step) against its closed form for the
    limits and the lag: the same run, bit for bit."""
    ind = load_hardware("industrial")
    slow = ind.with_part(None, _PassOn(), at=1)
    a, b = (summarize(run(RunSpec(case=2, controller="dob-hw", forces=True, hardware=h, duration=0.4)))
            for h in (ind, slow.renamed("industrial")))
    assert a["max_error_mm"] == b["max_error_mm"] and a["rms_error_mm"] == b["rms_error_mm"]
    assert a["hardware"]["limit_fraction"] == b["hardware"]["limit_fraction"]


def test_a_stage_sees_the_true_joints_and_a_two_argument_one_still_runs() -> None:
    seen = []

    class Watch(ActuatorStage):
        def apply(self, t, command, q, qd):
            seen.append((q.copy(), qd.copy()))
            return command

    class Old:
        def reset(self):
            pass

        def apply(self, t, command):
            return command

    spec = RunSpec(case=2, controller="cfc", hardware=Hardware(name="w", actuator=ActuatorChain((Watch(), Old()))),
                   duration=0.01)
    loop = ClosedLoop(spec, plan_run(spec))
    q0 = loop.plant.q
    loop.advance()
    np.testing.assert_array_equal(seen[0][0], q0)


def test_an_attribute_the_plant_cannot_record_is_refused() -> None:
    class Stiff(ActuatorStage):
        acts = "substep"

        def mjcf_attributes(self):
            return [{"gear": "2"}] * 7

    with pytest.raises(ParameterError, match="sets the MJCF attribute 'gear', whose applied force the plant cannot "
                                             "record"):
        Hardware(name="g", actuator=Stiff()).mjcf_attributes()
    with pytest.raises(ParameterError, match="cannot follow"):
        ActuatorChain((ForceLag(300.0), type("P", (ActuatorStage,), {})()))


def test_a_users_part_file_is_checked(tmp_path) -> None:
    (tmp_path / "p.py").write_text("class NotASensor:\n    pass\n")
    (tmp_path / "a.toml").write_text('[sensor]\nkind = "p.py:NotASensor"\n')
    with pytest.raises(HardwareFileError, match="NotASensor is not a sensor"):
        load_hardware(str(tmp_path / "a.toml"))
    (tmp_path / "b.toml").write_text(f'[sensor]\nkind = "{BACKLASH.parent / "backlash_encoder.py"}:BacklashEncoder"\n'
                                     'dead_band_counts = "wide"\n')
    with pytest.raises(HardwareFileError, match="option dead_band_counts must be float"):
        load_hardware(str(tmp_path / "b.toml"))
    (tmp_path / "c.toml").write_text(f'[sensor]\nkind = "{BACKLASH.parent / "backlash_encoder.py"}:BacklashEncoder"\n'
                                     'play = 1.0\n')
    with pytest.raises(HardwareFileError, match="has no option 'play'; valid: resolution"):
        load_hardware(str(tmp_path / "c.toml"))


def test_a_controller_that_clips_is_reported_apart_from_the_plants_limit() -> None:
    """The controller is told +-50 N and clips its command there; the robot's drives reach 200 N: the summary says
    the command sat at its limit in every period and the plant's limit never bound."""
    from vgt7sim import Action, Diagnostic, Option  # noqa: F401
    from vgt7sim.control.cfc import ComputedForceControl
    from vgt7sim.hardware import ForceLimit

    class Clips(ComputedForceControl):
        name = "clips"

        def step(self, obs):
            limit = np.asarray(self.setup.hardware.force_limit)
            a = super().step(obs)
            push = np.where(np.arange(7) < 6, 1e4, 0.0)  # far beyond any limit on the legs
            return Action(force=np.clip(a.force + push, -limit, limit), diagnostics=a.diagnostics)

    plant_hw = Hardware(name="strong", actuator=ActuatorChain((ForceLimit(np.array([200.0] * 6 + [20.0])),)))
    told = Hardware(name="strong", actuator=ActuatorChain((ForceLimit(np.array([50.0] * 6 + [20.0])),)))
    s = summarize(run(RunSpec(case=2, controller=Clips, hardware=plant_hw, controller_hardware=told,
                              duration=0.02)))
    hw = s["hardware"]
    assert hw["command_clip_fraction_any"] == 1.0 and hw["command_clip_fraction"][:6] == [1.0] * 6
    assert hw["command_clip_fraction"][6] == 0.0
    assert hw["limit_fraction_any"] == 0.0
    assert hw["max_leg_force_cmd_N"] == pytest.approx(50.0)
