"""N environments stepped together: Gymnasium's vector API over one compiled call per step (and thread).

:class:`TrackVecEnv` holds ``num_envs`` :class:`~vgt7sim.gym.env.TrackEnv` and steps the periods of all those whose
episode is compiled (:mod:`vgt7sim.sim.envstep`) in one call of :func:`vgt7sim.sim.envstep.steps` per thread, the
GIL released, so that the Python of a step is paid once per batch; an environment whose episode is not compiled
(a user's part, dob-kf, SCM) steps its Python loop. Each environment's observations, rewards and infos are those of
:class:`~gymnasium.vector.SyncVectorEnv` over the same environments, bit for bit (``tests/test_gym_compiled.py``),
its seeds and autoreset (``NEXT_STEP``: the step after an episode's end resets it) included::

    import gymnasium as gym
    import vgt7sim.gym  # noqa: F401 - registers the ids

    envs = gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=8)                # this class, one thread
    envs = gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=8, threads=2)

Threads: beyond one, the batch is :func:`vgt7sim.sim.envstep.steps_parallel` (numba's threads; its first use
compiles it, about 30 s, cached after). On 2 cores 2 threads step 8 plants 1.4-1.7x as fast as one
(``benchmarks/bench_gym.py``).

The usual step (every episode compiled, none to reset) is one compiled call and little else: the call checks the
actions (before any period), steps the periods and computes what is returned of them (the clipped observations,
the rewards, the truncations, the actions outside their bounds: :func:`vgt7sim.sim.envstep._tail`) into the
batch's arrays and a fresh record whose columns are the infos (views of it). The environments' own last
observations and ends are given to them only when one of their methods is next needed (:meth:`_catch_up`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from vgt7sim.errors import ParameterError, check_seed
from vgt7sim.gym.env import OBSERVATION_SIZE, TrackEnv
from vgt7sim.sim import envstep

__all__ = ["TrackVecEnv"]


class TrackVecEnv(VectorEnv):
    """``num_envs`` :class:`~vgt7sim.gym.env.TrackEnv` (each with ``**kwargs``), stepped together.

    Args:
        num_envs: the environments.
        threads: numba's threads the batch's periods are spread over (at most ``NUMBA_NUM_THREADS``, the cores).
        **kwargs: :class:`~vgt7sim.gym.env.TrackEnv`'s arguments (``render_mode`` included: :meth:`render` gives a
            frame per environment).
    """

    def __init__(self, num_envs: int, *, threads: int = 1, **kwargs: Any) -> None:
        for name, v in (("num_envs", num_envs), ("threads", threads)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise ParameterError(f"{name} must be an integer >= 1, got {v!r}")
        self.num_envs = int(num_envs)
        self.envs = [TrackEnv(**kwargs) for _ in range(self.num_envs)]
        first = self.envs[0]
        self.single_observation_space, self.single_action_space = first.observation_space, first.action_space
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self.action_space = batch_space(first.action_space, self.num_envs)
        self.render_mode = first.render_mode
        self.metadata = {**first.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        if threads > envstep.max_threads():
            raise ParameterError(f"threads = {threads}: numba has {envstep.max_threads()} (NUMBA_NUM_THREADS, the "
                                 "cores by default); ask for at most that many")
        self.threads = min(int(threads), self.num_envs)
        self._batch = envstep.Batch(self.num_envs)
        box = first.observation_space
        self._batch.tail(box.low, box.high, first.error_scale, first.force_weight,
                         np.array([env.bound for env in self.envs]))
        self._shape = (self.num_envs, 7)
        self._obs = np.zeros((self.num_envs, OBSERVATION_SIZE))
        self._rows = np.zeros((self.num_envs, OBSERVATION_SIZE))
        self._rewards = np.zeros(self.num_envs)
        self._terminations = np.zeros(self.num_envs, dtype=np.bool_)
        self._truncations = np.zeros(self.num_envs, dtype=np.bool_)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._live = np.zeros(self.num_envs, dtype=np.bool_)
        self._behind = False  # the environments' last observations and ends not yet given them (:meth:`_catch_up`)
        self._constant: tuple | None = None  # the infos that change at a reset only (:meth:`_went_on`)

    def _reset_one(self, i: int, seed: int | None, options) -> dict:
        env = self.envs[i]
        self._obs[i], info = env.reset(seed=seed, options=options)
        self._batch.put(i, env._episode_c)
        self._constant = None
        return info

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every environment: ``seed`` None (each draws its own), an int (``seed + i`` for environment i) or
        one per environment, as :class:`~gymnasium.vector.SyncVectorEnv`."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            check_seed(seed)
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ParameterError(f"seed: {len(seeds)} seeds for {self.num_envs} environments; expected one each")
        self._catch_up()
        infos: dict[str, Any] = {}
        for i, s in enumerate(seeds):
            infos = self._add_info(infos, self._reset_one(i, s, options), i)
        self._terminations[:], self._truncations[:], self._autoreset[:] = False, False, False
        return self._obs.copy(), infos

    def _actions(self, actions) -> np.ndarray:
        """``actions`` as a C-ordered (num_envs, 7) float array (itself where it is one), or a named error."""
        a = actions
        if type(a) is np.ndarray and a.dtype == np.float64 and a.shape == self._shape and a.flags.c_contiguous:
            return a
        try:
            a = np.ascontiguousarray(actions, dtype=float) if not np.iscomplexobj(actions) else None
            got = f"shape {np.shape(actions)}" if a is not None else "complex numbers"
        except (TypeError, ValueError):  # text, objects, ragged rows
            a, got = None, f"{type(actions).__name__} {actions!r:.60}"
        if a is None or a.shape != self._shape:
            raise ParameterError(f"actions must be ({self.num_envs}, 7) forces [N, N m], got {got}")
        return a

    def _refuse(self, i: int, actions) -> None:
        raise ParameterError(f"actions[{i}] must be 7 finite forces [N, N m] (the action space "
                             f"{self.single_action_space}), got {actions[i]!r}")

    def step(self, actions):
        """One period of every environment (``actions`` (num_envs, 7)); an environment whose episode ended at the
        last step is reset instead (its action ignored, reward 0)."""
        a = self._actions(actions)
        batch = self._batch
        if batch.full and not self._autoreset.any():  # the usual step: every period compiled, none to reset
            info = np.empty((self.num_envs, envstep.INFO_SIZE))
            code = batch.step(a, self._rows, None, self.threads, info)
            if code == envstep.WENT_ON:
                return self._went_on(info)
            if code >= 0:
                self._refuse(code, actions)
            self._catch_up()
            self._live[:] = True
            return self._each(a, {})
        self._catch_up()
        bad = ~np.isfinite(a).all(axis=1) & ~self._autoreset
        if bad.any():
            self._refuse(int(np.flatnonzero(bad)[0]), actions)
        done = {}
        for i in np.flatnonzero(self._autoreset):
            done[int(i)] = self._reset_one(int(i), None, None)
            self._rewards[i], self._terminations[i], self._truncations[i] = 0.0, False, False
        for i, env in enumerate(self.envs):
            self._live[i] = i not in done and env._episode_c is not None
        info = np.empty((self.num_envs, envstep.INFO_SIZE))
        code = batch.step(a, self._rows, self._live, self.threads, info) if self._live.any() else envstep.WENT_ON
        if not done and self._live.all() and code == envstep.WENT_ON:  # every period went on: a batch's arrays
            return self._went_on(info)
        return self._each(a, done)

    def _each(self, a: np.ndarray, done: dict):
        """:meth:`step`'s results an environment at a time (a reset, a period handed back or the Python loop's)."""
        infos = []
        for i, env in enumerate(self.envs):
            if i in done:
                info = done[i]
            else:
                if self._live[i]:
                    result = env._compiled_result(int(self._batch.why[i]), a[i].copy(), self._rows[i])
                else:
                    result = env.step(a[i].copy())
                self._obs[i], self._rewards[i], self._terminations[i], self._truncations[i], info = result
                if env._episode_c is None:
                    self._batch.put(i, None)
            infos.append(info)
        self._autoreset[:] = self._terminations | self._truncations
        return (self._obs.copy(), self._rewards.copy(), self._terminations.copy(), self._truncations.copy(),
                self._gathered(infos))

    def _catch_up(self) -> None:
        """Give each environment the last observation and end of the batch's usual steps (:meth:`_went_on` leaves
        them in the batch), before any of its own methods runs."""
        if not self._behind:
            return
        batch = self._batch
        for i, env in enumerate(self.envs):
            env._last_obs, env._done = batch.clipped[i].copy(), bool(batch.flags[0, i])
        self._behind = False

    def _went_on(self, info: np.ndarray):
        """:meth:`step`'s results where every environment's period went on compiled (the usual step): what each
        environment's :meth:`~vgt7sim.gym.env.TrackEnv._compiled_result` gives, from the kernel's record ``info``
        (:func:`vgt7sim.sim.envstep._tail`: the reward's sum of squares in index order, as
        :func:`vgt7sim.linalg.dot` sums); each info a column of it."""
        batch, n = self._batch, self.num_envs
        obs, truncated = batch.clipped.copy(), batch.flags[0].copy()
        self._autoreset[:] = truncated
        self._behind = True
        if self._constant is None:  # the seeds, the episodes' indices and the levels change at a reset only
            envs = self.envs
            self._constant = (np.array([env._loop.spec.seed for env in envs], dtype=int),
                              np.array([env._episode for env in envs], dtype=int),
                              self._gathered([dict(env._levels) for env in envs]))
        seeds, episodes, levels = self._constant
        at = envstep.INFO
        masks = np.ones((13, n), dtype=np.bool_)
        infos: dict[str, Any] = {
            "t": info[:, at["t"].start], "_t": masks[0], "error": info[:, 0], "_error": masks[1],
            "q": info[:, at["q"]], "_q": masks[2], "qd": info[:, at["qd"]], "_qd": masks[3],
            "tip": info[:, at["tip"]], "_tip": masks[4], "r_des": info[:, at["r_des"]], "_r_des": masks[5],
            "levels": _copied(levels), "_levels": masks[6], "seed": seeds.copy(), "_seed": masks[7],
            "episode_index": episodes.copy(), "_episode_index": masks[8],
            "force_command": info[:, at["force_command"]], "_force_command": masks[9],
            "force_applied": info[:, at["force_applied"]], "_force_applied": masks[10]}
        if self.envs[0].residual is not None:
            infos["force_base"], infos["_force_base"] = info[:, at["force_base"]], masks[11]
        infos["outside_action_space"], infos["_outside_action_space"] = batch.flags[1].copy(), masks[12]
        return obs, info[:, at["reward"].start], np.zeros(n, dtype=np.bool_), truncated, infos

    def _gathered(self, infos: list[dict]) -> dict[str, Any]:
        """The environments' infos as :meth:`~gymnasium.vector.VectorEnv._add_info` gathers them (each key's
        values in one array, a mask ``_key`` beside it), a key at a time where every environment reports the same
        keys (the usual step), else through ``_add_info`` itself."""
        keys = tuple(infos[0])
        if any(tuple(info) != keys for info in infos[1:]):
            out: dict[str, Any] = {}
            for i, info in enumerate(infos):
                out = self._add_info(out, info, i)
            return out
        out = {}
        for key in keys:
            values = [info[key] for info in infos]
            v = values[0]
            if isinstance(v, dict):
                out[key] = self._gathered(values) if v else {}
            elif key != "final_obs" and (type(v) in (int, float, bool) or issubclass(type(v), np.number)):
                out[key] = np.array(values, dtype=type(v))
            elif key != "final_obs" and isinstance(v, np.ndarray):
                column = np.zeros((self.num_envs, *v.shape), dtype=v.dtype)
                for i, x in enumerate(values):
                    column[i] = x
                out[key] = column
            else:
                column = np.full(self.num_envs, fill_value=None, dtype=object)
                for i, x in enumerate(values):
                    column[i] = x
                out[key] = column
            out[f"_{key}"] = np.ones(self.num_envs, dtype=np.bool_)
        return out

    def render(self) -> tuple | None:
        """A frame per environment (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()


def _copied(info: dict) -> dict:
    """A gathered info's fresh copy (its arrays and dicts)."""
    return {k: _copied(v) if isinstance(v, dict) else v.copy() for k, v in info.items()}
