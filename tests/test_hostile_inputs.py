"""What a hostile tester types, round 3: users' code that misbehaves, files that are not UTF-8, values of the wrong
type, work sized past every bound, and input that used to be accepted in silence. Each case is one line on stderr
naming the bad value, exit code 2, no traceback, and nothing written (the output place stays empty).

The cases run the CLI in this process (``vgt7sim.cli.main``); those that reach the closed loop run 20 ms of it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import cli_error

from vgt7sim.cli import main

SHORT = ["--case", "1", "--duration", "0.02", "--no-figures"]

PARTS = '''
import numpy as np
from vgt7sim import Action, Diagnostic, Task, ToolForce, case_study
from vgt7sim.control.cfc import ComputedForceControl

class InitRaises(ComputedForceControl):
    name = "initraises"
    def __init__(self, model, period, setup):
        raise ValueError("no such gain")

class StepRaises(ComputedForceControl):
    name = "stepraises"
    def step(self, obs):
        if obs.t > 0.005:
            raise IndexError("list index out of range")
        return super().step(obs)

class Exits(ComputedForceControl):
    name = "exits"
    def step(self, obs):
        raise SystemExit(3)

class BadDtype(ComputedForceControl):
    name = "baddtype"
    diagnostics = {"x": Diagnostic(dtype="complex128")}

class BadShape(ComputedForceControl):
    name = "badshape"
    diagnostics = {"x": Diagnostic(shape=(0,))}

class WrongValue(ComputedForceControl):
    name = "wrongvalue"
    diagnostics = {"x": Diagnostic(shape=(3,))}
    def step(self, obs):
        a = super().step(obs)
        return Action(force=a.force, diagnostics={"x": [1.0, 2.0]})

class Strings(ComputedForceControl):
    name = "strings"
    def step(self, obs):
        return Action(force=np.array(["a"] * 7))

class ReturnsNone(ComputedForceControl):
    name = "returnsnone"
    def step(self, obs):
        return None

class Writes(ComputedForceControl):
    name = "writes"
    def step(self, obs):
        obs.q_des[:] = 0.0
        return super().step(obs)

class StepTakesTwo(ComputedForceControl):
    name = "steptakestwo"
    def step(self, obs, extra):
        return super().step(obs)

class Hold(Task):
    name, case = "hold", 1
    path = case_study(1).path
    def force_model(self):
        return lambda t, tip, rng: ToolForce(np.zeros(3))

class PathRaises(Hold):
    name = "pathraises"
    @property
    def path(self):
        raise KeyError("centre")

class NotAPath(Hold):
    name = "notapath"
    path = "a circle"

class ForceRaises(Hold):
    name = "forceraises"
    def force_model(self):
        def f(t, tip, rng):
            raise ZeroDivisionError("division by zero")
        return f

class ForceShape(Hold):
    name = "forceshape"
    def force_model(self):
        return lambda t, tip, rng: ToolForce(np.zeros(2))

class ForceInf(Hold):
    name = "forceinf"
    def force_model(self):
        return lambda t, tip, rng: ToolForce(np.array([np.inf, 0.0, 0.0]))

class ForcePlain(Hold):
    name = "forceplain"
    def force_model(self):
        return lambda t, tip, rng: np.zeros(3)

class MetricsRaise(Hold):
    name = "metricsraise"
    def metrics(self, series):
        return series["nothing"]

class MetricsList(Hold):
    name = "metricslist"
    def metrics(self, series):
        return [1, 2]

class BadCase(Hold):
    name, case = "badcase", 7
'''


def _sweep(body: str, **study) -> str:
    head = {"kind": '"sweep"', "controllers": '["cfc"]', "duration": "0.02", **study}
    return "[study]\n" + "".join(f"{k} = {v}\n" for k, v in head.items()) + body


SWEEP_BODY = '[sweep]\nfactor = "friction"\nlevels = [0]\n'
MC = '[montecarlo]\nsamples = 2\n[montecarlo.factors.friction]\n'
FILES = {
    "parts.py": PARTS,
    "latin1.csv": "t,x,y,z\n0,0,0,0.6\n# Müller\n".encode("latin-1"),
    "latin1.toml": '[task]\nname = "Müller"\n'.encode("latin-1"),
    "latin1_study.toml": '[study]\nname = "Müller"\n'.encode("latin-1"),
    "latin1_hw.toml": '[hardware]\nname = "Müller"\n'.encode("latin-1"),
    "far.toml": "[path]\nwaypoints = [[0, 0, 0.6], [1e300, 0, 0.6]]\ndurations = [1]\n",
    "nan_t0.toml": "[path]\nt0 = nan\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [1]\n",
    "long.toml": "[path]\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [1e7]\n",
    "dur_str.toml": '[path]\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = ["1"]\n',
    "dwell.toml": "[task]\ndwell = 1e6\n",
    "thrust.toml": "[task]\n[[task.layers]]\nthickness = 5e-3\nthrust_coefficient = 1e9\n",
    "tilt.toml": "[task]\ntilt_deg = 370\n",
    "point.toml": "[task]\npoint_length = 0.01\n",
    "forces_str.toml": '[task]\nfeed_rate = "fast"\n',
    "seed_str.toml": _sweep(SWEEP_BODY, seed='"abc"'),
    "seed_float.toml": _sweep(SWEEP_BODY, seed="1.7"),
    "ctl_int.toml": _sweep(SWEEP_BODY, controllers="5"),
    "ctl_str.toml": _sweep(SWEEP_BODY, controllers='"cfc"'),
    "ctl_twice.toml": _sweep(SWEEP_BODY, controllers='["cfc", "cfc"]'),
    "dur_short.toml": _sweep(SWEEP_BODY, duration='"short"'),
    "forces_no.toml": _sweep(SWEEP_BODY, forces='"no"'),
    "name_up.toml": _sweep(SWEEP_BODY, name='"../../escape"'),
    "levels_twice.toml": _sweep('[sweep]\nfactor = "friction"\nlevels = [0, 10, 0]\n'),
    "levels_many.toml": _sweep('[sweep]\nfactor = "friction"\nlevels = "0:10:100000000"\n'),
    "samples_str.toml": _sweep('[montecarlo]\nsamples = "many"\n', kind='"montecarlo"'),
    "samples_float.toml": _sweep('[montecarlo]\nsamples = 2.9\n', kind='"montecarlo"'),
    "samples_many.toml": _sweep(MC + 'distribution = "uniform"\nlow = 0\nhigh = 1\n', kind='"montecarlo"').replace(
        "samples = 2", "samples = 100000000"),
    "no_high.toml": _sweep(MC + 'distribution = "uniform"\nlow = 0\n', kind='"montecarlo"'),
    "mean_str.toml": _sweep(MC + 'mean = "zero"\nstd = 1\n', kind='"montecarlo"'),
    "factors_list.toml": _sweep('[montecarlo]\nsamples = 2\nfactors = ["friction"]\n', kind='"montecarlo"'),
    "hw_neg.toml": "[actuator]\ndelay_periods = -2\n",
    "mixed.toml": _sweep(SWEEP_BODY) + "[montecarlo]\nsamples = 2\n",
    "hw_bool.toml": "[actuator]\ndelay_periods = true\n",
}


@pytest.fixture(scope="module")
def places(tmp_path_factory):
    base = tmp_path_factory.mktemp("hostile")
    for name, text in FILES.items():
        (base / name).write_bytes(text if isinstance(text, bytes) else text.encode())
    (base / "afile.txt").write_text("not a run\n")
    from vgt7sim import RunSpec, run, write_run

    good = write_run(run(RunSpec(case=1, duration=0.05)), base / "run", figures=False)
    write_run(run(RunSpec(case=1, duration=0.2)), base / "long_run", figures=False)
    old = base / "oldformat"
    old.mkdir()
    for f in good.iterdir():
        (old / f.name).write_bytes(f.read_bytes())
    (old / "summary.json").write_text((good / "summary.json").read_text().replace('"format_version": 2',
                                                                                  '"format_version": "1"'))
    return base


P = "{tmp}/parts.py"
CASES = [
    # users' controllers that misbehave
    (["run", *SHORT, "--controller", f"{P}:InitRaises"], "controller initraises raised ValueError in its constructor: "
                                                         "no such gain"),
    (["run", *SHORT, "--controller", f"{P}:StepRaises"], "controller stepraises raised IndexError at t = 0.006000 s: "
                                                         "list index out of range"),
    (["run", *SHORT, "--controller", f"{P}:Exits"], "controller exits raised SystemExit at t = 0.000000 s: 3"),
    (["run", *SHORT, "--controller", f"{P}:BadDtype"], "diagnostic 'x' must have a shape of positive integers and a "
                                                       "dtype of float64, int64 or bool, got shape (), dtype 'complex128'"),
    (["run", *SHORT, "--controller", f"{P}:BadShape"], "diagnostic 'x' must have a shape of positive integers"),
    (["run", *SHORT, "--controller", f"{P}:WrongValue"], "diagnostic 'x' at t = 0.000000 s must have shape (3,) "
                                                         "(float64), got [1.0, 2.0]"),
    (["run", *SHORT, "--controller", f"{P}:Strings"], "controller strings returned a force that is not real numbers at "
                                                      "t = 0.000000 s"),
    (["run", *SHORT, "--controller", f"{P}:ReturnsNone"], "controller returnsnone returned NoneType at t = 0.000000 s; "
                                                          "expected an Action"),
    (["run", *SHORT, "--controller", f"{P}:Writes"], "controller writes raised ValueError at t = 0.000000 s: "
                                                     "assignment destination is read-only"),
    (["run", *SHORT, "--controller", f"{P}:StepTakesTwo"], "its step(self, obs, extra) does not fit: expected "
                                                           "step(self, observation) -> Action"),
    (["run", *SHORT, "--controller", f"{P}:Nothing"], "has no class 'Nothing'; classes there:"),
    (["run", *SHORT, "--controller", "{tmp}/latin1.csv:X"], "controller file '{tmp}/latin1.csv' must be a Python file (.py)"),
    # users' tasks that misbehave
    (["run", "--task", f"{P}:PathRaises", "--duration", "0.02", "--no-figures"],
     "the path of task pathraises raised KeyError: 'centre'"),
    (["run", "--task", f"{P}:NotAPath", "--duration", "0.02", "--no-figures"],
     "the path of task notapath raised AttributeError"),
    (["run", "--task", f"{P}:ForceRaises", "--duration", "0.02", "--no-figures"],
     "the force model of task forceraises raised ZeroDivisionError at t = 0.000000 s: division by zero"),
    (["run", "--task", f"{P}:ForceShape", "--duration", "0.02", "--no-figures"],
     "the force model of task forceshape returned ToolForce(force=array([0., 0.])"),
    (["run", "--task", f"{P}:ForceInf", "--duration", "0.02", "--no-figures"],
     "the force model of task forceinf returned ToolForce(force=array([inf,"),
    (["run", "--task", f"{P}:ForcePlain", "--duration", "0.02", "--no-figures"],
     "the force model of task forceplain returned array([0., 0., 0.]) at t = 0.000000 s; expected a ToolForce"),
    (["run", "--task", f"{P}:MetricsRaise", "--duration", "0.02", "--no-figures"],
     "the metrics of task metricsraise raised KeyError: 'nothing'"),
    (["run", "--task", f"{P}:MetricsList", "--duration", "0.02", "--no-figures"],
     "the metrics of task metricslist must be a dict (or None), got list"),
    (["run", "--task", f"{P}:BadCase"], "task {tmp}/parts.py:BadCase: case must be 1 or 2"),
    # files that are not UTF-8
    (["run", "--case", "1", "--path", "{tmp}/latin1.csv"], "path file {tmp}/latin1.csv is not UTF-8 text (byte 21 is "
                                                           "0xfc); save it as UTF-8"),
    (["run", "--task", "{tmp}/latin1.toml"], "task file {tmp}/latin1.toml is not UTF-8 text"),
    (["mismatch", "{tmp}/latin1_study.toml"], "study file {tmp}/latin1_study.toml is not UTF-8 text"),
    (["run", "--case", "1", "--hardware", "{tmp}/latin1_hw.toml"], "hardware file {tmp}/latin1_hw.toml is not UTF-8"),
    # path values
    (["run", *SHORT, "--path", "{tmp}/far.toml"], "m from the base, beyond any reach of the manipulator (at most "
                                                  "1.25 m)"),
    (["run", *SHORT, "--path", "{tmp}/nan_t0.toml"], "[path] t0 must be a finite number, got nan"),
    (["run", "--case", "1", "--path", "{tmp}/long.toml", "--no-figures"], "a path of 1e+07 s at 1000 Hz needs 1e+10 "
                                                                          "samples; a plan holds at most 600001"),
    (["run", *SHORT, "--path", "{tmp}/dur_str.toml"], "[path] durations must be a list of some finite numbers, got ['1']"),
    # task values
    (["run", "--task", "{tmp}/dwell.toml", "--no-figures"], "a path of 1.00001e+06 s at 1000 Hz needs 1e+09"),
    (["run", "--task", "{tmp}/thrust.toml"], "the drilling task's thrust reaches 1e+06 N"),
    (["run", "--task", "{tmp}/tilt.toml"], "[task] tilt_deg must be a number in [0.0, 90.0], got 370"),
    (["run", "--task", "{tmp}/point.toml"], "the drill point (0.01 m) must be shorter than the plate (0.0055 m)"),
    (["run", "--task", "{tmp}/forces_str.toml"], "[task] feed_rate must be a finite number, got 'fast'"),
    # study values of the wrong type, and silent acceptance
    (["mismatch", "{tmp}/seed_str.toml"], "[study] seed must be an integer, got 'abc'"),
    (["mismatch", "{tmp}/seed_float.toml"], "[study] seed must be an integer, got 1.7"),
    (["mismatch", "{tmp}/ctl_int.toml"], "[study] controllers must be a list of strings"),
    (["mismatch", "{tmp}/ctl_str.toml"], "[study] controllers must be a list of strings ([\"a\", \"b\"]), got 'cfc'"),
    (["mismatch", "{tmp}/ctl_twice.toml"], "controllers: 'cfc' is given twice"),
    (["mismatch", "{tmp}/dur_short.toml"], "[study] duration must be a finite number, got 'short'"),
    (["mismatch", "{tmp}/forces_no.toml"], "[study] forces must be true or false, got 'no'"),
    (["mismatch", "{tmp}/name_up.toml"], "[study] name must be a word of at most 64 letters, digits, '-', '_', "
                                          "spaces or '.', not starting with '.' (it names a file), got '../../escape'"),
    (["mismatch", "{tmp}/levels_twice.toml"], "level 0 of friction is given twice"),
    (["mismatch", "{tmp}/levels_many.toml"], "asks for 100000000 levels; a sweep takes at most 10000"),
    (["mismatch", "{tmp}/samples_str.toml"], "[montecarlo] samples must be an integer, got 'many'"),
    (["mismatch", "{tmp}/samples_float.toml"], "[montecarlo] samples must be an integer, got 2.9"),
    (["mismatch", "{tmp}/samples_many.toml"], "samples must be an integer in [1, 100000], got 100000000"),
    (["mismatch", "{tmp}/no_high.toml"], "[montecarlo.factors.friction] needs 'high'"),
    (["mismatch", "{tmp}/mean_str.toml"], "[montecarlo.factors.friction] mean must be a finite number, got 'zero'"),
    (["mismatch", "{tmp}/factors_list.toml"], "[montecarlo] factors must be a table, got ['friction']"),
    (["mismatch", "--factor", "friction", "--levels", "0", "--controllers", "cfc,cfc"], "controllers: 'cfc' is given "
                                                                                         "twice"),
    (["mismatch", "--factor", "friction", "--levels", "0,10,0"], "level 0 of friction is given twice"),
    (["mismatch", "--factor", "friction", "--levels", "0", "--task", "drilling", "--case", "1"],
     "--task sweeps a task (it names the case whose gains it uses); give it without --case"),
    (["mismatch", "--factor", "friction", "--levels", "0:1:100000000"], "asks for 100000000 levels"),
    # work sized past every bound
    (["run", *SHORT, "--controller", "scm", "--ga-horizon", "100000"],
     "controller scm: option horizon must be in [1, 1024], got 100000"),
    (["run", *SHORT, "--controller", "scm", "--ga-latency", "100000"],
     "controller scm: option latency must be in [0, 1000], got 100000"),
    (["run", *SHORT, "--controller", "scm", "--option", 'ga={population = 2}'],
     "controller scm: option ga must be GASettings, got {'population': 2} (dict)"),
    (["render", "{tmp}/run", "--speed", "1e-9"], "render speed must be in [0.001, 1000], got 1e-09"),
    (["render", "{tmp}/run", "--fps", "1e6"], "render fps must be in [0.1, 240], got 1000000.0"),
    (["render", "{tmp}/long_run", "--fps", "240", "--speed", "0.001"], "has 48001 frames; at most 36000 are "
                                                                              "rendered"),
    (["render", "{tmp}/run", "--magnify", "1e12"], "render magnify must be in [0.001, 1e+06], got 1000000000000.0"),
    (["crosscheck", "--states", "100000000"], "--states must be in [1, 100000] with --engine mujoco, got 100000000"),
    # hardware values
    (["run", *SHORT, "--hardware", "{tmp}/hw_neg.toml"], "delay_periods must be an integer in [0, 100], got -2"),
    (["run", *SHORT, "--hardware", "{tmp}/hw_bool.toml"], "delay_periods must be an integer, got True"),
    # found by tools/hostile_inputs.py (tracebacks and silent acceptance before they were fixed)
    (["run", *SHORT, "--out", ""], "--out '' is empty"),
    (["mismatch", "{tmp}/mixed.toml"], "a sweep study has no [montecarlo] table"),
    # messages that misled
    (["render", "{tmp}/afile.txt"], "afile.txt is a file, not a run directory"),
    (["render", "{tmp}/oldformat"], "format_version must be an integer, got '1' (str)"),
]


@pytest.mark.parametrize(("argv", "expected"), CASES, ids=[" ".join(a)[:70] for a, _ in CASES])
def test_hostile_input_is_one_line_and_exit_2(places, tmp_path, capsys, argv, expected) -> None:
    out = tmp_path / "out"
    argv = [a.replace("{tmp}", str(places)) for a in argv]
    if argv[0] in ("run", "mismatch") and "--out" not in argv:
        argv += ["--out", str(out)]
    expected = expected.replace("{tmp}", str(places))
    before = sorted(p.name for p in places.iterdir())
    line = cli_error(main, argv, capsys)
    assert expected in line, line
    assert sorted(p.name for p in places.iterdir()) == before  # nothing written next to the inputs
    assert not out.exists() or not any(out.iterdir()), sorted(p.name for p in out.iterdir())  # nor into --out


def test_sixty_new_cases_across_the_classes() -> None:
    assert len(CASES) >= 60


def test_more_workers_than_cores_are_capped_with_a_note(tmp_path, capsys) -> None:
    assert main(["run", "--case", "1", "--controller", "cfc", "--duration", "0.02", "--no-figures", "--workers",
                 "100000", "--out", str(tmp_path / "o")]) == 0
    cores = len(os.sched_getaffinity(0))
    assert f"note: 100000 workers asked, {cores} core" in capsys.readouterr().err


def test_a_study_whose_every_trial_failed_exits_1(places, tmp_path, capsys) -> None:
    study = tmp_path / "s.toml"
    study.write_text(f'[study]\nkind = "sweep"\ncontrollers = ["{places}/parts.py:StepRaises"]\nduration = 0.02\n'
                     '[sweep]\nfactor = "friction"\nlevels = [0, 10]\n')
    rc = main(["mismatch", str(study), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and err[-1].startswith("vgt7sim: every trial failed (2 of 2); the first: ControllerError: "
                                          "controller stepraises raised IndexError at t = 0.006000 s"), err


def test_an_earlier_run_in_the_output_directory_is_named_in_the_table(tmp_path) -> None:
    out = tmp_path / "o"
    assert main(["run", "--case", "1", "--controller", "cfc", "--duration", "0.02", "--no-figures", "--out", str(out)]) == 0
    assert main(["run", "--case", "1", "--controller", "dob", "--duration", "0.02", "--no-figures", "--out", str(out)]) == 0
    table = (out / "results.md").read_text()
    assert "| case1_cfc |" in table and "| case1_dob |" in table
    assert "Also in this directory, from earlier runs (not run now): case1_cfc." in table


def _cli(args: list[str], env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vgt7sim", *args], capture_output=True, text=True,
                          env={**os.environ, **env}, timeout=120)


def test_an_invalid_mujoco_gl_is_one_line(tmp_path) -> None:
    proc = _cli(["info"], {"MUJOCO_GL": "nonsense"})
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == ("vgt7sim: error: MUJOCO_GL='nonsense' is not a GL back end MuJoCo knows here; "
                                   "valid: egl, osmesa, glfw, glx, enable, enabled, on, true, 1, disable, disabled, off, "
                                   "false, 0 (or unset: vgt7sim then takes egl)")


def test_vgt7sim_debug_zero_leaves_tracebacks_off(monkeypatch, capsys) -> None:
    from vgt7sim import ParameterError
    from vgt7sim.cli import main

    for value in ("0", "false", ""):  # off: one line, exit 2
        monkeypatch.setenv("VGT7SIM_DEBUG", value)
        assert main(["run", "--seed=-1"]) == 2
        err = capsys.readouterr().err
        assert err.strip().startswith("vgt7sim: error:") and "seed" in err and "Traceback" not in err, (value, err)
    monkeypatch.setenv("VGT7SIM_DEBUG", "1")  # on: the error goes on up, to Python's traceback
    with pytest.raises(ParameterError, match="seed must be a non-negative integer"):
        main(["run", "--seed=-1"])
    for value, traceback in (("0", False), ("1", True)):  # and the command itself, as a shell runs it
        proc = _cli(["run", "--seed=-1"], {"VGT7SIM_DEBUG": value})
        assert ("Traceback" in proc.stderr) is traceback and "seed" in proc.stderr, (value, proc.stderr)


def test_an_ffmpeg_that_fails_is_one_line(places, tmp_path) -> None:
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "ffmpeg").write_text("#!/bin/sh\necho 'ffmpeg: no codec for you' >&2\nexit 1\n")
    (fake / "ffmpeg").chmod(0o755)
    out = tmp_path / "v.mp4"
    proc = _cli(["render", str(places / "run"), "--fps", "10", "--size", "64x48", "--out", str(out)],
                {"PATH": f"{fake}:{os.environ['PATH']}"})
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith(f"vgt7sim: error: ffmpeg could not write {out}"), proc.stderr
    assert not out.exists() and not list(tmp_path.glob(".v*"))


def test_user_files_are_read_as_given_by_the_package_not_as_a_path(places) -> None:
    """A class reference is not mistaken for a file and a file for a class (``.toml`` and ``.csv`` stay files)."""
    from vgt7sim.plugins import is_reference

    assert is_reference(f"{places}/parts.py:Hold") and not is_reference("C:/my.toml") and not is_reference("a.csv")
    assert Path(places / "parts.py").exists()


def test_a_controller_that_writes_into_its_observation_cannot_change_another_trial(places, tmp_path, capsys) -> None:
    """The study of the report: a user's controller that writes into obs.q_des fails (named), and CFC after it in the
    same process tracks on the untouched plan as it does alone (0.165 mm, not 1.98 mm)."""
    from vgt7sim import RunSpec, run, summarize

    alone = summarize(run(RunSpec(case=1, controller="cfc", duration=0.3)))["max_error_mm"]
    rc = main(["mismatch", "--factor", "friction", "--levels", "0", "--controllers", f"{places}/parts.py:Writes,cfc",
               "--duration", "0.3", "--out", str(tmp_path / "o")])
    assert rc == 0, capsys.readouterr().err
    import json

    rows = {r["controller"]: r for r in json.loads((tmp_path / "o" / "results.json").read_text())["rows"]}
    assert rows["cfc"]["max_error_mm"] == alone and 0.16 < alone < 0.17
    writes = rows[f"{places}/parts.py:Writes"]
    assert writes["status"] == "failed" and "assignment destination is read-only" in writes["failure"]


def test_api_misuse_is_a_named_error(places) -> None:
    import vgt7sim
    from vgt7sim import ParameterError, RunDirectoryError

    p = vgt7sim.Params.nominal()
    with pytest.raises(ParameterError, match="case must be the integer 1 or 2, got '1'"):
        vgt7sim.RunSpec(case="1").validate()
    with pytest.raises(ParameterError, match=r"run\(plan=...\) must be the run's JointPlan"):
        vgt7sim.run(vgt7sim.RunSpec(duration=0.02), plan="x")
    with pytest.raises(ParameterError, match=r"ik_solve\(\) needs the Params"):
        vgt7sim.ik_solve([0.0, 0.0, 0.6], None)
    with pytest.raises(RunDirectoryError, match=r"load_run\(\) needs the path of a run directory, got 5"):
        vgt7sim.load_run(5)
    with pytest.raises(ParameterError, match=r"summarize\(\) needs a Run"):
        vgt7sim.summarize(5)
    with pytest.raises(ParameterError, match=r"plan\(\) needs a tip path"):
        vgt7sim.plan("circle", p)
    with pytest.raises(ParameterError, match=r"plan\(\) needs the controller model's Params"):
        vgt7sim.plan(vgt7sim.case_study(1).path, None)
    with pytest.raises(ParameterError, match="duration must be a finite number > 0"):
        vgt7sim.RunSpec(duration="1").validate()
    with pytest.raises(ParameterError, match="forces must be True or False, got 'no'"):
        vgt7sim.RunSpec(forces="no").validate()
