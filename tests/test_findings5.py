"""Round 5's findings (issue 41), each input exactly as a new user gave it, and what it gives now: a named error, a
warning, or the behaviour the docs promise. Before, each was a silent wrong result, a traceback, a hang, a misleading
message or nonsense accepted (the issue's list)."""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import cli_error

from vgt7sim import RunSpec, run
from vgt7sim.analysis.bound import bound
from vgt7sim.cli import main
from vgt7sim.errors import HardwareError, HardwareFileError, ParameterError, Vgt7Warning
from vgt7sim.files import check_writable_file
from vgt7sim.hardware import ActuatorChain, load_hardware
from vgt7sim.hardware.profile import Hardware

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples" / "hardware"
PROFILES = ROOT / "vgt7sim" / "hardware" / "profiles"


def _profile(tmp_path: Path, base: str, name: str, *, replace: tuple[str, str] | None = None, add: str = "") -> Path:
    text = (PROFILES / f"{base}.toml").read_text().replace(f'name = "{base}"', f'name = "{name}"')
    if replace is not None:
        assert replace[0] in text
        text = text.replace(*replace)
    path = tmp_path / f"{name}.toml"
    path.write_text(text + add)
    return path


class _ListSensor:
    """A user's sensor whose measure returns Python lists (stages already accept lists)."""

    def reset(self, rng) -> None:
        pass

    def measure(self, t, q, qd):
        return list(q), list(qd)


class _NanSensor(_ListSensor):
    def measure(self, t, q, qd):
        return np.full(7, np.nan), qd


# ------------------------------------------------------------------ silent wrong results
def test_the_bound_refuses_a_part_without_a_linear_model() -> None:
    """Before: 4.71 um for the backlash encoders, as if they were exact."""
    with pytest.raises(ParameterError, match="backlash-encoders has no linear model"):
        bound(RunSpec(case=2, forces=True, hardware=str(EX / "backlash.toml")), points=2)


def test_the_bound_refuses_a_user_sensor_that_describes_nothing() -> None:
    """Before: 3.70 um for a sensor that reads NaN."""
    with pytest.raises(ParameterError, match="has no linear model"):
        bound(RunSpec(case=2, forces=True, hardware=Hardware(name="nan", sensor=_NanSensor())), points=2)


def test_the_bound_refuses_a_plan_beyond_the_force_limit(tmp_path) -> None:
    """Before: 1.31 um and a 50 N force budget with 1e-9 N legs, while the run runs away at 0.21 s."""
    hw = _profile(tmp_path, "industrial", "weak", replace=("leg_force_limit_N = 200.0", "leg_force_limit_N = 1e-9"))
    with pytest.raises(ParameterError, match=r"needs up to .* N on joint \d, beyond its force limit 1e-09 N"):
        bound(RunSpec(case=2, forces=True, hardware=str(hw)), points=2)


def test_a_sensor_that_reads_nan_stops_the_run_with_its_name() -> None:
    with pytest.raises(Exception, match=r"sensor _NanSensor measured a non-finite q at t = 0\.000000 s"):
        run(RunSpec(case=1, hardware=Hardware(name="nan", sensor=_NanSensor()), duration=0.01))


class _ComplexSensor(_ListSensor):
    def measure(self, t, q, qd):
        return q + 1e-6j, qd


class _HugeSensor(_ListSensor):
    """Entries whose sum overflows though each is finite (a sensor may read far from the plant)."""

    def measure(self, t, q, qd):
        return np.where(np.arange(7) < 2, 1e308, q), qd


def test_a_sensor_that_reads_complex_numbers_is_refused_by_name() -> None:
    """Hostile round 5: complex readings were cast to their real part with only numpy's ComplexWarning."""
    with pytest.raises(Exception, match=r"sensor _ComplexSensor measured q of dtype complex128 at t = 0\.000000 s"):
        run(RunSpec(case=1, hardware=Hardware(name="cx", sensor=_ComplexSensor()), duration=0.01))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the model's triangle at 1e308 m overflows before it refuses
def test_finite_readings_whose_sum_overflows_are_not_called_non_finite() -> None:
    with pytest.raises(Exception) as e:
        run(RunSpec(case=1, hardware=Hardware(name="huge", sensor=_HugeSensor()), duration=0.01))
    assert "non-finite" not in str(e.value)


def test_a_screw_too_stiff_for_the_plant_step_is_a_warning(tmp_path) -> None:
    """Before: 0.394 mm without a word at the default step (the docs ask for 25-50 us)."""
    hw = _profile(tmp_path, "industrial-drive", "stiff", add="leg_screw_stiffness_N_per_um = 20.0\n")
    with pytest.warns(Vgt7Warning, match=r"screw \(20 N/um .* rings at \d+ Hz, too fast .* PlantSettings\(timestep="):
        RunSpec(case=2, hardware=str(hw)).validate()
    soft = _profile(tmp_path, "industrial-drive", "soft", add="leg_screw_stiffness_N_per_um = 0.2\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", Vgt7Warning)
        RunSpec(case=2, hardware=str(soft)).validate()


# ------------------------------------------------------------------ tracebacks and hangs
def test_a_sensor_that_returns_lists_runs() -> None:
    """Before: an AttributeError from the loop's read-only wrapper."""
    r = run(RunSpec(case=1, hardware=Hardware(name="lists", sensor=_ListSensor()), duration=0.01))
    ideal = run(RunSpec(case=1, duration=0.01))
    np.testing.assert_array_equal(r.series["err"], ideal.series["err"])


def test_the_bound_answers_at_once_for_a_delay_it_does_not_take(tmp_path) -> None:
    """Before: no answer in 120 s with delay_periods = 100 (the file's maximum)."""
    hw = _profile(tmp_path, "industrial", "slow", replace=("delay_periods = 1 ", "delay_periods = 100 "))
    with pytest.raises(ParameterError, match="delay_periods = 100 is beyond the bound's 4: its state grows by 7"):
        bound(RunSpec(case=2, forces=True, hardware=str(hw)), points=2)


# ------------------------------------------------------------------ misleading messages
def test_dry_friction_above_the_force_limit_is_named(tmp_path) -> None:
    """Before: 'measured configuration cannot be assembled (qd = 8.4e+232)'."""
    hw = _profile(tmp_path, "industrial-drive", "sticky", replace=("leg_coulomb_N = 10.0 ", "leg_coulomb_N = 1e6 "))
    with pytest.raises(HardwareFileError, match="dry friction 1e\\+06 N on joint 0 is not below its force limit 200 N"):
        load_hardware(str(hw))


def test_a_lag_of_a_billionth_of_a_hertz_is_named(tmp_path) -> None:
    """Before: 'inertia matrix too close to singular ... bad ctrl', while analyze called it stable."""
    hw = _profile(tmp_path, "industrial", "sluggish", replace=("leg_lag_hz = 300.0 ", "leg_lag_hz = 1e-9 "))
    with pytest.raises(HardwareFileError, match="force lag bandwidth 1e-09 Hz is below 1 Hz"):
        load_hardware(str(hw))


# ------------------------------------------------------------------ nonsense accepted
def test_motor_side_encoders_need_a_compliant_screw(tmp_path) -> None:
    hw = _profile(tmp_path, "industrial-drive", "motorside", add='encoder = "motor"\n')
    with pytest.raises(HardwareFileError, match="encoder = 'motor' reads the motor's side of a compliant screw"):
        load_hardware(str(hw))


def test_analyze_bound_refuses_a_controller(capsys) -> None:
    line = cli_error(main, ["analyze", "--bound", "--controller", "cfc", "--hardware", "industrial"], capsys)
    assert "takes no --controller" in line


# ------------------------------------------------------------------ stumbles
def test_a_file_to_write_leaves_no_folder_behind_before_it_is_written(tmp_path) -> None:
    """Before: Ctrl-C in identify or analyze --bound left an empty --out folder (the check made it)."""
    target = tmp_path / "new" / "deeper" / "id.toml"
    check_writable_file(target, suffix=".toml")
    assert not (tmp_path / "new").exists()
    (tmp_path / "afile").write_text("x")
    with pytest.raises(Exception, match="is a file, expected a directory"):
        check_writable_file(tmp_path / "afile" / "id.toml", suffix=".toml")


def test_identify_help_gives_the_ranges(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["identify", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "in [5, 120] (default 20)" in text and "in (0, 100] (default 8)" in text


def test_the_readmes_commands_name_files_that_exist() -> None:
    """Before: ``my_ctl.py:MyController`` existed nowhere."""
    import re

    readme = (ROOT / "README.md").read_text()
    files = re.findall(r"--controller (\S+\.py):\w+", readme)
    assert files and all((ROOT / f).exists() for f in files), files


def test_the_readmes_gymnasium_snippet_imports_vgt7sim_gym_first() -> None:
    """So that a missing extra is named by vgt7sim's own message, not by ``import gymnasium``."""
    readme = (ROOT / "README.md").read_text()
    snippet = readme[readme.index("```python\nimport vgt7sim.gym"):]
    first = snippet.splitlines()[1]
    assert first.startswith("import vgt7sim.gym"), first


def test_the_pool_says_which_calls_run_and_how_many_wait() -> None:
    """Before: the status line listed all 28 runs while 2 ran."""
    from vgt7sim.studies.execution import run_pool

    seen = []
    run_pool(time.sleep, [(0.4,)] * 5, workers=2, on_result=lambda i, r: None,
             on_idle=lambda s, running, waiting: seen.append((len(running), waiting)), idle_s=0.15)
    assert seen and all(r <= 2 for r, _ in seen) and max(w for _, w in seen) >= 1


def _echo(x):
    if x == "boom":
        raise ValueError("boom")
    time.sleep(0.05)
    return x


def test_the_pool_hands_back_every_call_once_and_stops_on_an_error() -> None:
    from vgt7sim.studies.execution import Pool

    got = []
    with Pool(2) as pool:
        for i in range(5):
            pool.submit(("tag", i), _echo, i * 10)
        while len(pool):
            batch = pool.finished(timeout=5.0)
            assert batch == sorted(batch)  # those finished together, in the order submitted
            got += batch
        assert pool.finished(timeout=0.01) == []
    # every call once with its own result (two workers may finish them in either order: a later call can come back
    # in an earlier batch)
    assert sorted(got) == [(("tag", i), i * 10) for i in range(5)]
    with pytest.raises(ValueError, match="boom"), Pool(2) as pool:
        pool.submit(0, _echo, "boom")
        while len(pool):
            pool.finished()
    with pytest.raises(RuntimeError, match="outside its with block"):
        Pool(1).submit(0, _echo, 1)


def test_a_command_beyond_what_mujoco_takes_saturates_like_a_large_one() -> None:
    """A user's controller commanding 1e12 N on limited drives: held by the drives' limit as 1e9 N is (before: MuJoCo's
    'bad ctrl' for one, silence for the other)."""
    from vgt7sim.sim.loop import ClosedLoop
    from vgt7sim.sim.run import plan_run

    class Huge:
        name = "huge"

        def __init__(self, value):
            self.value = value

        def step(self, obs):
            from vgt7sim import Action

            return Action(np.full(7, self.value))

    applied = {}
    for value in (1e9, 1e12):
        spec = RunSpec(case=1, hardware="industrial-drive", duration=0.01)
        loop = ClosedLoop(spec, plan_run(spec))
        for _ in range(3):
            step = loop.advance(Huge(value))
        applied[value] = step.applied
    np.testing.assert_array_equal(applied[1e9], applied[1e12])
    assert math.isclose(float(np.max(applied[1e9][:6])), 200.0, rel_tol=1e-9)


class _Stage:
    """A user's actuator stage that returns what ``out(command)`` gives."""

    acts = "period"

    def __init__(self, out) -> None:
        self.out = out

    def reset(self) -> None:
        pass

    def apply(self, t, command):
        return self.out(command)


@pytest.mark.parametrize(("out", "match"), [
    (lambda c: c * np.nan, r"actuator stage _Stage returned a non-finite force at t = 0\.000000 s"),
    (lambda c: c + 1j, r"actuator stage _Stage returned complex128 of shape \(7,\) at t = 0\.000000 s; expected 7 real"),
    (lambda c: c > 0, r"actuator stage _Stage returned bool of shape \(7,\)"),
    (lambda c: c[:6], r"actuator stage _Stage returned float64 of shape \(6,\)"),
    (lambda c: None, r"actuator stage _Stage returned object of shape \(\)"),
])
def test_a_stage_that_returns_the_unexpected_is_named_with_the_time(out, match) -> None:
    """Hostile round 5: complex and boolean forces were cast (complex with numpy's warning only), and a NaN was
    reported by the plant without the stage's name or the time."""
    hw = Hardware(name="odd", actuator=ActuatorChain((_Stage(out),)))
    with pytest.raises(HardwareError, match=match):
        run(RunSpec(case=1, hardware=hw, duration=0.01))


def test_a_stage_that_returns_a_list_runs_as_its_array() -> None:
    hw = Hardware(name="lists", actuator=ActuatorChain((_Stage(list),)))
    r = run(RunSpec(case=1, hardware=hw, duration=0.01))
    np.testing.assert_array_equal(r.series["err"], run(RunSpec(case=1, duration=0.01)).series["err"])


@pytest.fixture(scope="module")
def industrial_bound():
    """Case 2's bound under industrial at 2 points, computed once for the tests below: ``(bound, its progress
    lines, the vgt7sim warnings it gave)``."""
    lines: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        b = bound(RunSpec(case=2, forces=True, hardware="industrial"), points=2, progress=lines.append)
    return b, lines, [w for w in caught if issubclass(w.category, Vgt7Warning)]


@pytest.mark.xdist_group("industrial-bound")  # the tests of one worker share the bound
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # scipy's Lyapunov solve at a budget of 1e-12 N
def test_a_bound_beyond_its_linear_range_is_a_warning(industrial_bound) -> None:
    """Hostile round 5: force_budget = 1e-12 N gave 1.7e6 um without a word (the linear model's answer)."""
    with pytest.warns(Vgt7Warning, match=r"the bound is .* um RMS, beyond the 1000 um in which its model"):
        b = bound(RunSpec(case=2, forces=True, hardware="industrial"), points=2, force_budget=1e-12)
    assert b.rms_um > 1e3
    b, _, warned = industrial_bound  # within the range: no warning
    assert b.rms_um < 1e3 and not warned, [str(w.message) for w in warned]


@pytest.mark.parametrize("value", [np.full(3, 1e-3 + 1j), np.array([True, False, True]), ["0.1", "0.2", "0.3"]])
def test_a_checked_array_refuses_complex_boolean_and_text(value) -> None:
    """Hostile round 5's class: values a cast to float would drop (complex), guess (boolean) or parse (text)."""
    from vgt7sim.errors import check_finite_array

    with pytest.raises(ParameterError, match=r"tip must be real numbers, got"):
        check_finite_array("tip", value, (3,))
    np.testing.assert_array_equal(check_finite_array("tip", [1, 2.5, 3]), [1.0, 2.5, 3.0])


def test_the_bound_refuses_more_points_than_it_can_answer_for() -> None:
    """Options at their bounds: --points 2000 was accepted and would have run for over an hour."""
    assert main(["analyze", "--bound", "--hardware", "industrial", "--points", "102"]) == 2
    with pytest.raises(ParameterError, match=r"bound points must be an integer in \[2, 101\]"):
        bound(RunSpec(case=2, forces=True, hardware="industrial"), points=2000)


@pytest.mark.xdist_group("industrial-bound")
def test_the_bound_reports_each_part_as_it_is_done(industrial_bound) -> None:
    from vgt7sim.analysis.bound import dual_bound, problem

    b, lines, _ = industrial_bound
    assert [m.split(":")[0] for m in lines] == ["sampling", "lag", "delay", "sensor"]
    assert lines[-1].startswith(f"sensor: {b.rms_um:.4g} um")
    # its figure is the sensor part of the problem it solves (what tests/test_bound.py computes alone)
    *_, instants, budget = problem(RunSpec(case=2, forces=True, hardware="industrial"), 2, None)
    assert math.sqrt(dual_bound(instants, "sensor", budget)[0]) * 1e6 == b.rms_um
