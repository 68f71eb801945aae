"""The compiled period (vgt7sim.sim.rollout) against the Python loop it replaces, mujoco's rollout_test style:
every recorded series bit for bit, for each controller it computes, with and without the task's forces; across its
chunks; the loop's state after it; hand-backs (a saturated dob-hw command, a runaway) bit for bit or with the loop's
own error; and the runs it leaves to the Python loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vgt7sim import PlantSettings, RunSpec, run
from vgt7sim.control import hdob
from vgt7sim.errors import DivergenceError
from vgt7sim.hardware.limits import DriveLimits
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


def _assert_same_bits(a, b) -> None:
    assert sorted(a.series) == sorted(b.series)
    differ = [k for k in a.series if not np.array_equal(np.asarray(a.series[k]), np.asarray(b.series[k]),
                                                           equal_nan=True)]
    assert not differ, differ


@pytest.mark.parametrize("controller", ["cfc", "dob", "dob-hw"])
@pytest.mark.parametrize(("case", "forces"), [(2, True), (1, False)])
def test_every_series_is_the_python_loops_bit_for_bit(controller, case, forces) -> None:
    spec = RunSpec(case=case, controller=controller, forces=forces, duration=0.3)
    loop = ClosedLoop(spec, plan_run(spec))
    assert rollout.eligible(loop) is not None  # the compiled path is what runs
    a, b = _both(spec)
    _assert_same_bits(a, b)
    if forces:
        assert np.abs(a.series["f_ext"]).max() > 15.0  # the cutting force acted
    assert a.series["err"].max() > 1e-7


def _manual(spec: RunSpec, plan, n: int, compiled: bool, chunk: int = rollout.CHUNK):
    """The loop after the periods to sample ``n - 1``: compiled (in chunks of ``chunk``) or by advance()."""
    loop = ClosedLoop(spec, plan)
    rec = Recorder(plan, n, loop.controller, hardware=False)
    k = 0
    if compiled:
        old, rollout.CHUNK = rollout.CHUNK, chunk
        seen: list[int] = []
        try:
            k = rollout.run_periods(loop, rec, n, seen.append)
        finally:
            rollout.CHUNK = old
        assert k == n - 1
        assert seen == list(range(chunk, n - 1, chunk))  # progress between the calls
    for j in range(k, n - 1):
        rec.record_true(j, loop.plant, plan.r[j])
        rec.act(j, loop.advance())
    return loop, rec


@pytest.mark.parametrize("controller", ["cfc", "dob", "dob-hw"])
def test_the_loops_state_after_the_compiled_periods_is_the_python_loops(controller) -> None:
    spec = RunSpec(case=2, controller=controller, forces=True, duration=0.2)
    plan = plan_run(spec)
    a, ra = _manual(spec, plan, 120, True, chunk=37)
    b, rb = _manual(spec, plan, 120, False)
    assert a.k == b.k == 119
    assert np.array_equal(a.plant.get_state(), b.plant.get_state())
    assert a.force_rng.bit_generator.state == b.force_rng.bit_generator.state  # the draws used, no more
    for key in ("q", "qd", "force", "f_ext", "err", "violation", "qpos", *(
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


def test_a_saturated_dob_hw_command_is_handed_back_bit_for_bit(monkeypatch) -> None:
    # dob-hw told of 60 N legs on an ideal plant: it clips; the kernel hands each clipped period back to the loop
    told = DriveLimits.of

    def limited(info):
        lim = told(info)
        return dataclasses.replace(lim, force_limit=np.array([60.0] * 6 + [20.0]))

    monkeypatch.setattr(hdob.DriveLimits, "of", staticmethod(limited))
    spec = RunSpec(case=2, controller="dob-hw", forces=True, duration=0.3)
    a, b = _both(spec)
    assert a.series["saturated"].any()
    _assert_same_bits(a, b)


def test_a_runaway_is_named_by_the_loops_own_check() -> None:
    spec = RunSpec(case=2, controller="cfc", forces=True, duration=0.5,
                   settings=PlantSettings(runaway_tip_error=2e-6))
    with pytest.raises(DivergenceError) as compiled:
        run(spec)
    with rollout.compiled(False), pytest.raises(DivergenceError) as reference:
        run(spec)
    assert str(compiled.value) == str(reference.value)
    assert "runaway" in str(compiled.value)


@pytest.mark.parametrize("spec", [RunSpec(case=2, controller="cfc", hardware="industrial", duration=0.01),
                                  RunSpec(case=2, controller="cfc", task="drilling", forces=True, duration=0.01),
                                  RunSpec(case=2, controller="dob-kf", duration=0.01),
                                  RunSpec(case=2, controller="scm", duration=0.01)],
                         ids=["industrial", "drilling", "dob-kf", "scm"])
def test_the_runs_it_does_not_cover_keep_the_python_loop(spec) -> None:
    loop = ClosedLoop(spec, plan_run(spec))
    assert rollout.eligible(loop) is None
    assert rollout.run_periods(loop, Recorder(loop.plan, 5, loop.controller), 5) == 0
    assert loop.k == 0
