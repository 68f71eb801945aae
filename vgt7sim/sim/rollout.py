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
import glob
import hashlib
import math
import os
import subprocess
import sys
from collections import deque
from collections.abc import Callable
from types import SimpleNamespace

import numpy as np

import vgt7sim.linalg as linalg
from vgt7sim.control import kernels as control_kernels
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.dob import DisturbanceObserverControl
from vgt7sim.control.hdob import HardwareObserverControl
from vgt7sim.errors import HardwareError
from vgt7sim.hardware.actuators import ActuatorChain, ComputationDelay, IdealActuator
from vgt7sim.hardware.sensors import Encoders, IdealSensor
from vgt7sim.model import kernels as model_kernels
from vgt7sim.model.dynamics import COULOMB_VELOCITY, DriveModel
from vgt7sim.sim import mjstep, period_kernels, stage_kernels
from vgt7sim.sim.period_kernels import BAIL, CFC, CHECK, DOB, DOB_HW, END, MOTOR, NO_POLICY, periods
from vgt7sim.sim.plant import MAX_CTRL

__all__ = ["BAIL", "CHECK", "END", "compiled", "eligible", "enabled", "exercise", "run_periods"]

#: periods per compiled call between progress reports
CHUNK = 2000
_enabled = [True]


def enabled() -> bool:
    """Whether runs take the compiled period where they can (:func:`compiled`, and the plant's compiled paths on)."""
    return _enabled[0] and mjstep.enabled() and mjstep.MJ_OBJECTVELOCITY is not None


def compiled(on: bool):
    """Within the block, runs take the compiled period (True, the default) or the Python loop (False)."""
    return mjstep.switched(_enabled, on)


#: one type for the kernel: a writable C-ordered float64 array (a copy where it is not)
_writable = linalg.kernel_array


def _controller_kind(ctl) -> int | None:
    """The kernel's code for the run's controller, or None where it has no compiled law here."""
    model = getattr(ctl, "model", None)
    if model is None or model.kernel_inputs is None or (model.drive is not None and type(model.drive) is not DriveModel):
        return None
    if type(ctl) is ComputedForceControl:
        return CFC
    if type(ctl) is DisturbanceObserverControl and ctl._prev_qd is None:
        return DOB
    if type(ctl) is HardwareObserverControl and not ctl._started and ctl._compiled() is not None:
        return DOB_HW
    return None


def _hardware_compiled(loop) -> bool:
    """Whether the run's sensor, actuator stages and drives have a compiled form: the ideal parts or encoders (a
    true or differenced velocity), at most a computation delay acting once per period, drives that MuJoCo models in
    closed form (force limits, lag), neither a screw's give nor a stage in the plant's sub-steps."""
    sensor, actuator, plant = loop.sensor, loop.actuator, loop.plant
    motor = loop._substep is not None  # the drive motors alone in the sub-steps: compiled (vgt7sim.sim.mjstep)
    if motor and not (getattr(loop._substep, "motor", None) is not None and len(loop.actuator._in_plant) == 1):
        return False
    if plant._screw.size or loop._motor_side or not (plant._closed_form or motor):
        return False
    if type(sensor) is not IdealSensor and not (type(sensor) is Encoders and sensor.velocity in ("true", "difference")
                                                 and sensor._prev is None):
        return False
    if type(actuator) is IdealActuator:
        return True
    stages = getattr(actuator, "_per_period", None)
    return type(actuator) is ActuatorChain and (not stages or (
        len(stages) == 1 and type(stages[0]) is ComputationDelay and not stages[0]._queue))


def eligible(loop) -> int | None:
    """The controller's code where the whole period of ``loop`` (a fresh :class:`~vgt7sim.sim.loop.ClosedLoop`) has
    a compiled form, else None."""
    if not (enabled() and loop.k == 0 and loop.supervisor is None and _hardware_compiled(loop)):
        return None
    form = getattr(loop.force_model, "compiled_form", None) if loop.forces_on else None
    if loop.forces_on and (form is None or form() is None):
        return None
    return _controller_kind(loop.controller)


def _sensor_arguments(loop, rec, n: int) -> tuple:
    """The sensor's part of :func:`periods`' arguments (its noise drawn beforehand from the run's source: the
    caller puts the source back), the plant's clock, and the series of what the hardware measured and was told."""
    sensor, s = loop.sensor, rec.series
    z7, b7 = np.zeros(7), np.zeros(7, dtype=np.bool_)
    enc = type(sensor) is Encoders
    noisy = enc and sensor._noisy
    normals = loop.sensor_rng.normal(0.0, 1.0, (n, 7)) if noisy else np.zeros((0, 7))
    measured = (s["q_meas"], s["qd_meas"], s["force_cmd"]) if rec.hardware else (np.zeros((0, 7)),) * 3
    if not enc:
        return (False, z7, False, z7.copy(), False, np.ones(7), b7, False, normals, np.zeros(2), np.zeros((2, 7)),
                np.array([loop.plant.time]), float(loop.plant.model.opt.timestep), *measured)
    return (True, _writable(sensor.offset), bool(sensor._offset), _writable(sensor.noise), bool(noisy),
            _writable(sensor._res), np.array(sensor._quantized, dtype=np.bool_), sensor.velocity == "difference",
            normals, np.zeros(2), np.zeros((2, 7)), np.array([loop.plant.time]),
            float(loop.plant.model.opt.timestep), *measured)


def _drive_arguments(loop, rec, n: int) -> tuple:
    """The delay's and the drives' part of :func:`periods`' arguments."""
    plant, stages = loop.plant, getattr(loop.actuator, "_per_period", ())
    delay = int(stages[0].periods) if stages else 0
    lim = rec.series["at_limit"] if rec.limits else np.zeros((0, 7), dtype=np.bool_)
    return (delay, np.zeros((max(delay, 1), 7)), np.zeros(1, dtype=np.bool_), bool(plant.drives),
            bool(plant._any_lag), np.array(plant._lagged, dtype=np.bool_), plant._act_adr.astype(np.int64),
            plant.data.act, _writable(plant._start), _writable(plant.force_limit), _writable(plant._neg_limit),
            _writable(plant._bound), _writable(plant._decay), _writable(plant._mean_decay), _writable(plant._mean), lim,
            _motor_arguments(loop))


def _motor_arguments(loop) -> tuple:
    """The drive motors' part of :func:`periods`' arguments (:meth:`~vgt7sim.hardware.motor.DriveMotor.
    compiled_substep`'s line), zeros where none acts in the sub-steps."""
    plant, motor = loop.plant, getattr(getattr(loop, "_substep", None), "motor", None)
    kt, voltage, resistance = motor if motor is not None else (np.zeros(7), 0.0, 1.0)
    return (motor is not None, _writable(np.asarray(kt, dtype=float)), float(voltage), float(resistance),
            plant.data.actuator_force, _writable(plant._bound), np.zeros(7), np.zeros(7, dtype=np.bool_),
            np.zeros(0, dtype=np.int64), np.zeros(2))


def run_periods(loop, rec, n: int, progress: Callable[[int], None] | None = None) -> int:
    """Step the periods of a run compiled: from sample 0 up to sample ``n - 1`` (whose true state the loop records),
    writing ``rec``'s series as the loop's :meth:`~vgt7sim.sim.loop.ClosedLoop.advance` and the recorder would. A
    period the kernel hands back is the loop's own (its error, if any, raised from there), then the kernel goes on.
    Returns the sample the Python loop goes on from (0: nothing compiled here; else ``n - 1``). ``progress(k)`` is
    called between compiled calls."""
    kind = eligible(loop)
    if kind is None or n < 2:
        return 0
    args = _Arguments(loop, rec, n, kind)
    k = 0
    while k < n - 1:
        k, why = args.call(k, min(n - 1, k + CHUNK))
        if why == END:
            if progress is not None and k < n - 1:
                progress(k)
            continue
        args.store(k)  # the loop's objects as its own periods would have left them
        if why == MOTOR:  # as the plant's compiled sub-steps name it
            t0, sub = args.drive[16][9]
            raise HardwareError(f"actuator stage DriveMotor returned a non-finite force in the sub-step at "
                                f"t = {t0 + sub * float(loop.plant.model.opt.timestep):.6f} s")
        if why == CHECK:  # the loop's checks name what failed (they raise)
            loop.plant._check()
            loop._check_runaway()
        else:  # BAIL: the loop computes this period itself
            rec.record_true(k, loop.plant, loop.plan.r[k])
            rec.act(k, loop.advance())
            k += 1
        args.load()
    args.store(k)
    return k


class _Arguments:
    """:func:`periods`' arguments for one run, built from the loop's objects (:meth:`load` again after a period of
    the loop's own), and the loop's objects brought up to date from them (:meth:`store`)."""

    def __init__(self, loop, rec, n: int, kind: int, mode: int = NO_POLICY) -> None:
        self.loop, self.rec, self.kind = loop, rec, kind
        self.policy = (mode, np.zeros(7), np.zeros(7))
        plant, ctl, s = loop.plant, loop.controller, rec.series
        self.force_saved = loop.force_rng.bit_generator.state
        self.f0, self.eta, self.v_min = loop.force_model.compiled_form() if loop.forces_on else (0.0, 0.0, 0.0)
        self.draws = loop.force_rng.uniform(-self.eta, self.eta, (n - 1, 3)) if loop.forces_on else np.zeros((0, 3))
        self.fns, self.m_ptr, self.d_ptr, self.arrays, self.index = _plant_arguments(plant)
        viol = plant.diverged_violation
        self.consts = (int(plant._tip), int(plant._ee), int(plant._substeps), loop._q_mid, loop._q_half,
                       float(loop._max_err2), math.inf if viol is None else float(viol), float(MAX_CTRL))
        plan = loop.plan
        self.desired = (_writable(plan.q), _writable(plan.qd), _writable(plan.qdd), _writable(plan.r))
        axis = s["tool_axis"] if rec.tool_axis else np.zeros((0, 3))
        self.out = (s["q"], s["qd"], s["r_tip"], s["err"], s["violation"], s["qpos"], s["force"], s["f_ext"], axis)
        zero = np.zeros(7) if loop._zero is None else np.asarray(loop._zero, dtype=float)
        geom, bodies = ctl.model.kernel_inputs
        self.law = (*(_writable(np.asarray(a)) for a in (ctl.kp, ctl.kv, geom, bodies, zero)), _drive_model(ctl.model))
        self.hw, self.fifo, self.started = _observer(ctl, kind, s, n)
        self.dob = _dob(ctl, kind, s)
        self.sensor_saved = loop.sensor_rng.bit_generator.state
        self.sensor, self.drive = _sensor_arguments(loop, rec, n), _drive_arguments(loop, rec, n)

    def call(self, k0: int, k1: int) -> tuple[int, int]:
        return periods(self.fns, self.m_ptr, self.d_ptr, self.arrays, self.index, self.consts, self.desired,
                       self.out, self.kind, self.law, self.hw, self.dob, self.sensor, self.drive, self.loop.forces_on,
                       self.f0, self.v_min, self.draws, self.policy, k0, k1)

    def item(self) -> tuple:
        """:func:`periods`' arguments but the periods, as one tuple (an environment's batch holds them)."""
        return (self.fns, self.m_ptr, self.d_ptr, self.arrays, self.index, self.consts, self.desired, self.out,
                self.kind, self.law, self.hw, self.dob, self.sensor, self.drive, self.loop.forces_on, self.f0,
                self.v_min, self.draws, self.policy)

    def store(self, k: int) -> None:
        """The loop at sample ``k``: its random sources drawn from as far as ``k`` periods draw, its sensor's,
        delay's, drives' and controller's state as its own periods leave them."""
        loop, ctl, sensor, drive = self.loop, self.loop.controller, self.sensor, self.drive
        loop.force_rng.bit_generator.state = self.force_saved
        if loop.forces_on and k:
            loop.force_rng.uniform(-self.eta, self.eta, (k, 3))
        if sensor[4]:
            loop.sensor_rng.bit_generator.state = self.sensor_saved
            if k:
                loop.sensor_rng.normal(0.0, 1.0, (k, 7))
        prev_t, prev = sensor[9], sensor[10]
        if sensor[0] and sensor[7] and prev_t[1]:
            loop.sensor._prev = (float(prev_t[0]), prev[0].copy(), prev[1].copy())
        if drive[0] and drive[2][0]:
            loop.actuator._per_period[0]._queue = deque(drive[1][i].copy() for i in range(drive[0]))
        s = self.rec.series
        if drive[3] and k:  # the plant's record of its last period
            loop.plant.applied_force = s["force"][k - 1].copy()
            loop.plant.at_limit = s["at_limit"][k - 1].copy() if self.rec.limits else np.zeros(7, dtype=bool)
        loop.k, loop._observed, loop.plant._violation = k, None, None
        if self.kind in (CFC, DOB):
            s["kp_norm"][:k], s["kv_norm"][:k] = ctl._kp_norm, ctl._kv_norm
        if self.kind == DOB and self.dob[3][0]:
            ctl._prev_qd, ctl._prev_cmd, ctl._estimate = (x.copy() for x in self.dob[:3])
        elif self.kind == DOB_HW and self.started[0]:
            ctl._started, ctl._a_prev = True, np.array(self.hw[14])
            ctl._queued = deque(self.fifo[i].copy() for i in range(self.fifo.shape[0]))

    def load(self) -> None:
        """The arguments from the loop's objects after a period of its own."""
        loop, ctl, sensor, drive = self.loop, self.loop.controller, self.sensor, self.drive
        sensor[11][0] = loop.plant.time
        prev = getattr(loop.sensor, "_prev", None)
        if sensor[0] and sensor[7] and prev is not None:
            sensor[9][:] = prev[0], 1.0
            sensor[10][0], sensor[10][1] = prev[1], prev[2]
        if drive[0]:
            queue = loop.actuator._per_period[0]._queue
            drive[2][0] = bool(queue)
            for i, x in enumerate(queue):
                drive[1][i] = x
        if self.kind == DOB and ctl._prev_qd is not None:
            self.dob[0][:], self.dob[1][:], self.dob[2][:] = ctl._prev_qd, ctl._prev_cmd, ctl._estimate
            self.dob[3][0] = True
        elif self.kind == DOB_HW and ctl._started:
            self.started[0] = True
            self.hw[14][:] = ctl._a_prev
            for i, x in enumerate(ctl._queued):
                self.fifo[i] = x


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


_background: list = []


def cached() -> bool:
    """Whether numba's cache holds :func:`periods` (checked against its callees' sources at import)."""
    try:
        return os.path.exists(periods._cache._cache_file._index_path)
    except AttributeError:  # another numba
        return False


def compile_in_background() -> None:
    """Start compiling :func:`periods` in another process, beside other work (the kernels' warm-up, the planning):
    on 2 cores its compile then costs no wall time; :func:`wait_compiled` waits for it before the runs that need it.
    Nothing where the compiled path is off, the kernel is cached already or no process can be started."""
    if not enabled() or compiling() or cached():
        return
    argv, env = _background_command("from vgt7sim.sim.plant import Plant; from vgt7sim.sim import rollout; "
                                    "rollout.exercise(Plant())")
    with contextlib.suppress(OSError):
        _background.append(subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))


def _background_command(code: str) -> tuple[list[str], dict[str, str]]:
    """The command and environment that run ``code`` in a Python process importing this very package (and so
    filling its numba cache), wherever it is started: ``-P`` keeps the working directory off ``sys.path`` (the
    README's commands run in the repository's root, whose ``vgt7sim/`` folder would otherwise be imported, and
    its cache filled, instead of the installed package's)."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)}
    return [sys.executable, "-P", "-c", code], env


def compiling() -> bool:
    """Whether :func:`compile_in_background`'s process is still at work (one that has ended is forgotten)."""
    _background[:] = [p for p in _background if p.poll() is None]
    return bool(_background)


def wait_compiled() -> None:
    """Wait for :func:`compile_in_background` (a failed one is no matter: the runs compile it themselves)."""
    while _background:
        _background.pop().wait()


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
          z7.copy(), z7.copy(), np.zeros((0, 7)), np.zeros(0, dtype=np.bool_), False, False, z7.copy(), 0.0, 1.0,
          z7.copy())
    law = (np.zeros((7, 7)), np.zeros((7, 7)), np.zeros(7), np.zeros((1, 14)), z7.copy(), _drive_model(None))
    loop = SimpleNamespace(sensor=IdealSensor(), actuator=IdealActuator(), plant=plant, sensor_rng=None)
    rec = SimpleNamespace(series={}, hardware=False, limits=False)
    periods(fns, m_ptr, d_ptr, arrays, index, consts, desired, out, CFC, law, hw, _dob(None, CFC, {}),
            _sensor_arguments(loop, rec, 2), _drive_arguments(loop, rec, 2), False, 0.0, 0.0, np.zeros((0, 3)),
            (NO_POLICY, z7.copy(), z7.copy()), 0, 0)


def _observer(ctl, kind: int, series: dict, n: int) -> tuple:
    """dob-hw's arguments of :func:`periods` (arrays of the right types, unused, for CFC), its queue and whether it
    has started."""
    started = np.zeros(1, dtype=np.bool_)
    if kind != DOB_HW:
        packed = _placeholder_groups()
        fifo = np.zeros((1, 7))
        hw = (*packed, np.zeros((7, 4)), fifo, 0, 1.0, np.zeros(7), started, np.zeros(7), np.zeros(7),
              np.zeros((0, 7)), np.zeros(0, dtype=np.bool_), False, False, np.zeros(7), 0.0, 1.0, np.zeros(7))
        return hw, fifo, started
    delay = int(ctl.delay)
    fifo = np.zeros((delay + 1, 7))
    lo, hi = ctl.limits.interval(np.zeros(7))
    hw = (*ctl._compiled(), ctl._X, fifo, delay, float(ctl.period), np.zeros(7), started,
          np.array(lo, dtype=float), np.array(hi, dtype=float), series["disturbance"], series["saturated"],
          ctl.opts["saturation"] == "clip", *_line(ctl.limits))
    return hw, fifo, started


def _dob(ctl, kind: int, series: dict) -> tuple:
    """dob's arguments of :func:`periods`: its last measured velocity, command and estimate, whether it has
    started, its blend and period, the series it writes (empty for another controller)."""
    if kind != DOB:
        return (np.zeros(7), np.zeros(7), np.zeros(7), np.zeros(1, dtype=np.bool_), 1.0, 1.0, np.zeros((0, 7)),
                np.zeros((0, 3)))
    return (np.zeros(7), np.zeros(7), np.array(ctl._estimate, dtype=float), np.zeros(1, dtype=np.bool_),
            float(ctl._blend), float(ctl.period), series["disturbance"], series["f_tip_est"])


def _line(limits) -> tuple:
    """dob-hw's limits for the kernel: whether a motor line acts, its ``k``, ``V``, ``R`` and the force limits."""
    limit = _writable(np.asarray(limits.force_limit, dtype=float))
    if limits.force_constant is None:
        return False, np.zeros(7), 0.0, 1.0, limit
    return (True, _writable(np.asarray(limits.force_constant, dtype=float)), float(limits.voltage),
            float(limits.resistance), limit)


def _drive_model(model) -> tuple:
    """The drive the controller's model believes, for the kernel: ``(believed, inertia, viscous, coulomb, v)``."""
    drive = getattr(model, "drive", None)
    if drive is None:
        return False, np.zeros(7), np.zeros(7), np.zeros(7), float(COULOMB_VELOCITY)
    return (True, *(_writable(np.asarray(getattr(drive, a), dtype=float)) for a in ("inertia", "viscous", "coulomb")),
            float(COULOMB_VELOCITY))


def _placeholder_groups() -> tuple:
    """Arrays of the types of dob-hw's packed groups (:func:`vgt7sim.control.hdob._packed`), for a CFC run."""
    m4 = np.zeros((7, 4, 4))
    return (m4, np.zeros((7, 4)), np.zeros((7, 4, 2)), np.zeros((7, 3)), m4.copy(), np.zeros((7, 1, 4)),
            np.full(7, 3, dtype=np.int64), np.zeros(7, dtype=np.bool_), np.zeros(7, dtype=np.bool_), np.zeros(7))


#: the files whose numba caches hold :func:`periods` (its own, and :mod:`vgt7sim.sim.envstep`'s batch, which links it)
_CALLERS = ("period_kernels", "stage_kernels", "envstep")


def _fresh_cache() -> None:
    """Drop the numba caches of :data:`_CALLERS` when a kernel they call has changed (numba checks a kernel's own
    file only, and a caller's cache holds its callees' code): a fingerprint of the sources is kept beside them."""
    here = os.path.dirname(os.path.abspath(__file__))
    deps = [model_kernels.__file__, control_kernels.__file__, linalg.__file__, mjstep.__file__,
            stage_kernels.__file__, period_kernels.__file__, os.path.join(here, "envstep.py")]
    digest = hashlib.sha256(b"".join(open(p, "rb").read() for p in deps)).hexdigest()
    try:
        folder = periods._cache._cache_path
    except AttributeError:  # another numba: nothing to guard
        return
    stamp = os.path.join(folder, "period_kernels.deps")
    try:
        with open(stamp) as fh:
            if fh.read() == digest:
                return
    except OSError:
        pass
    with contextlib.suppress(OSError):
        for name in _CALLERS:
            for path in glob.glob(os.path.join(folder, f"{name}.*.nb[ic]")):
                os.remove(path)
        os.makedirs(folder, exist_ok=True)
        with open(stamp, "w") as fh:
            fh.write(digest)


_fresh_cache()
