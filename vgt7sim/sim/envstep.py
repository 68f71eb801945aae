"""One control period at a time, compiled: an environment's step, and a batch of them in one call.

A Gymnasium step is one period whose force the agent gives (or adds to a shipped controller's). Stepping it through
the Python loop costs about three periods of MuJoCo; stepping it through :func:`vgt7sim.sim.period_kernels.periods`
one call at a time would cost the unboxing of its hundred-odd arrays at each call. Here a run's arguments are built
once per episode (:class:`Episode`, :class:`vgt7sim.sim.rollout._Arguments`'s tuple), kept in a numba typed list,
and :func:`steps` steps every episode of a batch one period in one call (the GIL released, so that a vector
environment can split its batch over threads): the period with the policy's action
(:data:`~vgt7sim.sim.period_kernels.GIVEN` or :data:`~vgt7sim.sim.period_kernels.RESIDUAL`), then the next
sample's true state and observation (the sensor read as the next period will read it: nothing is kept until then).

A period the kernel hands back, a failed check or an observation it cannot make is the Python loop's
(:meth:`Episode.handback`), which names any error as a run would; the kernel then goes on. Held bit for bit to
the Python environment (``tests/test_gym_compiled.py``).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import typed

from vgt7sim.errors import HardwareError
from vgt7sim.sim import rollout, stage_kernels
from vgt7sim.sim.period_kernels import BAIL, CHECK, END, GIVEN, MOTOR, RESIDUAL, _record_true, periods

__all__ = ["BAIL", "CHECK", "END", "GIVEN", "HANDED_BACK", "INFO", "INFO_SIZE", "MOTOR", "OBSERVE", "RESIDUAL",
           "WENT_ON", "Batch", "Episode", "exercise", "max_threads", "steps", "steps_parallel"]


def max_threads() -> int:
    """The most threads :func:`steps_parallel` can take (numba's ``NUMBA_NUM_THREADS``, the cores by default)."""
    return int(numba.config.NUMBA_NUM_THREADS)

#: :func:`steps`' code for an observation the kernel could not make (after an :data:`END` period)
OBSERVE = 4
#: an observation's size (:func:`observe`'s row)
OBSERVATION = 39


@numba.njit(cache=True)
def observe(item, k, row):  # pragma: no cover - compiled
    """The true state at sample ``k`` recorded and the observation (``t, q, qd, q_des, qd_des, qdd_des, r_des``)
    written into ``row`` (39,): the sensor's reading as period k will make it. False where it cannot read."""
    arrays, index, consts, desired, out, law, sensor = item[3], item[4], item[5], item[6], item[7], item[9], item[12]
    qpos, qvel, site_xpos, site_xmat = arrays[0], arrays[1], arrays[2], arrays[6]
    act_q, act_v, qadr, eq_a, eq_b = index
    pq, pqd, pqdd, pr = desired
    s_q, s_qd, s_tip, s_err, s_viol, s_qpos, s_axis = out[0], out[1], out[2], out[3], out[4], out[5], out[8]
    _record_true(k, qpos, qvel, site_xpos, site_xmat, act_q, act_v, qadr, eq_a, eq_b, consts[0], pr[k], s_q, s_qd,
                 s_tip, s_err, s_viol, s_qpos, s_axis)
    raw, qd = np.empty(7), np.empty(7)
    tnow = sensor[11]
    if not stage_kernels.measure(k, tnow[0], s_q[k], s_qd[k], sensor, raw, qd):
        return False
    zero = law[4]
    has_zero = False
    for i in range(7):
        has_zero = has_zero or zero[i] != 0.0
    row[0] = tnow[0]
    for i in range(7):
        row[1 + i] = raw[i] - zero[i] if has_zero else raw[i]
        row[8 + i] = qd[i]
        row[15 + i] = pq[k, i]
        row[22 + i] = pqd[k, i]
        row[29 + i] = pqdd[k, i]
    for i in range(3):
        row[36 + i] = pr[k, i]
    return True


#: :func:`steps`' record of a period that went on, per episode (``info``'s columns): the true tip error, joints,
#: joint rates and tip at the next sample, the force commanded and applied, the policy's base force
#: the observation's time and desired tip, and the period's reward (:meth:`Batch.tail`'s)
INFO: dict[str, slice] = {}
_at = 0
for _name, _n in (("error", 1), ("q", 7), ("qd", 7), ("tip", 3), ("force_command", 7), ("force_applied", 7),
                  ("force_base", 7), ("t", 1), ("r_des", 3), ("reward", 1)):
    INFO[_name] = slice(_at, _at + _n)
    _at += _n
INFO_SIZE = _at
#: :func:`steps`' returns: every live period went on (:data:`END`), or one at least did not (see ``why``); a code
#: >= 0 is the first live slot whose action was not finite (nothing stepped)
WENT_ON, HANDED_BACK = -1, -2
_T, _R_DES, _REWARD = INFO["t"].start, INFO["r_des"].start, INFO["reward"].start


@numba.njit(cache=True)
def _step_one(item, action, k, row, info):  # pragma: no cover - compiled
    """One period of an episode from sample ``k`` with ``action``, then the next sample's observation into
    ``row`` and its record into ``info`` (:data:`INFO`): ``(k_end, why)``."""
    policy = item[18][1]
    for j in range(7):
        policy[j] = action[j]
    k_end, why = periods(*item, k, k + 1)
    if why != END:
        return k_end, why
    if not observe(item, k_end, row):
        return k_end, OBSERVE
    s_q, s_qd, s_tip, s_err, s_force = item[7][0], item[7][1], item[7][2], item[7][3], item[7][6]
    s_cmd, base = item[12][15], item[18][2]
    info[0] = s_err[k_end]
    for j in range(7):
        info[1 + j] = s_q[k_end, j]
        info[8 + j] = s_qd[k_end, j]
        info[18 + j] = s_cmd[k, j]
        info[25 + j] = s_force[k, j]
        info[32 + j] = base[j]
    for j in range(3):
        info[15 + j] = s_tip[k_end, j]
    return k_end, why


@numba.njit(cache=True)
def _tail(j, k_end, last, actions, rows, info, box, weights, bounds, clipped, flags):  # pragma: no cover - compiled
    """What a vector environment returns of slot ``j``'s period that went on (:meth:`Batch.tail`): the observation
    clipped to ``box`` (np.maximum, then np.minimum), its time and desired tip, the reward
    (``-error / weights[0]``, less ``weights[1]`` times the mean square of the command over ``bounds[j]``, summed
    in index order), whether the episode is truncated (``flags[0]``) and the action outside its bounds
    (``flags[1]``)."""
    row, rec = rows[j], info[j]
    for i in range(row.shape[0]):
        v = row[i]
        if v < box[0, i]:
            v = box[0, i]
        if v > box[1, i]:
            v = box[1, i]
        clipped[j, i] = v
    rec[_T] = row[0]
    for i in range(3):
        rec[_R_DES + i] = row[36 + i]
    reward = -rec[0] / weights[0]
    if weights[1] != 0.0:
        c = rec[18] / bounds[j, 0]
        total = c * c
        for i in range(1, 7):
            c = rec[18 + i] / bounds[j, i]
            total = total + c * c
        reward = reward - weights[1] * total / 7.0
    rec[_REWARD] = reward
    flags[0, j] = k_end >= last[j]
    outside = False
    for i in range(7):
        outside = outside or abs(actions[j, i]) > bounds[j, i]
    flags[1, j] = outside


@numba.njit(cache=True)
def _advance(items, j, live, ks, last, actions, why, rows, info, box, weights, bounds, clipped,
             flags):  # pragma: no cover - compiled
    """Slot ``j`` of :func:`steps` (nothing where it is not live)."""
    if live[j]:
        k_end, w = _step_one(items[j], actions[j], ks[j], rows[j], info[j])
        why[j] = w
        if w == END:
            ks[j] = k_end
            _tail(j, k_end, last, actions, rows, info, box, weights, bounds, clipped, flags)


@numba.njit(cache=True)
def _refused(live, actions):  # pragma: no cover - compiled
    """The first live slot whose action is not finite, or -1."""
    for j in range(live.shape[0]):
        if live[j]:
            for i in range(actions.shape[1]):
                if not np.isfinite(actions[j, i]):
                    return j
    return -1


@numba.njit(cache=True)
def _went_on(live, why):  # pragma: no cover - compiled
    for j in range(live.shape[0]):
        if live[j] and why[j] != END:
            return HANDED_BACK
    return WENT_ON


@numba.njit(cache=True, nogil=True)
def steps(items, live, ks, last, actions, why, rows, info, box, weights, bounds, clipped,
          flags):  # pragma: no cover - compiled
    """One period of each episode of ``items`` marked ``live`` from sample ``ks[i]`` with ``actions[i]``, then the
    next sample's observation into ``rows[i]``, its record into ``info[i]`` (:data:`INFO`) and what a vector
    environment returns of it (:func:`_tail`: ``clipped[i]``, ``flags[:, i]``; ``last[i]`` the episode's last
    sample). ``why[i]``: :data:`END` (``ks[i]`` moved on), a code of
    :func:`~vgt7sim.sim.period_kernels.periods` (the period handed back or failed) or :data:`OBSERVE`. Returns
    :data:`WENT_ON`, :data:`HANDED_BACK` or the first live slot whose action is not finite (then nothing is
    stepped)."""
    bad = _refused(live, actions)
    if bad >= 0:
        return bad
    for i in range(len(items)):
        _advance(items, i, live, ks, last, actions, why, rows, info, box, weights, bounds, clipped, flags)
    return _went_on(live, why)


@numba.njit(cache=True, nogil=True, parallel=True)
def steps_parallel(items, live, ks, last, actions, why, rows, info, box, weights, bounds, clipped,
                   flags):  # pragma: no cover - compiled
    """:func:`steps` with the episodes spread over numba's threads (``numba.set_num_threads``): each episode's
    period is the same arithmetic on whichever thread, so the bits are those of :func:`steps`."""
    bad = _refused(live, actions)
    if bad >= 0:
        return bad
    for i in numba.prange(len(items)):
        _advance(items, np.int64(i), live, ks, last, actions, why, rows, info, box, weights, bounds, clipped, flags)
    return _went_on(live, why)


def exercise(parallel: bool = False) -> None:
    """Compile (or load) :func:`steps` (and :func:`steps_parallel`) with an episode's argument types, stepping
    nothing (a batch whose one slot is not live)."""
    if not rollout.enabled():
        return
    from vgt7sim.sim.loop import ClosedLoop
    from vgt7sim.sim.plans import PlanCache
    from vgt7sim.sim.spec import RunSpec

    spec = RunSpec(case=2, controller="cfc", duration=0.002)
    episode = Episode.create(ClosedLoop(spec, PlanCache(size=1).get(spec)), 3, GIVEN)
    if episode is None:
        return
    batch = Batch(1)
    batch.put(0, episode)
    batch.step(np.zeros((1, 7)), np.zeros((1, OBSERVATION)), np.zeros(1, dtype=np.bool_))
    if parallel:
        batch.step(np.zeros((1, 7)), np.zeros((1, OBSERVATION)), np.zeros(1, dtype=np.bool_), threads=2)


class Episode:
    """A fresh loop's periods, stepped compiled one at a time with a policy's action.

    Args:
        loop: the episode's :class:`~vgt7sim.sim.loop.ClosedLoop`, at sample 0.
        n: the episode's samples.
        mode: :data:`GIVEN` (the action is the force) or :data:`RESIDUAL` (added to the loop's controller's).

    :meth:`create` returns None where the loop has no compiled period (a part of a user's, dob-kf, SCM, a
    supervisor): the caller steps the Python loop instead.
    """

    def __init__(self, loop, n: int, mode: int, kind: int) -> None:
        from vgt7sim.sim.recorder import Recorder

        self.loop, self.n = loop, n
        self.rec = Recorder(loop.plan, n, loop.controller, hardware=True, limits=loop.plant.drives)
        self.args = rollout._Arguments(loop, self.rec, n, kind, mode)
        self.item = self.args.item()
        self._ks, self._slot = np.zeros(1, dtype=np.int64), 0  # where the sample is kept (:meth:`bind`)
        self.holder: tuple[Batch, int] | None = None  # the batch slot it was last put in (:meth:`leave`)
        s = self.rec.series
        self.series = (s["q"], s["qd"], s["r_tip"], s["err"], s["force_cmd"], s["force"])
        self.base = self.args.policy[2]

    @property
    def k(self) -> int:
        """The sample the episode is at (the next period's first)."""
        return int(self._ks[self._slot])

    @k.setter
    def k(self, value: int) -> None:
        self._ks[self._slot] = value

    def bind(self, batch: Batch | None, slot: int = 0) -> None:
        """Put in ``batch``'s ``slot`` (:attr:`holder`): the sample is kept in ``batch.ks[slot]``, which its kernel
        moves on; None: out of any batch, the sample kept in the episode's own."""
        k = self.k
        self.holder = None if batch is None else (batch, slot)
        self._ks, self._slot = (np.zeros(1, dtype=np.int64), 0) if batch is None else (batch.ks, slot)
        self._ks[self._slot] = k

    def leave(self) -> None:
        """Out of the batch slot it was last put in (its environment steps the Python loop from here)."""
        if self.holder is not None:
            batch, slot = self.holder
            batch.put(slot, None)

    @classmethod
    def create(cls, loop, n: int, mode: int) -> Episode | None:
        kind = rollout.eligible(loop) if n >= 2 else None
        return None if kind is None else cls(loop, n, mode, kind)

    def first(self, row: np.ndarray) -> bool:
        """The observation at sample 0 into ``row`` (False: the Python loop makes it, :meth:`sync`)."""
        return bool(observe(self.item, 0, row))

    def sync(self) -> None:
        """The loop's objects brought up to the episode's sample (its sensor, sources, controller, queues)."""
        self.args.store(self.k)

    def resume(self) -> None:
        """Go on compiled after periods of the Python loop's own (from ``loop.k``)."""
        self.args.load()
        self.k = self.loop.k

    def handback(self, why: int, controller):
        """A period :func:`steps` did not finish, the Python loop's own; returns its
        :class:`~vgt7sim.sim.loop.Step` (None for ``OBSERVE``). ``BAIL``: the loop computes the period (and names
        its error), then the episode goes on compiled; ``CHECK`` / ``MOTOR``: the loop's checks raise what failed
        (``loop.k`` where the Python loop's would be); ``OBSERVE``: the loop's objects at the next sample, for the
        Python loop to measure and go on (the episode is not stepped compiled again)."""
        loop = self.loop
        if why == BAIL:
            self.args.store(self.k)
            step = loop.advance(controller)
            self.resume()
            return step
        self.k += 1
        self.args.store(self.k)
        if why == OBSERVE:
            return None
        if why == MOTOR:  # raised inside the plant's step, before the loop counts the period
            loop.k -= 1
            t0, sub = self.args.drive[16][9]
            raise HardwareError(f"actuator stage DriveMotor returned a non-finite force in the sub-step at "
                                f"t = {t0 + sub * float(loop.plant.model.opt.timestep):.6f} s")
        loop.k -= 1  # the plant's checks fail inside its step, before the loop counts the period
        loop.plant._check()
        loop.k += 1
        loop._check_runaway()
        raise AssertionError("the kernel's checks failed where the loop's pass")  # pragma: no cover - a kernel bug


@numba.njit(cache=True)
def _filled(item, n):  # pragma: no cover - compiled
    """A typed list of ``n`` copies of ``item`` (built here, cached: typed lists' own methods, called from Python,
    compile for each item type in every process, seconds for an episode's)."""
    items = typed.List()
    for _ in range(n):
        items.append(item)
    return items


@numba.njit(cache=True)
def _put(items, i, item):  # pragma: no cover - compiled
    items[i] = item


class Batch:
    """Episodes stepped one period together (:func:`steps`): a numba typed list of their arguments, an episode's
    replaced as it resets; a slot without a compiled episode (None) is skipped (its environment steps the Python
    loop). Each episode's sample is kept in :attr:`ks` while it is in the batch (:meth:`Episode.bind`); what a
    vector environment returns of a period (the clipped observation, the reward, the flags) is computed with it
    from :meth:`tail`'s constants."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.items = None  # the typed list, built at the first episode (its type is the episodes')
        self.episodes: list[Episode | None] = [None] * size
        self.live = np.zeros(size, dtype=np.bool_)
        self.full = False  # every slot live
        self.ks = np.zeros(size, dtype=np.int64)
        self.last = np.zeros(size, dtype=np.int64)  # each episode's last sample
        self.why = np.zeros(size, dtype=np.int64)
        self.info = np.zeros((size, INFO_SIZE))
        self.clipped = np.zeros((size, OBSERVATION))
        self.flags = np.zeros((2, size), dtype=np.bool_)  # truncated, outside the action's bounds
        self.box = np.array([[-np.inf] * OBSERVATION, [np.inf] * OBSERVATION])
        self.weights = np.array([1.0, 0.0])
        self.bounds = np.full((size, 7), np.inf)

    def tail(self, low: np.ndarray, high: np.ndarray, error_scale: float, force_weight: float,
             bounds: np.ndarray) -> None:
        """The constants of :func:`_tail`: the observation's box, the reward's scale and force weight, the
        actions' bounds (size, 7)."""
        self.box[0], self.box[1] = low, high
        self.weights[:] = error_scale, force_weight
        self.bounds[:] = bounds

    def put(self, i: int, episode: Episode | None) -> None:
        """Slot ``i`` steps ``episode`` (None: nothing)."""
        before = self.episodes[i]
        if before is not None and before is not episode and before.holder == (self, i):
            before.bind(None)
        self.episodes[i] = episode
        self.live[i] = episode is not None
        self.full = bool(self.live.all())
        if episode is None:
            return
        episode.bind(self, i)
        self.last[i] = episode.n - 1
        if self.items is None:
            self.items = _filled(episode.item, self.size)  # every other slot a placeholder, not live
        else:
            _put(self.items, i, episode.item)

    def step(self, actions: np.ndarray, rows: np.ndarray, live: np.ndarray | None = None, threads: int = 1,
             info: np.ndarray | None = None) -> int:
        """One period of every live episode (``actions`` (size, 7), C-ordered floats; ``live``: a mask narrower
        than the batch's own) on ``threads`` threads (:func:`steps_parallel` beyond one); the observations into
        ``rows`` (size, 39) and the records into ``info`` (size, :data:`INFO_SIZE`; the batch's own where None).
        Returns :data:`WENT_ON`, :data:`HANDED_BACK` (:attr:`why` says which stopped and why) or the first live
        slot whose action is not finite (nothing stepped)."""
        mask = self.live if live is None else live & self.live
        if self.items is None:
            return WENT_ON
        info = self.info if info is None else info
        kernel = steps
        if threads > 1:
            numba.set_num_threads(threads)
            kernel = steps_parallel
        return int(kernel(self.items, mask, self.ks, self.last, actions, self.why, rows, info, self.box, self.weights,
                          self.bounds, self.clipped, self.flags))
