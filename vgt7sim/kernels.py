"""The compiled (numba) kernels, made ready before a long job: compiled on the first run, loaded afterwards.

Every kernel is compiled with ``cache=True``: the first run after an install compiles them (tens of seconds on a
small machine) and writes the machine code next to the sources (``__pycache__``, or numba's user cache where
that is read-only); later runs load it. :func:`warm_up` runs one step of each hot path with the argument types
the loop uses, so that the compile happens once, up front, in the parent process (worker processes then load
the cache) and the user is told why the first run waits.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from vgt7sim.control.base import Observation, Setup
from vgt7sim.control.ga import GASettings, minimize
from vgt7sim.control.scm import SwitchingControl
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.params import Params

#: what :func:`warm_up` says when the kernels take longer than ``delay_s`` to be ready
COMPILING = "compiling the numba kernels (first run after an install; cached for later runs) ..."


def _exercise(period: bool = True) -> None:
    """One call of every hot path, with the argument types of the control loop (the compiled period's too, unless
    ``period`` is False: another process compiles it)."""
    params = Params.nominal()
    model = DynamicsModel(params)
    q, qd = params.q_home, np.zeros(7)
    model.terms(q, qd)
    tip_jets(q, qd, params)
    small = GASettings(population=4, generations=1)
    minimize(lambda x: np.sum(x * x, axis=1), np.zeros(2), np.ones(2), rng=np.random.default_rng(0), settings=small)
    setup = Setup(kp=400.0 * np.eye(7), kv=40.0 * np.eye(7), kp_bounds=(0.0, 5000.0), kv_bounds=(0.0, 300.0),
                  threshold=1e-12, rng=np.random.default_rng(0), options={"ga": small, "force_weight": 1e-5})
    scm = SwitchingControl(model, 1e-3, setup)
    obs = Observation(t=0.0, q=q, qd=qd, q_des=q + 1e-4, qd_des=qd, qdd_des=qd, r_des=np.zeros(3))
    scm.step(obs)
    scm.step(obs)  # the second step has a previous force: the fitness with the force penalty
    from vgt7sim.control import kernels as control_kernels  # dob-hw's period, with the argument types it is given

    z7, m4, ro = np.zeros(7), np.zeros((7, 4, 4)), np.zeros(7)
    ro.flags.writeable = False  # the measurements arrive read-only
    control_kernels.observer_period(True, m4, np.zeros((7, 4)), np.zeros((7, 4, 2)), np.zeros((7, 3)), m4.copy(),
                                    np.zeros((7, 1, 4)), np.full(7, 3), np.zeros(7, dtype=bool), np.zeros(7, dtype=bool),
                                    z7, np.zeros((7, 4)), z7, ro, ro, np.zeros((0, 7)), z7, z7, z7, z7, z7.copy(),
                                    z7.copy(), z7.copy())
    from vgt7sim.sim import mjstep, rollout  # the plant's compiled sub-steps and period: compiled, no step taken
    from vgt7sim.sim.plant import Plant

    if period:
        rollout.exercise(Plant())

    if mjstep.available():
        z, i, none = np.zeros(7), np.arange(7, dtype=np.int32), np.zeros(0, dtype=int)  # the plant's index types
        mjstep.motor_substeps(mjstep.MJ_STEP, 0, 0, z.copy(), z.copy(), i, none, none, z.copy(), z.copy(), z.copy(),
                              z.copy(), 1.0, 1.0, 0, z.copy(), np.zeros(7, dtype=bool))


def warm_up(*, notify: Callable[[str], None] | None = None, delay_s: float = 0.5, background: bool = False) -> float:
    """Compile (first run) or load (later runs) every kernel; returns the seconds it took.

    Args:
        notify: called once with :data:`COMPILING` if the kernels are not ready after ``delay_s`` [s]
            (a compile, not a cache load), so that a command line can say why it waits.
        delay_s: how long a cache load may take before ``notify`` is called [s].
        background: the compiled period's kernel (:mod:`vgt7sim.sim.rollout`, the longest compile) in another
            process, beside the rest and what follows (:func:`vgt7sim.sim.rollout.wait_compiled` waits for it; the
            main job's runs do).
    """
    timer = threading.Timer(delay_s, notify, args=(COMPILING,)) if notify is not None else None
    start = time.perf_counter()
    if timer is not None:
        timer.daemon = True
        timer.start()
    from vgt7sim.sim import rollout

    background = background and not rollout.cached()  # a cached kernel loads here in a fraction of a second
    if background:
        rollout.compile_in_background()
    try:
        _exercise(period=not background)
    finally:
        if timer is not None:
            timer.cancel()
    return time.perf_counter() - start
