"""Nothing a user types ends in a traceback: every bad input to every subcommand is one line on stderr that
names the bad value, exit code 2, and nothing half-written.

The cases run the CLI in this process (``vgt7sim.cli.main``), so the whole module takes seconds; a few that
need a process of their own (a diverging plant's MuJoCo messages, a SIGKILLed study's workers) run one.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vgt7sim import ParameterError, Params, RunSpec, forward_kinematics, run
from vgt7sim.cli import main
from vgt7sim.output.run_dir import write_run
from vgt7sim.sim.plant import Plant

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "controllers" / "pd_gravity.py"


@pytest.fixture(scope="module")
def places(tmp_path_factory):
    base = tmp_path_factory.mktemp("cli")
    (base / "afile").write_text("not a directory\n")
    (base / "adir").mkdir()
    good = write_run(run(RunSpec(case=1, duration=0.05)), base / "run", figures=False)
    truncated = shutil.copytree(good, base / "truncated")
    (truncated / "timeseries.npz").write_bytes((truncated / "timeseries.npz").read_bytes()[:300])
    broken = shutil.copytree(good, base / "broken")
    (broken / "summary.json").write_text('{"label": ')
    (base / "bad.toml").write_text("[study\nkind = \n")
    (base / "unknown.toml").write_text('[study]\nkind = "sweep"\ncolour = "red"\n[sweep]\nfactor = "friction"\nlevels = [0]\n')
    (base / "good.toml").write_text('[study]\nkind = "sweep"\n[sweep]\nfactor = "friction"\nlevels = [0]\n')
    (base / "parts.py").write_text(
        "class TwoArgs:\n    def __init__(self, model, period): pass\n    def reset(self): pass\n"
        "    def step(self, obs): pass\n"
        "class BadStep:\n    def __init__(self, model, period, setup): pass\n    def reset(self): pass\n"
        "    def step(self): pass\n"
        "class Raises:\n    def __init__(self, model, period, setup): raise RuntimeError('no gains for me')\n"
        "    def reset(self): pass\n    def step(self, obs): pass\n"
        "class NeedsArgs:\n    def __init__(self, depth): pass\n"
        "class NotATask:\n    pass\n")
    (base / "hw.toml").write_text("[actuator]\ndelay_periods = 0.5\n")
    return base


SWEEP = ["mismatch", "--factor", "platform_mass", "--levels", "0", "--duration", "0.05"]

CASES = [
    # calibrate (each refused before any pose is measured)
    (["calibrate", "--poses", "3", "--out", "{tmp}/c.toml"], "3 poses give 9 equations for the 17 parameters"),
    (["calibrate", "--tracker-noise", "20000", "--out", "{tmp}/c.toml"],
     "a tracker noise of 20000 um makes this fit meaningless: the scaled identification Jacobian's condition number"),
    (["calibrate", "--plant", "b9=1", "--out", "{tmp}/c.toml"], "unknown factor 'b9'; valid:"),
    (["calibrate", "--plant", "b1=100", "--out", "{tmp}/c.toml"], "the level of b1 must be a number in [-20, 20] mm"),
    (["calibrate", "--random-robot", "1", "--plant", "b1=1", "--out", "{tmp}/c.toml"], "not both"),
    (["calibrate", "--fix", "b9", "--out", "{tmp}/c.toml"], "cannot fix 'b9': not a calibration parameter"),
    (["calibrate", "--tracker-noise=-1", "--out", "{tmp}/c.toml"], "--tracker-noise must be a number of micrometres"),
    (["calibrate", "--out", "{tmp}/c.txt"], "expected a .toml file name, got suffix '.txt'"),
    (["calibrate", "--selection", "best"], "invalid choice: 'best'"),
    (["calibrate", "--random-robot=-1", "--out", "{tmp}/c.toml"], "--random-robot must be a non-negative integer seed"),
    (["calibrate", "--seed=-1", "--out", "{tmp}/c.toml"], "seed must be a non-negative integer, got -1"),
    (["calibrate", "--for-case", "2", "--out", "{tmp}/c.toml"], "--for-case and --for-task choose the poses for a path"),
    (["calibrate", "--for-case", "2", "--for-task", "drilling", "--selection", "i-optimal", "--out", "{tmp}/c.toml"],
     "give --for-case N or --for-task NAME|FILE, not both"),
    (["calibrate", "--for-task", "milling", "--selection", "i-optimal", "--out", "{tmp}/c.toml"],
     "unknown task 'milling'"),
    (["view", "{tmp}/run", "--speed", "0"], "speed must be a number in [0.015625, 64]"),
    (["export", "{tmp}/run", "--rerun", "{tmp}/x.txt"], "expected a .rrd file name, got suffix '.txt'"),
    (["run", "--model-params", "{tmp}/good.toml"], "is a file of another format (format = None)"),
    (["run", "--model-params", "{tmp}/none.toml"], "calibrated parameter file {tmp}/none.toml does not exist"),
    (["run", "--plant", "b1=x"], "the level of b1 must be a number in [-20, 20] mm, got 'x'"),
    # run
    (["run", "--case", "3"], "argument --case: invalid choice: 3"),
    (["run", "--case", "x"], "invalid int value: 'x'"),
    (["run", "--controller", "pid"], "unknown controller 'pid'; valid: cfc, scm, dob"),
    (["run", "--controller", "nowhere.py:Ctl"], "controller file 'nowhere.py' does not exist"),
    (["run", "--controller", f"{EXAMPLE}:Nope"], "has no class 'Nope'; classes there:"),
    (["run", "--controller", "no_such_module_xyz:Ctl"], "controller module 'no_such_module_xyz' cannot be imported"),
    (["run", "--seed=-1"], "seed must be a non-negative integer, got -1"),
    (["run", "--duration=-1"], "duration must be a finite number > 0 [s], got -1"),
    (["run", "--ga-latency=-1", "--controller", "scm"], "controller scm: option latency must be in [0, 1000], got -1"),
    (["run", "--ga-latency", "2", "--controller", "cfc"],
     "--ga-latency sets the option 'latency', which none of the controllers (cfc) declares"),
    (["run", "--ga-latency", "1.5"], "argument --ga-latency: invalid int value: '1.5'"),
    (["run", "--path", "nowhere.toml"], "path file nowhere.toml does not exist"),
    (["run", "--path", "path.txt"], "path file path.txt: expected a .csv (t, x, y, z) or a .toml (waypoints), got '.txt'"),
    (["run", "--ga-horizon", "0"], "controller scm: option horizon must be in [1, 1024], got 0"),
    (["run", "--task", "milling"], "unknown task 'milling'; valid: drilling, hard_bone, a .toml task file, FILE.py:Class"),
    (["run", "--task", "drilling", "--case", "1"], "--task runs a task (it names the case whose gains it uses)"),
    (["run", "--task", "{tmp}/none.toml"], "task file {tmp}/none.toml does not exist"),
    (["run", "--task", "{tmp}/good.toml"], "good.toml: has no key 'study'; valid: task"),
    (["run", "--task", "drilling", "--redundancy", "forces"], "--redundancy forces plans the tip alone"),
    (["run", "--redundancy", "torque"], "argument --redundancy: invalid choice: 'torque'"),
    (["run", "--case", "1", "--duration", "100"], "duration 100 s is longer than the path of case1 (6.283 s)"),
    (["run", "--timestep", "0"], "PlantSettings.timestep must be a finite number > 0, got 0.0"),
    (["run", "--timestep", "nan"], "PlantSettings.timestep must be a finite number > 0, got nan"),
    (["run", "--out", "{tmp}/afile"], "it is a file, expected a directory"),
    (["run", "--out", "{tmp}/afile/sub"], "Not a directory"),
    (["run", "--workers", "0"], "--workers must be >= 1, got 0"),
    (["run", "--body-set", "heavy"], "argument --body-set: invalid choice: 'heavy'"),
    (["run", "--bogus"], "unrecognized arguments: --bogus"),
    # run: the controller contract, its options, tasks and hardware from files
    (["run", "--case", "1", "--controller", "dob", "--option", "bw=50"],
     "--option bw=50 sets the option 'bw', which none of the controllers (dob) declares; their options: bandwidth_hz, "
     "natural_frequency_hz"),
    (["run", "--case", "1", "--controller", "scm", "--option", "horizon=8.5"],
     "controller scm: option horizon must be int [control periods], got 8.5 (float)"),
    (["run", "--case", "1", "--controller", "scm", "--option", "warm_start=1"],
     "controller scm: option warm_start must be bool, got 1 (int)"),
    (["run", "--case", "1", "--controller", "dob", "--option", "bandwidth_hz=fast"],
     "controller dob: option bandwidth_hz must be float or None [Hz], got 'fast' (str)"),
    (["run", "--case", "1", "--option", "horizon"], "--option 'horizon' must look like NAME=VALUE"),
    (["run", "--case", "1", "--controller", "{tmp}/parts.py:TwoArgs"],
     "parts.py:TwoArgs: its constructor (model, period) does not fit: expected __init__(self, model, period, "
     "setup)"),
    (["run", "--case", "1", "--controller", "{tmp}/parts.py:BadStep"],
     "parts.py:BadStep: its step(self) does not fit: expected step(self, observation) -> Action"),
    (["run", "--case", "1", "--controller", "{tmp}/parts.py:Raises"],
     "controller raises raised RuntimeError in its constructor: no gains for me"),
    (["run", "--task", "{tmp}/parts.py:NeedsArgs"],
     "task class NeedsArgs: its constructor (depth) does not fit: expected __init__(self) (no arguments"),
    (["run", "--task", "{tmp}/parts.py:NotATask"], "task {tmp}/parts.py:NotATask lacks name, case, path"),
    (["run", "--task", "{tmp}/parts.py:Gone"], "has no class 'Gone'; classes there: BadStep, NeedsArgs"),
    (["run", "--hardware", "perfect"],
     "unknown hardware profile 'perfect'; valid: ideal, delay, industrial, budget, industrial-drive, budget-drive, "
     "a .toml hardware file"),
    (["run", "--hardware", "{tmp}/hw.toml"], "hw.toml: [actuator] delay_periods must be an integer, got 0.5"),
    (["run", "--hardware", "{tmp}/none.toml"], "hardware file {tmp}/none.toml does not exist"),
    # render
    (["render", "{tmp}/nothing"], "is not a run directory (no such directory)"),
    (["render", "{tmp}/adir"], "is not a run directory: summary.json is missing"),
    (["render", "{tmp}/truncated"], "timeseries.npz is damaged: not a readable .npz archive"),
    (["render", "{tmp}/broken"], "summary.json is damaged: not readable JSON"),
    (["render", "{tmp}/run", "--camera", "back"], "unknown camera 'back'; valid: front, side, top, follow"),
    (["render", "{tmp}/run", "--size", "10x10"], "render size must be within 16x16 and 1920x1080, got 10x10"),
    (["render", "{tmp}/run", "--size", "big"], "--size must look like 640x480, got 'big'"),
    (["render", "{tmp}/run", "--still", "99"], "--still 99.0 s is outside the run [0, 0.05] s"),
    (["render", "{tmp}/run", "--still", "0.01", "--out", "{tmp}/x.mp4"], "expected a .png file name, got suffix '.mp4'"),
    (["render", "{tmp}/run", "--out", "{tmp}/x.png"], "expected a .mp4 file name, got suffix '.png'"),
    (["render", "{tmp}/run", "--out", "{tmp}/adir"], "it is a directory, expected a file name"),
    (["render", "{tmp}/run", "--fps", "0"], "render fps must be a finite number > 0, got 0.0"),
    (["render", "{tmp}/run", "--speed=-1"], "render speed must be a finite number > 0, got -1.0"),
    (["render", "{tmp}/run", "--fps", "fast"], "argument --fps: invalid float value: 'fast'"),
    # mismatch
    (["mismatch"], "give a study file, or --factor NAME and --levels START:STOP:COUNT"),
    (["mismatch", "--factor", "nope", "--levels", "0:1:2"], "unknown factor 'nope'; valid:"),
    (["mismatch", "--factor", "platform_mass", "--levels", "abc"], "levels must look like START:STOP:COUNT or a,b,c"),
    ([*SWEEP, "--seed=-1"], "seed must be a non-negative integer, got -1"),
    (["mismatch", "--factor", "platform_mass", "--levels", "500"], "level 500.0 of platform_mass is outside"),
    (["mismatch", "--factor", "payload_offset", "--levels", "0,10"], "payload_offset moves the tip payload"),
    (["mismatch", "{tmp}/none.toml"], "study file {tmp}/none.toml does not exist"),
    (["mismatch", "{tmp}/bad.toml"], "not valid TOML"),
    (["mismatch", "{tmp}/unknown.toml"], "[study] has no key 'colour'; valid: case, controllers"),
    (["mismatch", "{tmp}/good.toml", "--factor", "friction"], "give either a study file or --factor/--levels"),
    ([*SWEEP, "--workers", "0"], "--workers must be >= 1, got 0"),
    ([*SWEEP, "--scheduler", "not an address"], "--scheduler 'not an address' is not a Dask scheduler address"),
    ([*SWEEP, "--controllers", "cfc,pid"], "unknown controller 'pid'"),
    ([*SWEEP, "--case", "5"], "unknown case 5; valid: 1, 2"),
    ([*SWEEP, "--perturb", "sideways"], "unknown perturb target 'sideways'; valid: plant, model, both"),
    ([*SWEEP, "--out", "{tmp}/afile"], "it is a file, expected a directory"),
    ([*SWEEP, "--task", "milling"], "unknown task 'milling'; valid: drilling"),
    (["mismatch", "{tmp}/good.toml", "--task", "drilling"], "--path, --task and --hardware are for command-line sweeps"),
    # crosscheck, mjcf
    (["crosscheck", "--seed=-3"], "--seed must be a non-negative integer, got -3"),
    (["crosscheck", "--states", "0"], "--states must be in [1, 100000] with --engine mujoco, got 0"),
    (["crosscheck", "--engine", "pinocchio", "--states", "20000"], "--states must be in [1, 10000] with --engine pinocchio"),
    (["crosscheck", "--engine", "drake"], "invalid choice: 'drake'"),
    (["crosscheck", "--states", "1", "--json", "{tmp}/adir"], "it is a directory, expected a file name"),
    (["crosscheck", "--states", "1", "--json", "{tmp}/report.txt"], "expected a .json file name, got suffix '.txt'"),
    (["mjcf", "--out", "{tmp}/afile"], "it is a file, expected a directory"),
    (["analyze", "--controller", "pid"], "unknown controller 'pid'"),
    (["analyze", "--controller", "cfc", "--json", "{tmp}/adir"], "it is a directory, expected a file name"),
    (["analyze", "--controller", "cfc", "--json", "{tmp}/report.txt"], "expected a .json file name"),
    (["analyze", "--hardware", "perfect"], "unknown hardware profile 'perfect'"),
    (["analyze", "--case", "3"], "argument --case: invalid choice: 3"),
    (["analyze", "--controller", "cfc", "--option", "bandwidth_hz=5"], "none of the controllers (cfc) declares"),
    (["analyze", "--controller", "dob-hw", "--option", "natural_frequency_hz=400"], "is too fast for the control rate"),
    (["mismatch", "--factor", "computation_delay", "--levels", "1.5", "--duration", "0.05"],
     "level 1.5 of factor computation_delay must be a whole number"),
    (["mismatch", "--factor", "encoder_resolution", "--levels", "-1", "--duration", "0.05"],
     "level -1.0 of encoder_resolution is outside [0, 100] um"),
    (["frobnicate"], "argument command: invalid choice: 'frobnicate'"),
]


@pytest.mark.parametrize(("argv", "expected"), CASES, ids=[" ".join(a)[:60] for a, _ in CASES])
def test_bad_input_is_one_line_and_exit_2(places, capsys, argv, expected) -> None:
    argv = [a.replace("{tmp}", str(places)) for a in argv]
    expected = expected.replace("{tmp}", str(places))
    before = sorted(p.name for p in places.iterdir())
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert expected in lines[0], lines[0]
    assert sorted(p.name for p in places.iterdir()) == before  # nothing half-written next to the inputs


def test_at_least_forty_cases_cover_every_subcommand() -> None:
    assert len(CASES) >= 40
    assert {a[0] for a, _ in CASES} >= {"run", "render", "mismatch", "crosscheck", "mjcf"}


def test_output_place_is_checked_before_the_simulation(places, capsys, monkeypatch) -> None:
    import vgt7sim.studies.case_runs as case_runs

    def no_runs(*args, **kwargs):
        raise AssertionError("the runs started before the output place was checked")

    monkeypatch.setattr(case_runs, "run_all", no_runs)
    assert main(["run", "--out", str(places / "afile")]) == 2  # nine runs if it went ahead


def test_debug_shows_the_traceback(places) -> None:
    with pytest.raises(ParameterError, match="seed must be a non-negative integer"):
        main(["--debug", "run", "--seed=-1"])


def test_unreachable_scheduler_is_one_line(places, capsys, monkeypatch) -> None:
    pytest.importorskip("distributed")
    import vgt7sim.studies.runner as runner

    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 1.0)
    rc = main([*SWEEP, "--scheduler", "tcp://127.0.0.1:9", "--out", str(places / "dask_out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9' within 1 s" in err[0]


def test_api_errors_are_typed_and_list_the_valid_names() -> None:
    p = Params.nominal()
    with pytest.raises(ParameterError, match=r"q must have shape \(\.\.\., 7\)"):
        forward_kinematics(np.zeros(6), p)
    with pytest.raises(ParameterError, match=r"Params has no field 'gravty'; valid: .*gravity"):
        p.replace(gravty=9.8)
    plant = Plant(p)
    with pytest.raises(ParameterError, match=r"force must have shape \(7,\).*got \(6,\)"):
        plant.step(np.zeros(6))
    with pytest.raises(ParameterError, match=r"f_tip must have shape \(3,\)"):
        plant.step(np.zeros(7), f_tip=np.zeros(2))


def test_a_diverging_plant_says_so_in_one_line_and_writes_no_log(tmp_path) -> None:
    """MuJoCo's own warnings are counted, not printed: no MUJOCO_LOG.TXT in the user's directory, and the
    DivergenceError is the one line on stderr."""
    script = ("import numpy as np\n"
              "from vgt7sim.sim.plant import Plant\n"
              "from vgt7sim import Params\n"
              "p = Plant(Params.nominal())\n"
              "for _ in range(200):\n"
              "    p.step(np.full(7, 1e9))\n")
    (tmp_path / "blow.py").write_text(script)
    proc = subprocess.run([sys.executable, "-c", "import runpy, sys\n"
                           "from vgt7sim.cli.app import _one_line\n"
                           "from vgt7sim.errors import Vgt7Error\n"
                           "try:\n    runpy.run_path('blow.py')\n"
                           "except Vgt7Error as e:\n    print('vgt7sim: error:', _one_line(e), file=sys.stderr)\n"
                           "    sys.exit(2)\n"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "simulation diverged at t = " in lines[0], proc.stderr
    assert proc.stdout == ""
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            text = (task / "children").read_text().split()
        except FileNotFoundError:  # a thread that ended between the listing and the read
            continue
        out += [int(x) for x in text]
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_killed_study_leaves_no_worker_running_and_resumes(tmp_path) -> None:
    """SIGKILL the study's own process alone: its pool workers die within seconds (PR_SET_PDEATHSIG), and
    running the study again finishes it to the table of an uninterrupted run."""
    args = [sys.executable, "-m", "vgt7sim", "mismatch", "--factor", "friction", "--levels=-50:50:6", "--case", "1",
            "--controllers", "cfc", "--duration", "0.3", "--workers", "2"]
    out = tmp_path / "killed"
    proc = subprocess.Popen(args + ["--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    workers: list[int] = []
    while time.time() < deadline and not list((out / "trials").glob("*.json")):
        workers = _children(proc.pid) or workers
        time.sleep(0.05)
    workers = _children(proc.pid) or workers
    assert len(workers) >= 2, "the pool's workers were not seen"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 30.0  # a bound for a hang (PR_SET_PDEATHSIG acts at once), not a speed
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers), "a worker outlived its parent by more than 30 s"
    resumed = subprocess.run(args + ["--out", str(out)], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    ref = subprocess.run(args + ["--workers", "1", "--out", str(tmp_path / "ref")], capture_output=True, text=True)
    assert ref.returncode == 0, ref.stderr
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]  # noqa: E731
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert strip(rows) == strip(json.loads((tmp_path / "ref" / "results.json").read_text())["rows"])
