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
compiles it, about 30 s, cached after). On 2 cores 2 threads step 8 plants in about 0.55 of one thread's time
(``benchmarks/bench_gym.py``).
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
        self._bounds = np.array([env.bound for env in self.envs])
        self._last = np.array([0] * self.num_envs)  # each episode's last sample, set at its reset
        self._obs = np.zeros((self.num_envs, OBSERVATION_SIZE))
        self._rows = np.zeros((self.num_envs, OBSERVATION_SIZE))
        self._rewards = np.zeros(self.num_envs)
        self._terminations = np.zeros(self.num_envs, dtype=np.bool_)
        self._truncations = np.zeros(self.num_envs, dtype=np.bool_)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._live = np.zeros(self.num_envs, dtype=np.bool_)

    def _reset_one(self, i: int, seed: int | None, options) -> dict:
        env = self.envs[i]
        self._obs[i], info = env.reset(seed=seed, options=options)
        self._batch.put(i, env._episode_c)
        self._last[i] = env._n - 1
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
        infos: dict[str, Any] = {}
        for i, s in enumerate(seeds):
            infos = self._add_info(infos, self._reset_one(i, s, options), i)
        self._terminations[:], self._truncations[:], self._autoreset[:] = False, False, False
        return self._obs.copy(), infos

    def step(self, actions):
        """One period of every environment (``actions`` (num_envs, 7)); an environment whose episode ended at the
        last step is reset instead (its action ignored, reward 0)."""
        try:
            a = np.asarray(actions, dtype=float) if not np.iscomplexobj(actions) else None
            got = f"shape {np.shape(actions)}" if a is not None else "complex numbers"
        except (TypeError, ValueError):  # text, objects, ragged rows
            a, got = None, f"{type(actions).__name__} {actions!r:.60}"
        if a is None or a.shape != (self.num_envs, 7):
            raise ParameterError(f"actions must be ({self.num_envs}, 7) forces [N, N m], got {got}")
        bad = ~np.isfinite(a).all(axis=1) & ~self._autoreset
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ParameterError(f"actions[{i}] must be 7 finite forces [N, N m] (the action space "
                                 f"{self.single_action_space}), got {actions[i]!r}")
        done = {}
        for i in np.flatnonzero(self._autoreset):
            done[int(i)] = self._reset_one(int(i), None, None)
            self._rewards[i], self._terminations[i], self._truncations[i] = 0.0, False, False
        for i, env in enumerate(self.envs):
            self._live[i] = i not in done and env._episode_c is not None
        if self._live.any():
            self._batch.step(a, self._rows, self._live, self.threads)
        if not done and self._live.all() and not self._batch.why.any():  # every period went on: a batch's arrays
            return self._went_on(a)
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

    def _went_on(self, a: np.ndarray):
        """:meth:`step`'s results where every environment's period went on compiled (the usual step): what each
        environment's :meth:`~vgt7sim.gym.env.TrackEnv._compiled_result` gives, a column at a time (the reward's
        sum of squares in index order, as :func:`vgt7sim.linalg.dot` sums)."""
        envs, n, first = self.envs, self.num_envs, self.envs[0]
        eps = [env._episode_c for env in envs]
        ks = [ep.k for ep in eps]
        box = first.observation_space
        obs = np.minimum(np.maximum(self._rows, box.low), box.high)
        kept = obs.copy()  # each environment's last observation (a divergence's return), out of the caller's reach
        record = self._batch.info
        error = record[:, 0].copy()
        command = record[:, envstep.INFO["force_command"]].copy()
        reward = -error / first.error_scale
        if first.force_weight:
            c = command / first.bound
            total = c[:, 0] * c[:, 0]
            for j in range(1, 7):
                total = total + c[:, j] * c[:, j]
            reward = reward - first.force_weight * total / 7.0
        truncated = np.array(ks) >= self._last
        for i, env in enumerate(envs):
            env._last_obs, env._done = kept[i], bool(truncated[i])
        self._obs[:], self._rewards[:], self._truncations[:], self._terminations[:] = obs, reward, truncated, False
        loops = [env._loop for env in envs]
        columns = {
            "t": self._rows[:, 0].copy(), "error": error, "q": record[:, envstep.INFO["q"]].copy(),
            "qd": record[:, envstep.INFO["qd"]].copy(), "tip": record[:, envstep.INFO["tip"]].copy(),
            "r_des": np.array([loop.plan.r[k] for loop, k in zip(loops, ks, strict=True)]),
            "levels": self._gathered([dict(env._levels) for env in envs]),
            "seed": np.array([loop.spec.seed for loop in loops], dtype=int),
            "episode_index": np.array([env._episode for env in envs], dtype=int),
            "force_command": command, "force_applied": record[:, envstep.INFO["force_applied"]].copy()}
        if first.residual is not None:
            columns["force_base"] = record[:, envstep.INFO["force_base"]].copy()
        columns["outside_action_space"] = (np.abs(a) > self._bounds).any(axis=1)
        mask = np.ones(n, dtype=np.bool_)
        infos: dict[str, Any] = {}
        for key, column in columns.items():
            infos[key], infos[f"_{key}"] = column, mask.copy()
        self._autoreset[:] = truncated
        return obs, reward, self._terminations.copy(), truncated.copy(), infos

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
