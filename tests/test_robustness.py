"""What a hostile tester types, round 4: names that would escape the output folder, a controller that writes into
its observation, damaged files (run directories, calibrations, devices, FIFOs, huge files), values past what the
design can take, studies that would clip or run for ever, users' parts that misbehave, and Ctrl-C where it used to
be swallowed. Each CLI case is one line on stderr naming the bad value, exit code 2, no traceback, and nothing
written: not next to the inputs, not into --out, and nowhere outside it."""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from conftest import cli_error

from vgt7sim import Option, ParameterError, RunSpec, run, summarize
from vgt7sim.cli import main
from vgt7sim.errors import ControllerError, Interrupts
from vgt7sim.output.run_dir import write_run

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["--case", "1", "--duration", "0.02", "--no-figures"]
BACKLASH = ROOT / "examples" / "hardware" / "backlash_encoder.py"

PARTS = '''
import numpy as np
from vgt7sim import Action, Option, Task, case_study
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.hardware import ActuatorStage, Sensor
from vgt7sim.tasks.case_task import CaseTask


def _named(name):
    return type("Ctl", (ComputedForceControl,), {"name": name})


EvilCtl = _named("../../evil")
AbsCtl = _named("/tmp/abs_ctl")
LongCtl = _named("x" * 100)
IntCtl = _named(42)


class EvilTask(CaseTask):
    name = "../../evil"
    def __init__(self):
        super().__init__(1)


class AbsTask(CaseTask):
    name = "/tmp/abs_task"
    def __init__(self):
        super().__init__(1)


class EvilLabel(CaseTask):
    name = "fine"
    def __init__(self):
        super().__init__(1)
    def label(self, controller, forces):
        return "../up_" + controller


class WritesQ(ComputedForceControl):
    name = "writesq"
    def step(self, obs):
        obs.q[:] += 1e-5
        return super().step(obs)


class WritesQd(ComputedForceControl):
    name = "writesqd"
    def step(self, obs):
        obs.qd[0] = 0.0
        return super().step(obs)


class Complex(ComputedForceControl):
    name = "complex"
    def step(self, obs):
        a = super().step(obs)
        return Action(force=a.force + 0j)


class BadDefault(ComputedForceControl):
    name = "baddefault"
    options = {"gain": Option("high", (float,), "", "")}


class StageAsSensor(Sensor):
    def measure(self, t, q, qd):
        return q, qd


class Gear(ActuatorStage):
    acts = "substep"
    def mjcf_attributes(self):
        return [{"gear": "2"}] * 7


class Sometimes(ActuatorStage):
    acts = "sometimes"


class Raises(ActuatorStage):
    def __init__(self):
        raise RuntimeError("no motor here")


class ApplyRaises(ActuatorStage):
    def apply(self, t, command, q, qd):
        raise ZeroDivisionError("stage broke")


class SubstepRaises(ActuatorStage):
    acts = "substep"
    def apply(self, t, command, q, qd):
        raise OverflowError("current loop")


class MeasureRaises(Sensor):
    def measure(self, t, q, qd):
        raise KeyError("no count")


class MeasureShort(Sensor):
    def measure(self, t, q, qd):
        return q[:3], qd


class BadLinear(Sensor):
    def measure(self, t, q, qd):
        return q, qd
    def describe(self):
        from vgt7sim import PartInfo

        class Info(PartInfo):
            kind = "badlinear"
            role = "sensor"
            def linearize(self, period, substeps):
                return [1, 2, 3]
        return Info()
'''


def _study(body: str, **study) -> str:
    head = {"kind": '"sweep"', "case": "1", "controllers": '["cfc"]', "duration": "0.02", **study}
    return "[study]\n" + "".join(f"{k} = {v}\n" for k, v in head.items()) + body


MC = '[montecarlo]\nsamples = 2\n[montecarlo.factors.friction]\n'
FILES = {
    "parts4.py": PARTS,
    "evil_hw.toml": '[hardware]\nname = "../up"\n',
    "shipped_name.toml": '[hardware]\nname = "budget"\n[actuator]\ndelay_periods = 1\n',
    "industrial.toml": "[actuator]\ndelay_periods = 2\n",
    "delay1000.toml": "[actuator]\ndelay_periods = 1000\n",
    "coarse.toml": '[hardware]\nname = "coarse"\n[sensor]\nleg_resolution_um = 10000\n',
    "stage_missing.toml": '[[actuator.stage]]\nkind = "nowhere.py:X"\n',
    "stage_noclass.toml": '[[actuator.stage]]\nkind = "parts4.py:Nothing"\n',
    "stage_sensor.toml": '[[actuator.stage]]\nkind = "parts4.py:StageAsSensor"\n',
    "stage_gear.toml": '[[actuator.stage]]\nkind = "parts4.py:Gear"\n',
    "stage_sometimes.toml": '[[actuator.stage]]\nkind = "parts4.py:Sometimes"\n',
    "stage_raises.toml": '[[actuator.stage]]\nkind = "parts4.py:Raises"\n',
    "apply_raises.toml": '[[actuator.stage]]\nkind = "parts4.py:ApplyRaises"\n',
    "substep_raises.toml": '[[actuator.stage]]\nkind = "parts4.py:SubstepRaises"\n',
    "measure_raises.toml": '[sensor]\nkind = "parts4.py:MeasureRaises"\n',
    "measure_short.toml": '[sensor]\nkind = "parts4.py:MeasureShort"\n',
    "bad_linear.toml": '[sensor]\nkind = "parts4.py:BadLinear"\n',
    "sensor_option.toml": f'[sensor]\nkind = "{BACKLASH}:BacklashEncoder"\nplay = 2.0\n',
    "sensor_option_type.toml": f'[sensor]\nkind = "{BACKLASH}:BacklashEncoder"\ndead_band_counts = "wide"\n',
    "study_abs.toml": _study('[sweep]\nfactor = "friction"\nlevels = [0]\n', name='"/abs"'),
    "study_hidden.toml": _study('[sweep]\nfactor = "friction"\nlevels = [0]\n', name='".hidden"'),
    "study_range.toml": _study('[sweep]\nfactor = "friction"\nlevels = [0, 1000]\n'),
    "study_long.toml": _study('[sweep]\nfactor = "friction"\nlevels = [0]\n', duration="1e9"),
    "mc_normal.toml": _study(MC + "distribution = \"normal\"\nmean = 0\nstd = 50\n", kind='"montecarlo"'),
    "mc_uniform.toml": _study(MC + "distribution = \"uniform\"\nlow = -200\nhigh = 0\n", kind='"montecarlo"'),
    "cal_trunc.toml": 'format = "vgt7sim-calibration/1"\n\n[model]\nb1 = 0.075\n',
    "cal_huge.toml": 'format = "vgt7sim-calibration/1"\n[model]\nb1 = 1e9\nd1 = 0.1\nb2 = 0.1\nd2 = 0.1\nh1 = 0.1\n'
                     "encoder_offset = [0, 0, 0, 0, 0, 0, 0]\n",
}


def _damage(run_dir: Path, name: str, how) -> Path:
    d = shutil.copytree(run_dir, run_dir.parent / name)
    if how[0] == "series":
        with np.load(d / "timeseries.npz") as z:
            series = {k: z[k] for k in z.files}
        how[1](series)
        np.savez(d / "timeseries.npz", **series)
    else:
        summary = json.loads((d / "summary.json").read_text())
        how[1](summary)
        (d / "summary.json").write_text(json.dumps(summary))
    return d


def _nan_t(s):
    s["t"][3] = np.nan


def _reversed_t(s):
    s["t"][:] = s["t"][::-1]


def _short_qpos(s):
    s["qpos"] = s["qpos"][:, :14]


def _nan_qpos(s):
    s["qpos"][5, 2] = np.inf


def _overlay_kind(s):
    s["overlay"] = {"sparkles": []}


def _overlay_key(s):
    s["overlay"] = {"boxes": [{"centre": [0, 0, 0], "rotation": np.eye(3).tolist(), "rgba": [1, 0, 0, 1]}]}


def _overlay_nan(s):
    s["overlay"] = {"lines": [{"points": [[0, 0, 0], [0, 0, float("nan")]], "rgba": [1, 0, 0, 1], "width": 2.0}]}


@pytest.fixture(scope="module")
def places(tmp_path_factory):
    base = tmp_path_factory.mktemp("robust")
    for name, text in FILES.items():
        (base / name).write_text(text)
    os.mkfifo(base / "fifo.toml")
    os.symlink("/dev/zero", base / "zero.toml")
    with open(base / "huge.toml", "wb") as f:
        f.truncate(17 * 2**20)
    (base / "caldir.json").mkdir()
    good = write_run(run(RunSpec(case=1, duration=0.05)), base / "run", figures=False)
    for name, how in {"nan_t": ("series", _nan_t), "reversed_t": ("series", _reversed_t),
                      "short_qpos": ("series", _short_qpos), "nan_qpos": ("series", _nan_qpos),
                      "overlay_kind": ("summary", _overlay_kind), "overlay_key": ("summary", _overlay_key),
                      "overlay_nan": ("summary", _overlay_nan)}.items():
        _damage(good, name, how)
    return base


P = "{tmp}/parts4.py"
CASES = [
    # names that would escape the output folder
    (["run", *SHORT, "--controller", f"{P}:EvilCtl"], "controller name must be a word of at most 64 letters"),
    (["run", *SHORT, "--controller", f"{P}:AbsCtl"], "got '/tmp/abs_ctl'"),
    (["run", *SHORT, "--controller", f"{P}:LongCtl"], "controller name must be a word of at most 64"),
    (["run", *SHORT, "--controller", f"{P}:IntCtl"], "name must be a string, got 42"),
    (["run", "--task", f"{P}:EvilTask", "--duration", "0.02", "--no-figures"], "name must be a word of at most 64"),
    (["run", "--task", f"{P}:AbsTask", "--duration", "0.02", "--no-figures"], "got '/tmp/abs_task'"),
    (["run", "--task", f"{P}:EvilLabel", "--duration", "0.02", "--no-figures"],
     "the run (task fine's label()): name must be a word"),
    (["run", *SHORT, "--hardware", "{tmp}/evil_hw.toml"], "hardware name must be a word of at most 64"),
    (["run", *SHORT, "--hardware", "{tmp}/shipped_name.toml"], "its name 'budget' is a shipped profile's"),
    (["run", *SHORT, "--hardware", "{tmp}/industrial.toml"], "its name 'industrial' is a shipped profile's"),
    (["mismatch", "{tmp}/study_abs.toml"], "name must be a word of at most 64 letters, digits, '-', '_', spaces"),
    (["mismatch", "{tmp}/study_hidden.toml"], "not starting with '.' (it names a file), got '.hidden'"),
    # a controller that writes into its observation
    (["run", "--case", "2", "--duration", "0.02", "--no-figures", "--hardware", "industrial", "--controller",
      f"{P}:WritesQ"], "controller writesq raised ValueError at t = 0.000000 s: output array is read-only"),
    (["run", *SHORT, "--controller", f"{P}:WritesQd"], "assignment destination is read-only"),
    # damaged files
    (["run", *SHORT, "--model-params", "{tmp}/cal_trunc.toml"], "[model] lacks d1, b2, d2, h1, encoder_offset"),
    (["run", *SHORT, "--model-params", "{tmp}/cal_huge.toml"], "b1 must be a number in [-inf, 10.0], got 1000000000.0"),
    (["run", *SHORT, "--hardware", "{tmp}/zero.toml"], "is not a regular file (a device, a FIFO or a socket)"),
    (["run", *SHORT, "--hardware", "{tmp}/fifo.toml"], "is not a regular file"),
    (["run", *SHORT, "--hardware", "{tmp}/huge.toml"], "is larger than 16 MiB"),
    (["run", "--task", "{tmp}/fifo.toml"], "task file {tmp}/fifo.toml is not a regular file"),
    (["run", "--task", "{tmp}/zero.toml"], "is not a regular file"),
    (["mismatch", "{tmp}/fifo.toml"], "study file {tmp}/fifo.toml is not a regular file"),
    (["run", *SHORT, "--model-params", "{tmp}/zero.toml"], "is not a regular file"),
    (["render", "{tmp}/nan_t", "--still", "0.01"], "t must be finite times in increasing order"),
    (["render", "{tmp}/reversed_t", "--still", "0.01"], "t must be finite times in increasing order"),
    (["render", "{tmp}/short_qpos", "--still", "0.01"], "qpos has shape (51, 14), expected (51, 15)"),
    (["render", "{tmp}/nan_qpos", "--still", "0.01"], "qpos holds non-finite or non-numeric values"),
    (["render", "{tmp}/overlay_kind", "--still", "0.01"], "overlay has an unknown kind 'sparkles'; known: boxes"),
    (["render", "{tmp}/overlay_key", "--still", "0.01"], "overlay boxes[0] must hold exactly centre, rotation, "
                                                         "half_sizes, rgba"),
    (["render", "{tmp}/overlay_nan", "--still", "0.01"], "overlay lines[0].points holds non-finite numbers"),
    (["export", "{tmp}/short_qpos", "--rerun", "{tmp}/x.rrd"], "qpos has shape (51, 14)"),
    (["export", "{tmp}/nan_t", "--rerun", "{tmp}/x.rrd"], "t must be finite times in increasing order"),
    # values past what the design takes, refused before the work
    (["run", *SHORT, "--timestep", "1e-9"], "PlantSettings.timestep = 1e-09 s must be >= 1e-06 s"),
    (["run", *SHORT, "--timestep", "5e-7"], "must be >= 1e-06 s"),
    (["run", "--case", "2", "--duration", "0.02", "--no-figures", "--controller", "dob", "--option",
      "natural_frequency_hz=1e9"], "option natural_frequency_hz = 1e+09 Hz is too fast for the control rate"),
    (["analyze", "--controller", "dob", "--option", "natural_frequency_hz=1e9"], "is too fast for the control rate"),
    (["analyze", "--controller", "dob-hw", "--option", "acceleration_noise=1e300"],
     "option acceleration_noise must be in [1e-06, 1e+06], got 1e+300"),
    (["analyze", "--controller", "dob-hw", "--option", "noise_floor=1.0"], "option noise_floor must be in [1e-12, 0.01]"),
    (["analyze", "--controller", "dob-hw", "--option", "disturbance_drift=1e-30"], "disturbance_drift must be in"),
    (["run", *SHORT, "--hardware", "{tmp}/delay1000.toml"], "delay_periods must be an integer in [0, 100], got 1000"),
    (["analyze", "--controller", "dob-hw", "--hardware", "{tmp}/delay1000.toml"], "delay_periods must be an integer in "
                                                                                 "[0, 100]"),
    (["calibrate", "--hardware", "{tmp}/coarse.toml", "--out", "{tmp}/c.toml"],
     "encoders whose counts of 10000 um read the legs to +-2.89e+03 um makes this fit meaningless"),
    (["calibrate", "--out", "{tmp}/caldir.toml"], "cannot write {tmp}/caldir.json: it is a directory"),
    (["calibrate", "--poses", "3000", "--out", "{tmp}/c.toml"], "poses must be an integer in [1, 2000] (at most the 2000 "
                                                               "candidate poses they are chosen from), got 3000"),
    (["run", *SHORT, "--out", "/proc/vgt7sim_x"], "cannot create the results directory /proc/vgt7sim_x: /proc does not "
                                                  "accept a new directory there"),
    # studies refused, naming the key, before the first trial
    (["mismatch", "{tmp}/study_range.toml"], "level 1000.0 of friction is outside [-100, 300] %"),
    (["mismatch", "{tmp}/study_long.toml"], "duration 1e+09 s is longer than the path of case1"),
    (["mismatch", "{tmp}/mc_normal.toml"], "friction: the normal (mean 0, std 50: its draws reach [-200, 200] to 4 std) "
                                           "reaches outside the factor's range [-100, 300] %"),
    (["mismatch", "{tmp}/mc_uniform.toml"], "friction: the uniform [-200, 0] reaches outside the factor's range"),
    (["mismatch", "--factor", "friction", "--levels", "500", "--duration", "0.02"], "level 500.0 of friction is outside"),
    (["mismatch", "--factor", "friction", "--levels", "0", "--duration", "1e9"], "duration 1e+09 s is longer than the "
                                                                                 "path"),
    # users' code and parts that misbehave
    (["run", *SHORT, "--controller", f"{P}:Complex"], "returned a force that is not real numbers"),
    (["run", *SHORT, "--controller", f"{P}:BadDefault"], "option gain must be float, got 'high' (str) (its declared "
                                                         "default)"),
    (["run", *SHORT, "--hardware", "{tmp}/stage_missing.toml"], "does not exist"),
    (["run", *SHORT, "--hardware", "{tmp}/stage_noclass.toml"], "has no class 'Nothing'"),
    (["run", *SHORT, "--hardware", "{tmp}/stage_sensor.toml"], "StageAsSensor is not an actuator stage: it must have "
                                                               "reset and apply"),
    (["run", *SHORT, "--hardware", "{tmp}/stage_gear.toml"], "sets the MJCF attribute 'gear', whose applied force the "
                                                             "plant cannot record"),
    (["run", *SHORT, "--hardware", "{tmp}/stage_sometimes.toml"], "acts must be 'period' or 'substep', got 'sometimes'"),
    (["run", *SHORT, "--hardware", "{tmp}/stage_raises.toml"], "Raises(**options) raised RuntimeError: no motor here"),
    (["run", *SHORT, "--hardware", "{tmp}/sensor_option.toml"], "has no option 'play'; valid: resolution"),
    (["run", *SHORT, "--hardware", "{tmp}/apply_raises.toml"], "actuator stage ApplyRaises raised ZeroDivisionError at t = "
                                                               "0.000000 s: stage broke"),
    (["run", *SHORT, "--hardware", "{tmp}/substep_raises.toml"], "raised OverflowError in the sub-step at t = 0.000000 s"),
    (["run", *SHORT, "--hardware", "{tmp}/measure_raises.toml"], "sensor MeasureRaises raised KeyError at t = 0.000000 s"),
    (["run", *SHORT, "--hardware", "{tmp}/measure_short.toml"], "sensor MeasureShort measured q of shape (3,)"),
    (["run", *SHORT, "--hardware", "{tmp}/bad_linear.toml"], "hardware part badlinear: linearize() must return 7 "
                                                             "LinearJoint"),
    (["run", *SHORT, "--hardware", "{tmp}/sensor_option_type.toml"],
     "option dead_band_counts must be float [counts], got 'wide'"),
]


def _listing(base: Path) -> list[str]:
    return sorted(str(p.relative_to(base)) for p in base.rglob("*"))


@pytest.mark.parametrize(("argv", "expected"), CASES, ids=[" ".join(a)[:70] for a, _ in CASES])
def test_hostile_input_is_one_line_exit_2_and_writes_nothing(places, tmp_path, capsys, argv, expected) -> None:
    out = tmp_path / "out"
    argv = [a.replace("{tmp}", str(places)) for a in argv]
    if argv[0] in ("run", "mismatch") and "--out" not in argv:
        argv += ["--out", str(out)]
    expected = expected.replace("{tmp}", str(places))
    before = _listing(places)
    outside = sorted(p.name for p in tmp_path.parent.iterdir())
    line = cli_error(main, argv, capsys)
    assert expected in line, line
    assert _listing(places) == before  # nothing written next to the inputs
    assert not out.exists() or not any(out.rglob("*")), _listing(out)  # nor into --out
    assert sorted(p.name for p in tmp_path.parent.iterdir()) == outside  # nor beside it
    assert not Path("/tmp/abs_ctl").exists() and not Path("/tmp/abs_task").exists()


def test_sixty_cases_across_the_classes() -> None:
    assert len(CASES) >= 60


# ----------------------------------------------------------------------------- the observation is read-only
class _WritesEverything:
    """A controller that tries to write into every array of its observation, once each, then runs CFC."""

    def __init__(self, inner) -> None:
        self.inner, self.errors = inner, []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def step(self, obs):
        for field in ("q", "qd", "q_des", "qd_des", "qdd_des", "r_des"):
            try:
                getattr(obs, field)[0] += 1.0
            except ValueError as exc:
                self.errors.append((field, str(exc)))
        return self.inner.step(obs)


def test_no_controller_can_write_into_its_observation_and_the_next_run_is_unchanged(places) -> None:
    from vgt7sim import ClosedLoop, plan_run

    spec = RunSpec(case=2, controller="cfc", forces=True, hardware="industrial", duration=0.05)
    reference = summarize(run(spec))
    loop = ClosedLoop(spec, plan_run(spec))
    writer = _WritesEverything(loop.controller)
    for _ in range(5):
        loop.advance(writer)
    assert [f for f, _ in writer.errors] == ["q", "qd", "q_des", "qd_des", "qdd_des", "r_des"] * 5
    assert all("read-only" in m for _, m in writer.errors)
    again = summarize(run(spec))
    assert again["max_error_mm"] == reference["max_error_mm"] and again["rms_error_mm"] == reference["rms_error_mm"]
    with pytest.raises(ControllerError, match="read-only"):
        run(RunSpec(case=2, controller=f"{places / 'parts4.py'}:WritesQ", hardware="industrial", duration=0.02))


# ----------------------------------------------------------------------------- the Python API
def test_bad_values_in_python_are_named() -> None:
    with pytest.raises(ParameterError, match=r"path must be the name of a path file .* got 5"):
        RunSpec(path=5).validate()
    with pytest.raises(ParameterError, match="task must be a task's name"):
        RunSpec(task=3.5).validate()


def test_setup_options_hold_the_declared_defaults() -> None:
    from vgt7sim import DynamicsModel, Params
    from vgt7sim.sim.spec import make_controller

    seen = {}

    class Peek:
        name = "peek"
        diagnostics: ClassVar[dict] = {}
        options: ClassVar[dict] = {"gain": Option(2.5, (float,), "", ""),
                                   "mode": Option(None, (str,), "", "", nullable=True)}

        def __init__(self, model, period, setup):
            seen.update(setup.options)

        def reset(self):
            pass

        def step(self, obs):
            raise AssertionError

    make_controller(RunSpec(case=2, controller=Peek), DynamicsModel(Params.nominal()), np.random.default_rng(0))
    assert seen == {"gain": 2.5, "mode": None}  # every declared option, the defaults filled in


# ----------------------------------------------------------------------------- users' files import their neighbours
HELPER_CONTROLLER = '''
from helpers_beside import GAIN
from vgt7sim.control.cfc import ComputedForceControl

class Helped(ComputedForceControl):
    name = "helped"
    def __init__(self, model, period, setup):
        super().__init__(model, period, setup)
        assert GAIN == 1.0
'''


def test_a_users_file_imports_the_modules_beside_it_here_and_in_workers(tmp_path) -> None:
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "helpers_beside.py").write_text("GAIN = 1.0\n")
    (folder / "ctl.py").write_text(HELPER_CONTROLLER)
    (folder / "hw.toml").write_text('[hardware]\nname = "mine"\n[sensor]\nkind = "sensor_beside.py:Beside"\n')
    (folder / "sensor_beside.py").write_text("from helpers_beside import GAIN\nfrom vgt7sim.hardware import Encoders\n"
                                             "class Beside(Encoders):\n    pass\n")
    s = summarize(run(RunSpec(case=1, controller=f"{folder / 'ctl.py'}:Helped", hardware=str(folder / "hw.toml"),
                              duration=0.02)))
    assert s["controller"] == "helped"
    assert str(folder) not in sys.path  # only while it loads
    out = tmp_path / "study"
    assert main(["mismatch", "--factor", "friction", "--levels", "0,10", "--controllers", f"{folder / 'ctl.py'}:Helped",
                 "--hardware", str(folder / "hw.toml"), "--duration", "0.02", "--workers", "2", "--out", str(out)]) == 0
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert [r["status"] for r in rows] == ["ok", "ok"]


def test_a_studys_controller_file_is_found_beside_the_study(tmp_path) -> None:
    (tmp_path / "ctl.py").write_text(HELPER_CONTROLLER.replace("from helpers_beside import GAIN", "GAIN = 1.0"))
    sub = tmp_path / "studies"
    sub.mkdir()
    (sub / "s.toml").write_text(_study('[sweep]\nfactor = "friction"\nlevels = [0]\n',
                                       controllers='["../ctl.py:Helped"]'))
    from vgt7sim.studies.spec import load_study

    assert load_study(sub / "s.toml").controllers == (f"{sub / '../ctl.py'}:Helped",)


# ----------------------------------------------------------------------------- Ctrl-C
def test_ctrl_c_while_vgt7sim_imports_is_one_line_and_130(monkeypatch, capsys) -> None:
    import builtins

    import vgt7sim_cli

    real = builtins.__import__

    def interrupted(name, *args, **kwargs):
        if name == "vgt7sim.cli":
            raise KeyboardInterrupt
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", interrupted)
    assert vgt7sim_cli.main() == 130
    assert capsys.readouterr().err.strip() == "vgt7sim: interrupted"


def test_a_swallowed_ctrl_c_still_ends_the_command_and_writes_nothing(monkeypatch, tmp_path, capsys) -> None:
    """A Ctrl-C raised inside a compiled library's callback is printed as "Exception ignored" and swallowed: the
    command still ends with 130, and writes nothing after it."""
    import vgt7sim.cli.calibrate as cc

    real = cc.status

    def swallowed(msg):
        Interrupts.seen = True  # as the handler leaves it when the KeyboardInterrupt it raised was swallowed
        real(msg)

    monkeypatch.setattr(cc, "status", swallowed)  # the progress callback of calibrate
    out = tmp_path / "c.toml"
    assert main(["calibrate", "--poses", "20", "--validation-poses", "5", "--out", str(out)]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "vgt7sim: interrupted"
    assert not out.exists() and not out.with_suffix(".json").exists()
