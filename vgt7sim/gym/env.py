"""A Gymnasium environment on the closed loop: the policy is the controller, or a residual on a shipped one.

Each :meth:`TrackEnv.step` is one control period of :class:`~vgt7sim.sim.loop.ClosedLoop`, the loop that
:func:`vgt7sim.run` steps: the same sensor, hardware, task forces and plant, so an episode whose residual is zero is
``vgt7sim run`` of the same task, hardware, controller and seed, error for error. The plant is stepped by that loop
at the control period, not by Gymnasium's ``MujocoEnv`` (whose ``frame_skip`` steps of ``mj_step`` know nothing of
the hardware or of the loop's constraints).

Seeds. ``reset(seed=s)`` starts a Monte Carlo study with seed ``s``: episode i after it (the seeded reset is episode
0, each reset without a seed the next) draws the mismatch levels of the study's sample i
(:func:`vgt7sim.studies.spec.draw_levels` from :func:`~vgt7sim.studies.spec.sampler`) and runs with seed ``s + i``
(the task's forces, the sensor's noise, the controller's own stream). A first reset without a seed draws ``s``
from Gymnasium's ``np_random``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

import vgt7sim.linalg as la
from vgt7sim.control.base import Action, Observation
from vgt7sim.errors import DivergenceError, HardwareError, ParameterError, StudyFileError, UnknownNameError, check_seed
from vgt7sim.output.render import RenderSettings
from vgt7sim.params import Params, legs_and_twist
from vgt7sim.sim import envstep
from vgt7sim.sim.loop import ClosedLoop
from vgt7sim.sim.plans import PlanCache
from vgt7sim.sim.spec import RunSpec
from vgt7sim.studies.runner import trial_spec
from vgt7sim.studies.spec import TARGETS, Distribution, Study, Trial, draw_levels, sampler

#: The observation's entries, in order: name -> its slice of the flat vector (39,).
LAYOUT: dict[str, slice] = {}
_SIZES = (("t", 1), ("q", 7), ("qd", 7), ("q_des", 7), ("qd_des", 7), ("qdd_des", 7), ("r_des", 3))
_at = 0
for _name, _n in _SIZES:
    LAYOUT[_name] = slice(_at, _at + _n)
    _at += _n
OBSERVATION_SIZE = _at
#: Action bounds where the hardware has no force limit [N per leg, N m for the twist].
UNLIMITED_BOUND = (1000.0, 100.0)
#: The farthest the tip goes from the base frame's origin in any observation [m] (the robot is under 1 m tall).
TIP_BOUND = 2.0
#: The plans of this process's environments, by plan key (a plan is read-only: environments share it)
_PLANS = PlanCache(size=8)


@dataclass(frozen=True)
class _Given:
    """The policy's force as a controller, for one period."""

    force: np.ndarray
    name: str = "policy"

    def step(self, obs: Observation) -> Action:
        return Action(self.force)


class _Residual:
    """A shipped controller's force plus the policy's residual, for one period."""

    __slots__ = ("base", "base_force", "name", "residual")

    def __init__(self, base, residual: np.ndarray) -> None:
        self.base, self.residual, self.name = base, residual, base.name
        self.base_force: np.ndarray | None = None

    def step(self, obs: Observation) -> Action:
        action = self.base.step(obs)
        self.base_force = np.asarray(action.force, float)
        return Action(self.base_force + self.residual, action.diagnostics)


def _distribution(name: str, d: object) -> Distribution:
    if isinstance(d, Distribution):
        return d
    if isinstance(d, tuple | list) and len(d) == 3 and d[0] in ("normal", "uniform"):
        kind, a, b = d
        return Distribution.normal(a, b) if kind == "normal" else Distribution.uniform(a, b)
    raise ParameterError(f"mismatch[{name!r}] = {d!r}: expected a vgt7sim.studies.spec.Distribution, "
                         "('normal', mean, std) or ('uniform', low, high) in the factor's unit")


class TrackEnv(gymnasium.Env):
    """Track a task's path under a hardware profile; one step is one control period.

    Args:
        task: a task (a shipped task's name, a task file, ``FILE.py:Class`` or a Task); None: the case's path.
        case: the case study (1 or 2): the path without a task, and the gains and settings of the controllers.
        forces: apply the task's forces to the plant (the case's eq 16 forces, a task's own).
        hardware: the hardware profile (a name, a ``.toml`` file or a Hardware). Under a profile with encoders the
            observation is what they count; the truth is in ``info``.
        residual: None: the action is the actuator forces; a shipped controller's name (``"dob-hw"``): the action
            is added to that controller's force.
        controller_options: the residual controller's options.
        mismatch: factor -> distribution (:data:`vgt7sim.studies.factors.FACTORS`; a
            :class:`~vgt7sim.studies.spec.Distribution` or ``("normal", mean, std)`` / ``("uniform", low, high)``):
            a fresh draw at each reset, as a Monte Carlo study draws its samples.
        perturb: what the draw perturbs: ``plant``, ``model`` or ``both`` (:class:`~vgt7sim.studies.spec.Study`).
        force_weight: the weight of the force penalty in the reward.
        error_scale: the tip error that costs 1 per step [m].
        action_bound: the action's bound per actuator (7,) or one number [N, N m]; None: the hardware's force
            limit where it has one, :data:`UNLIMITED_BOUND` where not.
        duration: end the episode after this many seconds (None: at the path's end).
        render_mode: None or ``"rgb_array"`` (the offscreen renderer; set ``MUJOCO_GL=egl`` without a display).
        width, height, camera: the rendered frame.

    Reward of a step from t_k to t_k+1: ``-|e_k+1| / error_scale - force_weight * mean((F_k / bound)^2)``, with
    ``e`` the true tip error and ``F`` the force commanded (residual included). A divergence (a runaway, a
    non-finite force, a configuration that cannot be assembled) terminates the episode and costs what the runaway
    bound would cost to the path's end, ``(steps left + 1) * runaway_tip_error / error_scale``, so that diverging
    never pays. The path's end (or ``duration``) truncates it.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 1000}

    def __init__(self, task: object = None, case: int = 2, forces: bool = True, hardware: object = "industrial", *,
                 residual: str | None = None, controller_options: Mapping[str, object] | None = None,
                 mismatch: Mapping[str, object] | None = None, perturb: str = "plant", force_weight: float = 0.0,
                 error_scale: float = 1e-3, action_bound: object = None, duration: float | None = None,
                 render_mode: str | None = None, width: int = 640, height: int = 480, camera: str = "front") -> None:
        if residual is not None and not isinstance(residual, str):
            raise ParameterError(f"residual must be None (the action is the force) or a shipped controller's name, "
                                 f"got {residual!r}")
        if perturb not in TARGETS:
            raise UnknownNameError("perturb target", perturb, TARGETS)
        for name, v in (("force_weight", force_weight), ("error_scale", error_scale)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0 or (
                    name == "error_scale" and v == 0):
                raise ParameterError(f"{name} must be a finite number {'> 0 [m]' if name == 'error_scale' else '>= 0'}"
                                     f", got {v!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise UnknownNameError("render mode", render_mode, self.metadata["render_modes"])
        self.residual = residual
        base = RunSpec(case=case, controller=residual or "cfc", controller_options=dict(controller_options or {}),
                       forces=forces, hardware=hardware, task=task, duration=duration)
        res = base.validate()
        if mismatch is not None and not isinstance(mismatch, Mapping):
            raise ParameterError(f"mismatch must map factors to distributions ({{'leg_mass': ('normal', 0, 10)}}), "
                                 f"got {mismatch!r}")
        self._distributions = {str(k): _distribution(str(k), d) for k, d in (mismatch or {}).items()}
        if self._distributions:
            try:
                Study(kind="montecarlo", case=res.task.case, controllers=("cfc",), perturb=perturb,
                      distributions=self._distributions, samples=1).validate()
            except StudyFileError as exc:
                raise ParameterError(f"mismatch: {exc}") from None
        self._study = {"perturb": perturb, "case": case, "forces": forces, "duration": duration, "task": task,
                       "hardware": res.hardware}
        self._options = dict(controller_options or {})
        self.force_weight, self.error_scale = float(force_weight), float(error_scale)
        self.dt = base.settings.control_period
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        RenderSettings(camera=camera, width=width, height=height).validate()
        self.render_mode, self._render_args = render_mode, (width, height, camera)
        self.bound = self._action_bound(action_bound, res.hardware.info().force_limit)
        self.action_space = spaces.Box(-self.bound, self.bound, dtype=np.float64)
        self.observation_space = self._observation_space(Params.nominal(), res.path.t_span[1], base.settings)
        self._plans = _PLANS
        self._loop: ClosedLoop | None = None
        self._sampler: np.random.Generator | None = None
        self._scene = None
        self._done = True
        self._episode_c: envstep.Episode | None = None  # the episode stepped compiled (None: the Python loop)
        self._batch = envstep.Batch(1)
        self._row = np.zeros((1, OBSERVATION_SIZE))

    # ------------------------------------------------------------------ spaces
    @staticmethod
    def _action_bound(bound: object, limit) -> np.ndarray:
        if bound is None:
            default = legs_and_twist(*UNLIMITED_BOUND)
            return np.where(np.isfinite(limit), limit, default).astype(float) if limit is not None else default
        try:
            b = np.broadcast_to(np.asarray(bound, dtype=float), (7,)).copy()
        except (TypeError, ValueError):
            b = None
        if b is None or not (np.isfinite(b).all() and (b > 0).all()):
            raise ParameterError(f"action_bound must be one number or 7, finite and > 0 [N, N m], got {bound!r}")
        return b

    @staticmethod
    def _observation_space(p: Params, t_end: float, settings) -> spaces.Box:
        """Finite bounds: the joints within their limits widened by twice the runaway margin (the loop stops a
        run beyond one margin), rates within a full range per period (per period squared)."""
        span = p.upper - p.lower
        margin = 2 * settings.runaway_joint_margin * span
        rate = span / settings.control_period
        lo = np.concatenate([[0.0], p.lower - margin, -rate, p.lower - margin, -rate, -rate / settings.control_period,
                             [-TIP_BOUND] * 3])
        hi = np.concatenate([[t_end + 1.0], p.upper + margin, rate, p.upper + margin, rate,
                             rate / settings.control_period, [TIP_BOUND] * 3])
        return spaces.Box(lo, hi, dtype=np.float64)

    # ------------------------------------------------------------------ episodes
    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        """A new episode (see the module's docstring for the seeds). ``options={"levels": {factor: level}}`` runs
        those levels instead of a draw."""
        if seed is not None:
            check_seed(seed)
        super().reset(seed=seed)
        if seed is not None or self._sampler is None:
            self._seed = int(seed) if seed is not None else int(self.np_random.integers(2**31))
            self._sampler, self._episode = sampler(self._seed), 0
        else:
            self._episode += 1
        levels = draw_levels(self._distributions, self._sampler) if self._distributions else {}
        if options and "levels" in options:
            levels = _levels(options["levels"])
        run_seed = self._seed + self._episode
        trial = Trial(index=self._episode, controller=self.residual or "cfc", levels=levels, seed=run_seed)
        spec = trial_spec(self._study, trial)
        if self._options:
            spec = dataclasses.replace(spec, controller_options=self._options)
        plan = self._plans.get(spec)
        self._loop = ClosedLoop(spec, plan)
        self._n = len(plan) if spec.duration is None else min(len(plan), int(math.floor(spec.duration / self.dt
                                                                                          + 1e-9)) + 1)
        self._levels, self._done, self._trace = levels, False, [self._loop.plant.tip]
        error = self._error()
        episode = envstep.Episode.create(self._loop, self._n, envstep.RESIDUAL if self.residual else envstep.GIVEN)
        self._episode_c = episode
        self._batch.put(0, episode)
        if episode is not None and not episode.first(self._row[0]):
            self._to_python()
        obs = self._observe() if episode is None else self._clip(self._row[0])
        return obs, self._info(error, None, None)

    def _to_python(self, sync: bool = True) -> None:
        """The episode's rest on the Python loop: its objects brought up to date (``sync``; False where a period of
        the loop's own has just raised, and they are as the loop left them), the trace from the series."""
        episode = self._episode_c
        if episode is None:
            return
        if sync:
            episode.sync()
        self._trace = list(episode.series[2][: episode.k + 1])
        self._episode_c = None
        self._batch.put(0, None)
        episode.leave()  # and out of a vector environment's batch, if it is in one

    def step(self, action):
        a = self._action(action)
        if self._episode_c is not None:
            self._batch.step(a[None, :], self._row)
            return self._compiled_result(int(self._batch.why[0]), a, self._row[0])
        loop = self._loop
        ctl = self._policy(a)
        try:
            step = loop.advance(ctl)
            obs = self._observe()
        except (DivergenceError, HardwareError) as exc:  # a runaway, or a sensor that reads what cannot be
            return self._failed(exc, ctl)
        return self._result(obs, step, ctl, self._error(), a)

    def _action(self, action) -> np.ndarray:
        """The action checked: 7 finite forces (an episode under way)."""
        if self._loop is None or self._done:
            raise ParameterError("the episode has ended (terminated or truncated) or not begun: call reset()")
        try:
            a = np.full(1, np.nan) if np.iscomplexobj(action) else np.ascontiguousarray(action, dtype=float)
        except (TypeError, ValueError):
            a = np.full(1, np.nan)
        if a.shape != (7,) or not np.isfinite(a).all():
            raise ParameterError(f"action must be 7 finite forces [N, N m] (the action space {self.action_space}), "
                                 f"got {action!r}")
        return a

    def _policy(self, a: np.ndarray):
        return _Given(a) if self.residual is None else _Residual(self._loop.controller, a)

    def _failed(self, exc: Exception, ctl):
        """A divergence ends the episode at what the runaway bound costs to the path's end."""
        loop = self._loop
        self._done = True
        left = self._n - 1 - loop.k
        cost = (left + 1) * loop.spec.settings.runaway_tip_error / self.error_scale
        info = self._info(math.nan, None, ctl)
        info["failure"] = str(exc)
        return self._last_obs.copy(), -cost, True, False, info

    def _compiled_result(self, why: int, a: np.ndarray, row: np.ndarray):
        """What :meth:`step` returns after the compiled period (``why``, :func:`vgt7sim.sim.envstep.steps`'
        code; ``row`` its observation): a period it handed back is the Python loop's (its error ends the episode,
        as there), an observation it could not make moves the episode to the Python loop."""
        episode, loop = self._episode_c, self._loop
        step = ctl = None
        if why != envstep.END:
            ctl = self._policy(a)
            try:
                step = episode.handback(why, ctl)
                python = step is None or not envstep.observe(episode.item, episode.k, row)
                if python:  # the Python loop measures, and steps the episode's rest
                    self._to_python()
                    obs = self._observe()
            except (DivergenceError, HardwareError) as exc:  # raised by the loop's own period or checks
                self._to_python(sync=False)
                return self._failed(exc, ctl)
            if not python:
                obs = self._clip(row)
        else:
            obs = self._clip(row)
        k = episode.k
        s_q, s_qd, s_tip, s_err, s_cmd, s_force = episode.series
        error = float(s_err[k])
        if step is None:
            command, applied, base = s_cmd[k - 1].copy(), s_force[k - 1].copy(), episode.base
        else:
            command, applied = np.asarray(step.action.force, float), np.asarray(step.applied, float)
            base = ctl.base_force if isinstance(ctl, _Residual) else None
        info = {"t": loop.plant.time, "error": error, "q": s_q[k].copy(), "qd": s_qd[k].copy(), "tip": s_tip[k].copy(),
                "r_des": loop.plan.r[k].copy(), "levels": dict(self._levels), "seed": loop.spec.seed,
                "episode_index": self._episode, "force_command": command, "force_applied": applied}
        if self.residual is not None:
            info["force_base"] = base.copy()
        return self._reward(obs, command, error, k, info, a)

    def _result(self, obs: np.ndarray, step, ctl, error: float, a: np.ndarray):
        info = self._info(error, step, ctl)
        if self.render_mode is not None:
            self._trace.append(self._loop.plant.tip)
        return self._reward(obs, np.asarray(step.action.force, float), error, self._loop.k, info, a)

    def _reward(self, obs, force: np.ndarray, error: float, k: int, info: dict, a):
        command = force / self.bound
        reward = -error / self.error_scale
        if self.force_weight:
            reward -= self.force_weight * la.dot(command, command) / 7.0
        truncated = k >= self._n - 1
        self._done = truncated
        info["outside_action_space"] = bool((np.abs(a) > self.bound).any())  # passed on: the hardware's limits hold it
        return obs, reward, False, truncated, info

    def _error(self) -> float:
        """The true tip error now [m], as the run's recorder computes it."""
        gap = self._loop.plan.r[self._loop.k] - self._loop.plant.tip
        return math.sqrt(la.dot(gap, gap))

    def _observe(self) -> np.ndarray:
        o = self._loop.observation()
        return self._clip(np.concatenate([[o.t], o.q, o.qd, o.q_des, o.qd_des, o.qdd_des, o.r_des]))

    def _clip(self, vec: np.ndarray) -> np.ndarray:
        box = self.observation_space
        self._last_obs = np.minimum(np.maximum(vec, box.low), box.high)  # a run stops well inside (the docstring)
        return self._last_obs.copy()

    def _info(self, error: float, step, ctl) -> dict[str, Any]:
        loop = self._loop
        plant = loop.plant
        info = {"t": plant.time, "error": error, "q": plant.q.copy(), "qd": plant.qd.copy(), "tip": plant.tip.copy(),
                "r_des": loop.plan.r[loop.k].copy(), "levels": dict(self._levels), "seed": loop.spec.seed,
                "episode_index": self._episode}  # "episode" is the ecosystem's (its return and length)
        if step is not None:
            info["force_command"] = np.asarray(step.action.force, float)
            info["force_applied"] = np.asarray(step.applied, float)
            if isinstance(ctl, _Residual):
                info["force_base"] = ctl.base_force.copy()
        return info

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: make the environment with render_mode='rgb_array'")
            return None
        if self._loop is None:
            raise ParameterError("render() before reset(): there is no state to draw")
        from vgt7sim.output.render import Scene

        params = self._loop.plant.params
        if self._scene is None or self._scene[0] is not params:
            self.close()
            width, height, camera = self._render_args
            self._scene = (params, Scene(params, RenderSettings(camera=camera, width=width, height=height)))
        scene = self._scene[1]
        scene.set_state(self._loop.plant.qpos)
        r = self._loop.plan.r
        path = r[:: max(1, len(r) // 400)]
        ep = self._episode_c
        tips = self._trace if ep is None else list(ep.series[2][: ep.k + 1])
        trace = np.asarray(tips[:: max(1, len(tips) // 400)] + [tips[-1]])
        return scene.frame(path=path, trace=trace)

    def close(self) -> None:
        if self._scene is not None:
            self._scene[1].close()
            self._scene = None

    # ------------------------------------------------------------------ state
    @property
    def loop(self) -> ClosedLoop | None:
        """The episode's closed loop (None before the first reset), up to date: an episode stepped compiled goes
        on through the Python loop from here, so that what is done to the loop holds."""
        self._to_python()
        return self._loop

    @property
    def compiled(self) -> bool:
        """Whether the episode steps compiled (:mod:`vgt7sim.sim.envstep`; else the Python loop)."""
        return self._episode_c is not None


def _levels(levels: object) -> dict[str, float]:
    """``options["levels"]`` checked: factor -> a finite level (each factor checks its range when applied)."""
    try:
        out = {str(k): float(v) for k, v in dict(levels).items()}
    except (TypeError, ValueError):
        out = None
    if out is None or not all(math.isfinite(v) for v in out.values()):
        raise ParameterError(f"options['levels'] must map factors to finite levels ({{'leg_mass': 20}}), got {levels!r}")
    return out
