"""The shipped control period in one compiled call: the run's periods stepped without returning to Python.

Where every part of a run is shipped and has a compiled form (``ideal`` hardware; CFC or dob-hw; no force on the
tool or eq 16's cutting force), :func:`run_periods` steps the run's periods in numba (:func:`periods`), as mujoco's
``rollout`` steps MuJoCo in C: each period records the plant's true state into the run's series, reads the
measurement, computes the controller's law (the controllers' own kernels, :func:`vgt7sim.model.kernels.
computed_force`, :func:`vgt7sim.control.kernels.observer_period`), draws the task's force (its uniform disturbance
drawn beforehand from the run's own generator, in the order the loop draws it), applies both, steps MuJoCo's C
``mj_step`` through ``ctypes`` (:mod:`vgt7sim.sim.mjstep`) and checks the plant and the runaway bounds. The
arithmetic is the Python loop's, operation for operation: every series equal bit for bit
(``tests/sim/test_rollout.py``).

The Python loop (:class:`~vgt7sim.sim.loop.ClosedLoop`) stays the reference, and the path for every part a user
writes or the kernel does not cover (other hardware, a supervisor, a controller's error). Anything unusual hands the
run back to it: a state the model's kernel refuses or a saturated dob-hw command before the period changes anything
(the loop then computes that period and names any error itself), a failed check after the step (the loop's own checks
then raise the error with its message). :func:`compiled` turns this path off (``with compiled(False): ...``), as
:func:`vgt7sim.sim.mjstep.compiled` turns off every compiled plant path.

The kernels are :mod:`vgt7sim.sim.period_kernels`'.
"""

from __future__ import annotations

import contextlib
import math
from collections import deque
from collections.abc import Callable, Iterator

import numpy as np

from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.dob import DisturbanceObserverControl
from vgt7sim.control.hdob import HardwareObserverControl
from vgt7sim.hardware.actuators import IdealActuator
from vgt7sim.hardware.sensors import IdealSensor
from vgt7sim.sim import mjstep
from vgt7sim.sim.period_kernels import BAIL, CFC, CHECK, DOB, DOB_HW, END, periods
from vgt7sim.sim.plant import MAX_CTRL

__all__ = ["BAIL", "CHECK", "END", "compiled", "eligible", "enabled", "exercise", "run_periods"]

#: periods per compiled call between progress reports
CHUNK = 2000
_enabled = [True]


def enabled() -> bool:
    """Whether runs take the compiled period where they can (:func:`compiled`, and the plant's compiled paths on)."""
    return _enabled[0] and mjstep.enabled() and mjstep.MJ_OBJECTVELOCITY is not None


@contextlib.contextmanager
def compiled(on: bool) -> Iterator[None]:
    """Within the block, runs take the compiled period (True, the default) or the Python loop (False)."""
    before = _enabled[0]
    _enabled[0] = bool(on)
    try:
        yield
    finally:
        _enabled[0] = before


def _writable(a: np.ndarray) -> np.ndarray:
    """``a`` as a writable C-contiguous float array (one type for the kernel: a copy where it is not)."""
    return a if a.flags.writeable and a.flags.c_contiguous and a.dtype == np.float64 else np.array(a, dtype=float)


def _controller_kind(ctl) -> int | None:
    """The kernel's code for the run's controller, or None where it has no compiled law here."""
    model = getattr(ctl, "model", None)
    if model is None or model.kernel_inputs is None or model.drive is not None:
        return None
    if type(ctl) is ComputedForceControl:
        return CFC
    if type(ctl) is DisturbanceObserverControl and ctl._prev_qd is None:
        return DOB
    if (type(ctl) is HardwareObserverControl and not ctl._started and ctl._compiled() is not None
            and ctl.limits.force_constant is None):
        return DOB_HW
    return None


def eligible(loop) -> int | None:
    """The controller's code where the whole period of ``loop`` (a fresh :class:`~vgt7sim.sim.loop.ClosedLoop`) has
    a compiled form, else None."""
    plant = loop.plant
    if not (enabled() and loop.k == 0 and loop.resolved.hardware.ideal and loop.supervisor is None):
        return None
    if type(loop.sensor) is not IdealSensor or type(loop.actuator) is not IdealActuator:
        return None
    if plant.drives or loop._substep is not None or plant._screw.size or loop._motor_side:
        return None
    form = getattr(loop.force_model, "compiled_form", None) if loop.forces_on else None
    if loop.forces_on and (form is None or form() is None):
        return None
    return _controller_kind(loop.controller)


def run_periods(loop, rec, n: int, progress: Callable[[int], None] | None = None) -> int:
    """Step the first periods of a run compiled: from sample 0 up to sample ``n - 1`` (whose true state the loop
    records), writing ``rec``'s series, as the loop's :meth:`~vgt7sim.sim.loop.ClosedLoop.advance` and the
    recorder would. Returns the sample the Python loop goes on from (0: nothing compiled; ``n - 1``: every period
    done). ``progress(k)`` is called between compiled calls."""
    kind = eligible(loop)
    if kind is None or n < 2:
        return 0
    plant, ctl, s = loop.plant, loop.controller, rec.series
    forces = loop.forces_on
    saved = loop.force_rng.bit_generator.state
    f0, eta, v_min = loop.force_model.compiled_form() if forces else (0.0, 0.0, 0.0)
    draws = loop.force_rng.uniform(-eta, eta, (n - 1, 3)) if forces else np.zeros((0, 3))
    fns, m_ptr, d_ptr, arrays, index = _plant_arguments(plant)
    viol = plant.diverged_violation
    consts = (int(plant._tip), int(plant._ee), int(plant._substeps), loop._q_mid, loop._q_half,
              float(loop._max_err2), math.inf if viol is None else float(viol), float(MAX_CTRL))
    plan = loop.plan
    desired = (_writable(plan.q), _writable(plan.qd), _writable(plan.qdd), _writable(plan.r))
    axis = s["tool_axis"] if rec.tool_axis else np.zeros((0, 3))
    out = (s["q"], s["qd"], s["r_tip"], s["err"], s["violation"], s["qpos"], s["force"], s["f_ext"], axis)
    zero = np.zeros(7) if loop._zero is None else np.asarray(loop._zero, dtype=float)
    geom, bodies = ctl.model.kernel_inputs
    law = tuple(_writable(np.asarray(a)) for a in (ctl.kp, ctl.kv, geom, bodies, zero))
    hw, fifo, started = _observer(ctl, kind, s, n)
    dob = _dob(ctl, kind, s)
    k, why = 0, END
    while k < n - 1 and why == END:
        stop = min(n - 1, k + CHUNK)
        k, why = periods(fns, m_ptr, d_ptr, arrays, index, consts, desired, out, kind, law, hw,
                         dob, forces, f0, v_min, draws, k, stop)
        if progress is not None and why == END and k < n - 1:
            progress(k)
    loop.force_rng.bit_generator.state = saved  # the draws the periods done used, and no more
    if forces and k:
        loop.force_rng.uniform(-eta, eta, (k, 3))
    loop.k, loop._observed, plant._violation = k, None, None
    if kind in (CFC, DOB):
        s["kp_norm"][:k], s["kv_norm"][:k] = ctl._kp_norm, ctl._kv_norm
    if kind == DOB and dob[3][0]:  # dob as its own step() leaves it
        ctl._prev_qd, ctl._prev_cmd, ctl._estimate = dob[0].copy(), dob[1].copy(), dob[2].copy()
    elif kind == DOB_HW and started[0]:  # dob-hw as its own step() leaves it
        ctl._started, ctl._a_prev = True, loop._qdd[k - 1]
        ctl._queued = deque(fifo[i].copy() for i in range(fifo.shape[0]))
    if why == CHECK:  # the loop's checks name what failed (they raise)
        plant._check()
        loop._check_runaway()
    return k


def _plant_arguments(plant) -> tuple:
    """The plant's part of :func:`periods`' arguments: MuJoCo's functions, its model and data, views of the data's
    buffers and the plant's indices into them."""
    d = plant.data
    fns = (mjstep.MJ_STEP, mjstep.MJ_KINEMATICS, mjstep.MJ_COMPOS, mjstep.MJ_COMVEL, mjstep.MJ_OBJECTVELOCITY)
    arrays = (d.qpos, d.qvel, d.site_xpos, d.xipos, d.xfrc_applied, d.ctrl, d.site_xmat, d.warning.number,
              plant._warn_seen.astype(np.int64))
    index = (plant._act_q.astype(np.int64), plant._act_v.astype(np.int64), plant._qadr.astype(np.int64),
             plant._eq_a.astype(np.int64), plant._eq_b.astype(np.int64))
    return fns, plant.model._address, d._address, arrays, index


def exercise(plant) -> None:
    """Compile (or load) :func:`periods` with the argument types of a run, stepping no period of ``plant``."""
    if not enabled():
        return
    fns, m_ptr, d_ptr, arrays, index = _plant_arguments(plant)
    z7, plan = np.zeros(7), np.zeros((2, 7))
    consts = (0, 0, 1, z7, z7.copy(), 1.0, 1.0, 1.0)
    desired = (plan, plan.copy(), plan.copy(), np.zeros((2, 3)))
    out = (plan.copy(), plan.copy(), np.zeros((2, 3)), np.zeros(2), np.zeros(2), np.zeros((2, 15)), plan.copy(),
           np.zeros((2, 3)), np.zeros((0, 3)))
    hw = (*_placeholder_groups(), np.zeros((7, 4)), np.zeros((1, 7)), 0, 1.0, z7.copy(), np.zeros(1, dtype=np.bool_),
          z7.copy(), z7.copy(), np.zeros((0, 7)), np.zeros(0, dtype=np.bool_))
    law = (np.zeros((7, 7)), np.zeros((7, 7)), np.zeros(7), np.zeros((1, 14)), z7.copy())
    periods(fns, m_ptr, d_ptr, arrays, index, consts, desired, out, CFC, law, hw, _dob(None, CFC, {}), False, 0.0,
            0.0, np.zeros((0, 3)), 0, 0)


def _observer(ctl, kind: int, series: dict, n: int) -> tuple:
    """dob-hw's arguments of :func:`periods` (arrays of the right types, unused, for CFC), its queue and whether it
    has started."""
    started = np.zeros(1, dtype=np.bool_)
    if kind != DOB_HW:
        packed = _placeholder_groups()
        fifo = np.zeros((1, 7))
        return (*packed, np.zeros((7, 4)), fifo, 0, 1.0, np.zeros(7), started, np.zeros(7), np.zeros(7),
                np.zeros((0, 7)), np.zeros(0, dtype=np.bool_)), fifo, started
    delay = int(ctl.delay)
    fifo = np.zeros((delay + 1, 7))
    lo, hi = ctl.limits.interval(np.zeros(7))
    hw = (*ctl._compiled(), ctl._X, fifo, delay, float(ctl.period), np.zeros(7), started,
          np.array(lo, dtype=float), np.array(hi, dtype=float), series["disturbance"], series["saturated"])
    return hw, fifo, started


def _dob(ctl, kind: int, series: dict) -> tuple:
    """dob's arguments of :func:`periods`: its last measured velocity, command and estimate, whether it has
    started, its blend and period, the series it writes (empty for another controller)."""
    if kind != DOB:
        return (np.zeros(7), np.zeros(7), np.zeros(7), np.zeros(1, dtype=np.bool_), 1.0, 1.0, np.zeros((0, 7)),
                np.zeros((0, 3)))
    return (np.zeros(7), np.zeros(7), np.array(ctl._estimate, dtype=float), np.zeros(1, dtype=np.bool_),
            float(ctl._blend), float(ctl.period), series["disturbance"], series["f_tip_est"])


def _placeholder_groups() -> tuple:
    """Arrays of the types of dob-hw's packed groups (:func:`vgt7sim.control.hdob._packed`), for a CFC run."""
    m4 = np.zeros((7, 4, 4))
    return (m4, np.zeros((7, 4)), np.zeros((7, 4, 2)), np.zeros((7, 3)), m4.copy(), np.zeros((7, 1, 4)),
            np.full(7, 3, dtype=np.int64), np.zeros(7, dtype=np.bool_), np.zeros(7, dtype=np.bool_), np.zeros(7))
