"""The plant's compiled sub-steps (vgt7sim.sim.mjstep) against the Python loop they replace, mujoco's rollout_test
style: every recorded series of a run bit for bit, under both shipped drive profiles, with a compliant screw, and with
the motor's line binding; a user's own stage keeps the Python loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import assert_same_bits

from vgt7sim import RunSpec, run
from vgt7sim.hardware import load_hardware
from vgt7sim.hardware.drive import Drive
from vgt7sim.hardware.motor import DriveMotor
from vgt7sim.sim import mjstep

pytestmark = pytest.mark.skipif(not mjstep.available(), reason="MuJoCo's C library could not be loaded")


def _both(spec: RunSpec):
    compiled = run(spec)
    with mjstep.compiled(False):
        reference = run(spec)
    return compiled, reference


@pytest.mark.parametrize(("hardware", "controller"), [("industrial-drive", "cfc"), ("budget-drive", "dob-hw")])
def test_every_series_is_the_python_loops_bit_for_bit(hardware, controller) -> None:
    a, b = _both(RunSpec(case=2, controller=controller, forces=True, hardware=hardware, duration=0.4))
    assert_same_bits(a, b)
    assert np.abs(a.series["force"]).max() > 1.0  # the drives carried the run


@pytest.mark.filterwarnings("ignore:hardware weak")  # the screw rings faster than the loops' constraints: no matter here
def test_a_compliant_screw_and_a_binding_line_stay_bit_for_bit() -> None:
    # a weak motor (its line binds in most sub-steps) behind screws of 2 N/um: the screw's give enters the speed
    hw = load_hardware("industrial-drive")
    motor = next(p for p in hw.actuator.parts if isinstance(p, DriveMotor))
    weak = dataclasses.replace(motor, supply_voltage=0.5)
    parts = tuple(weak if p is motor else p for p in hw.actuator.parts)
    hw = dataclasses.replace(hw, name="weak", actuator=dataclasses.replace(hw.actuator, parts=parts))
    drive = Drive(reflected_inertia=[2.0] * 6 + [0.0], screw_stiffness=[2.0e6] * 6 + [0.0])
    spec = RunSpec(case=2, controller="cfc", forces=True, hardware=hw.with_part(None, drive), duration=0.05)
    a, b = _both(spec)
    assert_same_bits(a, b)
    assert a.series["at_limit"][:-1].any(axis=1).mean() > 0.5  # the line bound


def test_a_stage_of_a_users_own_keeps_the_python_loop() -> None:
    class Halved(DriveMotor):
        def apply(self, t, command, q, qd):
            return 0.5 * super().apply(t, command, q, qd)

    assert DriveMotor().compiled_substep() is not None
    assert Halved().compiled_substep() is None


def test_a_mujoco_warning_inside_the_compiled_sub_steps_is_named() -> None:
    # MuJoCo's warning callback (vgt7sim.sim.mujoco_log, Python) runs from inside the compiled call, and the plant
    # names it as it does on the Python path
    from vgt7sim.errors import DivergenceError
    from vgt7sim.sim.loop import ClosedLoop
    from vgt7sim.sim.plans import plan_run

    spec = RunSpec(case=2, hardware="industrial-drive", duration=0.01)
    loop = ClosedLoop(spec, plan_run(spec))
    loop.plant.data.qpos[:] = np.nan
    with pytest.raises(DivergenceError, match="Nan, Inf or huge value in QPOS"):
        loop.plant.step(np.zeros(7), substep=loop._substep)
