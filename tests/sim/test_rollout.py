"""The compiled period (vgt7sim.sim.rollout) against the Python loop it replaces, mujoco's rollout_test style:
every recorded series bit for bit, for each controller it computes, with and without the task's forces; across its
chunks; the loop's state after it; hand-backs (a saturated dob-hw command, a runaway) bit for bit or with the loop's
own error; and the runs it leaves to the Python loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import assert_same_bits

from vgt7sim import Params, PlantSettings, RunSpec, run
from vgt7sim.control import hdob
from vgt7sim.errors import DivergenceError
from vgt7sim.hardware import load_hardware
from vgt7sim.hardware.limits import DriveLimits
from vgt7sim.hardware.motor import DriveMotor
from vgt7sim.sim import mjstep, rollout
from vgt7sim.sim.loop import ClosedLoop
from vgt7sim.sim.recorder import Recorder
from vgt7sim.sim.run import plan_run

pytestmark = pytest.mark.skipif(not (mjstep.available() and rollout.enabled()),
                                reason="MuJoCo's C library could not be loaded")


def _both(spec: RunSpec, plan=None):
    compiled = run(spec, plan=plan)
    with rollout.compiled(False):
        reference = run(spec, plan=plan)
    return compiled, reference


@pytest.mark.parametrize("controller", ["cfc", "dob", "dob-hw"])
@pytest.mark.parametrize(("case", "forces"), [(2, True), (1, False)])
def test_every_series_is_the_python_loops_bit_for_bit(controller, case, forces) -> None:
    spec = RunSpec(case=case, controller=controller, forces=forces, duration=0.3)
    _assert_compiled_is_the_loop(spec, forces)


# every shipped profile: encoders (a count, noise drawn every period, a differenced velocity), a computation delay,
# force limits and a lag in MuJoCo's drives, the drive train (the motors' line in every sub-step, the model told of
# the drive's inertia and friction; dob-hw's limits on the line at its speed estimate)
@pytest.mark.parametrize("controller", ["cfc", "dob-hw"])
@pytest.mark.parametrize("hardware", ["industrial", "budget", "delay", "industrial-drive", "budget-drive"])
def test_every_series_is_the_python_loops_on_the_shipped_hardware(controller, hardware) -> None:
    _assert_compiled_is_the_loop(RunSpec(case=2, controller=controller, forces=True, hardware=hardware,
                                         duration=0.3), True)


def test_encoder_offsets_the_model_believes_stay_bit_for_bit() -> None:
    offset = np.array([2e-6, -3e-6, 1e-6, 0.0, 4e-6, -1e-6, 2e-5])
    hw = load_hardware("industrial").with_encoder_offset(offset)
    believed = dataclasses.replace(Params.nominal(), encoder_offset=tuple(0.5 * offset))
    spec = RunSpec(case=2, controller="cfc", forces=True, hardware=hw, model_params=believed, duration=0.2)
    _assert_compiled_is_the_loop(spec, True)


def _assert_compiled_is_the_loop(spec: RunSpec, forces: bool) -> None:
    loop = ClosedLoop(spec, plan_run(spec))
    assert rollout.eligible(loop) is not None  # the compiled path is what runs
    a, b = _both(spec)
    assert_same_bits(a, b)
    if forces:
        assert np.abs(a.series["f_ext"]).max() > 15.0  # the cutting force acted
    assert a.series["err"].max() > 1e-7


def _manual(spec: RunSpec, plan, n: int, compiled: bool, chunk: int = rollout.CHUNK):
    """The loop after the periods to sample ``n - 1``: compiled (in chunks of ``chunk``) or by advance()."""
    loop = ClosedLoop(spec, plan)
    rec = Recorder(plan, n, loop.controller, hardware=not loop.resolved.hardware.ideal, limits=loop.plant.drives)
    k = 0
    if compiled:
        old, rollout.CHUNK = rollout.CHUNK, chunk
        seen: list[int] = []
        try:
            k = rollout.run_periods(loop, rec, n, seen.append)
        finally:
            rollout.CHUNK = old
        assert k == n - 1
        assert seen == sorted(set(seen)) and all(0 < x < n - 1 for x in seen)  # progress between the calls
        if loop.resolved.hardware.ideal:
            assert seen == list(range(chunk, n - 1, chunk))
    for j in range(k, n - 1):
        rec.record_true(j, loop.plant, plan.r[j])
        rec.act(j, loop.advance())
    return loop, rec


@pytest.mark.parametrize(("controller", "hardware"), [("cfc", "ideal"), ("dob", "ideal"), ("dob-hw", "ideal"),
                                                     ("dob-hw", "budget"), ("cfc", "industrial"),
                                                     ("dob", "budget-drive")])
def test_the_loops_state_after_the_compiled_periods_is_the_python_loops(controller, hardware) -> None:
    spec = RunSpec(case=2, controller=controller, forces=True, duration=0.2, hardware=hardware)
    plan = plan_run(spec)
    a, ra = _manual(spec, plan, 120, True, chunk=37)
    b, rb = _manual(spec, plan, 120, False)
    assert a.k == b.k == 119
    assert np.array_equal(a.plant.get_state(), b.plant.get_state())
    assert a.force_rng.bit_generator.state == b.force_rng.bit_generator.state  # the draws used, no more
    assert a.sensor_rng.bit_generator.state == b.sensor_rng.bit_generator.state
    if hardware != "ideal":  # the encoders' last reading, the delay's queue, the drives' activations
        (ta, qa, va), (tb, qb, vb) = a.sensor._prev, b.sensor._prev
        assert ta == tb and np.array_equal(qa, qb) and np.array_equal(va, vb)
        qa, qb = a.actuator._per_period[0]._queue, b.actuator._per_period[0]._queue
        assert [x.tolist() for x in qa] == [x.tolist() for x in qb]
        assert np.array_equal(a.plant.applied_force, b.plant.applied_force)
    for key in ("q", "qd", "force", "f_ext", "err", "violation", "qpos", *sorted(set(ra.series) & {
            "q_meas", "qd_meas", "force_cmd", "at_limit"}), *(
            ["f_tip_est", "disturbance"] if controller == "dob" else [])):
        assert np.array_equal(ra.series[key][:119], rb.series[key][:119]), key
    if controller == "dob-hw":
        assert np.array_equal(a.controller._X, b.controller._X)
        assert [x.tolist() for x in a.controller._queued] == [x.tolist() for x in b.controller._queued]
        assert np.array_equal(a.controller._a_prev, b.controller._a_prev)
    if controller == "dob":
        for name in ("_prev_qd", "_prev_cmd", "_estimate"):
            assert np.array_equal(getattr(a.controller, name), getattr(b.controller, name)), name
    # and the Python loop goes on from there alike
    sa, sb = a.advance(), b.advance()
    assert np.array_equal(sa.applied, sb.applied)
    assert np.array_equal(a.plant.get_state(), b.plant.get_state())


@pytest.mark.parametrize("saturation", ["clip", "task"])
def test_a_saturated_dob_hw_command_stays_bit_for_bit(monkeypatch, saturation) -> None:
    # dob-hw told of 60 N legs on an ideal plant: the kernel clips as dob-hw does, and hands each period of the
    # task-space QP back to the loop
    told = DriveLimits.of

    def limited(info):
        lim = told(info)
        return dataclasses.replace(lim, force_limit=np.array([60.0] * 6 + [20.0]))

    monkeypatch.setattr(hdob.DriveLimits, "of", staticmethod(limited))
    spec = RunSpec(case=2, controller="dob-hw", forces=True, duration=0.3,
                   controller_options={"saturation": saturation})
    a, b = _both(spec)
    assert 0.05 < a.series["saturated"].mean() < 0.95
    assert_same_bits(a, b)


def test_a_runaway_is_named_by_the_loops_own_check() -> None:
    spec = RunSpec(case=2, controller="cfc", forces=True, duration=0.5,
                   settings=PlantSettings(runaway_tip_error=2e-6))
    with pytest.raises(DivergenceError) as compiled:
        run(spec)
    with rollout.compiled(False), pytest.raises(DivergenceError) as reference:
        run(spec)
    assert str(compiled.value) == str(reference.value)
    assert "runaway" in str(compiled.value)


def _filtered():
    hw = load_hardware("industrial")
    return hw.with_sensor(dataclasses.replace(hw.sensor, velocity="filtered", cutoff_hz=300.0))


@pytest.mark.parametrize("spec", [RunSpec(case=2, controller="cfc", hardware=_filtered(), duration=0.01),
                                  RunSpec(case=2, controller="cfc", task="drilling", forces=True, duration=0.01),
                                  RunSpec(case=2, controller="dob-kf", duration=0.01),
                                  RunSpec(case=2, controller="scm", duration=0.01)],
                         ids=["filtered-velocity", "drilling", "dob-kf", "scm"])
def test_the_runs_it_does_not_cover_keep_the_python_loop(spec) -> None:
    loop = ClosedLoop(spec, plan_run(spec))
    assert rollout.eligible(loop) is None
    assert rollout.run_periods(loop, Recorder(loop.plan, 5, loop.controller), 5) == 0
    assert loop.k == 0


def test_dob_hw_on_its_motors_line_stays_bit_for_bit() -> None:
    # budget-drive's motors on 6 V: the line binds in the sub-steps, and dob-hw clips its command to it at its speed
    # estimate (the kernel's own clip, a period of the loop's for any other saturation)
    hw = load_hardware("budget-drive")
    motor = next(p for p in hw.actuator.parts if isinstance(p, DriveMotor))
    weak = dataclasses.replace(motor, supply_voltage=6.0)
    parts = tuple(weak if p is motor else p for p in hw.actuator.parts)
    hw = dataclasses.replace(hw, name="weak", actuator=dataclasses.replace(hw.actuator, parts=parts))
    spec = RunSpec(case=2, controller="dob-hw", forces=True, hardware=hw, duration=0.3)
    a, b = _both(spec)
    assert_same_bits(a, b)
    assert a.series["saturated"].mean() > 0.02 and a.series["at_limit"][:-1].any(axis=1).mean() > 0.02


def test_a_cached_kernel_is_not_compiled_again_in_another_process(monkeypatch) -> None:
    from vgt7sim.sim.plant import Plant

    rollout.exercise(Plant())  # compiled or loaded here: numba's cache holds it now
    assert rollout.cached()
    started: list = []
    monkeypatch.setattr(rollout.subprocess, "Popen", lambda *a, **k: started.append(a))
    rollout.compile_in_background()
    assert started == [] and rollout._background == []
    monkeypatch.setattr(rollout, "cached", lambda: False)  # a first run: one process, waited for
    monkeypatch.setattr(rollout.subprocess, "Popen", lambda *a, **k: started.append(a) or _Done())
    rollout.compile_in_background()
    assert len(started) == 1 and "rollout.exercise" in started[0][0][-1]
    rollout.wait_compiled()
    assert rollout._background == []


class _Done:
    def wait(self) -> int:
        return 0


def test_the_background_compile_imports_this_package_from_any_working_directory(tmp_path) -> None:
    """The README's commands run in the repository's root: the process that compiles the period's kernel must
    import the package the parent runs (and fill its numba cache), not a ``vgt7sim/`` folder in the working
    directory (it did, and a fresh venv's main job compiled the kernel again in both workers, about 25 s)."""
    import subprocess
    from pathlib import Path

    import vgt7sim

    decoy = tmp_path / "vgt7sim"
    decoy.mkdir()
    (decoy / "__init__.py").write_text("raise ImportError('the working directory was imported')\n")
    argv, env = rollout._background_command("import vgt7sim; print(vgt7sim.__file__)")
    done = subprocess.run(argv, env=env, cwd=tmp_path, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-500:]
    assert Path(done.stdout.strip()).resolve() == Path(vgt7sim.__file__).resolve()
