"""MuJoCo's ``mj_step`` called from compiled code: the plant's sub-steps in one numba call where every stage that acts
in them is shipped.

A stage that acts in every plant sub-step (the drive motors' torque-speed line, :mod:`vgt7sim.hardware.motor`) cannot
be handed to MuJoCo: it clamps the command before the drives' lag, at a bound that moves with the speed, which no
actuator attribute expresses. So the plant steps MuJoCo one sub-step at a time with the stage between, and in Python
that costs more than the sub-steps themselves. Here the same loop is one compiled call (:func:`motor_substeps`): the
stage's arithmetic, operation for operation, then MuJoCo's own C ``mj_step`` on the same ``mjModel`` and ``mjData``
(through ``ctypes``, the library the bindings load), so its results are the Python loop's, bit for bit
(``tests/sim/test_mjstep.py`` holds every series of a run to it).

MuJoCo's warnings reach their Python handler (:mod:`vgt7sim.sim.mujoco_log`) from inside the call, and the plant
names them as on the Python path (tested). A fatal MuJoCo error (``mju_error``: an arena out of memory) cannot be
turned into an exception through ``ctypes`` and would end the process; the shipped models never raise one.

The Python loop stays the reference, and the path for any stage a user writes; :func:`compiled` turns this path off
(``with compiled(False): ...``) to compare. Where the library cannot be found (a build of MuJoCo without it beside the
bindings) the Python loop runs.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
from collections.abc import Iterator

import mujoco
import numba
import numpy as np

from vgt7sim.errors import HardwareError

__all__ = ["available", "compiled", "enabled", "motor_substeps", "plant_substeps"]


def _load_library():
    """MuJoCo's C library as the bindings load it (``ctypes.CDLL``), or None where it cannot be found."""
    folder = os.path.dirname(mujoco.__file__)
    names = [f"libmujoco.so.{mujoco.__version__}", "libmujoco.so", f"libmujoco.{mujoco.__version__}.dylib"]
    for name in names:
        path = os.path.join(folder, name)
        if not os.path.exists(path):
            continue
        try:
            lib = ctypes.CDLL(path)
            lib.mj_step  # noqa: B018 - the one the plant needs: a library without it is no use
        except (OSError, AttributeError):
            continue
        return lib
    return None


def _function(lib, name: str, *argtypes):
    """The C function ``name`` of ``lib`` with its argument types and no result, or None."""
    fn = getattr(lib, name, None) if lib is not None else None
    if fn is not None:
        fn.argtypes = list(argtypes)
        fn.restype = None
    return fn


_LIB = _load_library()
_P, _I = ctypes.c_void_p, ctypes.c_int
#: ``mj_step(m, d)``, ``mj_kinematics``, ``mj_comPos``, ``mj_comVel`` (m, d) and
#: ``mj_objectVelocity(m, d, objtype, objid, res[6], flg_local)`` as ctypes functions (None without the library)
MJ_STEP = _function(_LIB, "mj_step", _P, _P)
MJ_KINEMATICS = _function(_LIB, "mj_kinematics", _P, _P)
MJ_COMPOS = _function(_LIB, "mj_comPos", _P, _P)
MJ_COMVEL = _function(_LIB, "mj_comVel", _P, _P)
MJ_OBJECTVELOCITY = _function(_LIB, "mj_objectVelocity", _P, _P, _I, _I, _P, _I)
_enabled = [True]


def available() -> bool:
    """Whether MuJoCo's C ``mj_step`` could be loaded (the compiled path can run)."""
    return MJ_STEP is not None


def enabled() -> bool:
    """Whether the plant takes the compiled path where it can (:func:`compiled`)."""
    return _enabled[0] and MJ_STEP is not None


@contextlib.contextmanager
def switched(flag: list, on: bool) -> Iterator[None]:
    """Within the block, the one-element ``flag`` of a compiled path holds ``on`` (put back after it)."""
    before = flag[0]
    flag[0] = bool(on)
    try:
        yield
    finally:
        flag[0] = before


def compiled(on: bool):
    """Within the block, the plant takes the compiled path (True, the default) or the Python reference (False)."""
    return switched(_enabled, on)


def plant_substeps(plant, command: np.ndarray, motor: tuple, total: np.ndarray, limited: np.ndarray) -> None:
    """A :class:`~vgt7sim.sim.plant.Plant`'s period of sub-steps with the motor stage ``motor = (k, V, R)``
    (:meth:`~vgt7sim.hardware.motor.DriveMotor.compiled_substep`) before each, compiled: ``total`` and ``limited``
    filled as the plant's Python loop fills them."""
    m, d = plant.model, plant.data
    t0 = float(d.time)
    s = motor_substeps(MJ_STEP, m._address, d._address, plant._ctrl_v, plant._qvel_v, plant._act_v, plant._screw,
                       plant._screw_v, plant._force_v, plant._bound, command, *motor, plant._substeps, total, limited)
    if s >= 0:
        raise HardwareError(f"actuator stage DriveMotor returned a non-finite force in the sub-step at "
                            f"t = {t0 + s * float(m.opt.timestep):.6f} s")


@numba.njit(nogil=True, cache=True)
def motor_substeps(step, m_ptr, d_ptr, ctrl, qvel, act_v, screw, screw_v, actuator_force, bound, command, k,
                   voltage, resistance, n_sub, total, limited):  # pragma: no cover - compiled
    """``n_sub`` sub-steps with the drive motors' clamp before each: the command clamped to ``(F_min, F_max)`` at
    the true joint speeds (:func:`~vgt7sim.hardware.motor.torque_speed_limits`, the same operations), written to
    MuJoCo's ``ctrl``, one ``mj_step``; MuJoCo's ``actuator_force`` summed into ``total`` and a bound limit flagged
    in ``limited`` as the Python loop does. Returns -1, or the sub-step whose clamped command was not finite (the
    caller names it)."""
    n = command.shape[0]
    qd = np.empty(n)
    for s in range(n_sub):
        for i in range(n):
            qd[i] = qvel[act_v[i]]
        for j in range(screw.shape[0]):
            qd[screw[j]] += qvel[screw_v[j]]
        for i in range(n):
            lo = -k[i] * (voltage + k[i] * qd[i]) / resistance
            hi = k[i] * (voltage - k[i] * qd[i]) / resistance
            out = command[i]
            if not out >= lo:  # np.maximum, then np.minimum (a NaN is kept, then refused)
                out = lo if out == out else out
            if not out <= hi:
                out = hi if out == out else out
            if not np.isfinite(out):
                for j in range(n):
                    ctrl[j] = command[j]
                return s
            if abs(out) < abs(command[i]) * (1.0 - 1e-12):
                limited[i] = True
            ctrl[i] = out
        step(m_ptr, d_ptr)
        for i in range(n):
            f = actuator_force[i]
            total[i] += f
            if abs(f) >= bound[i]:
                limited[i] = True
    for i in range(n):
        ctrl[i] = command[i]
    return -1
