"""The Gymnasium environment: Gymnasium's own checker, the episode against ``vgt7sim.run`` bit for bit, the seeds
against the study's sampler, termination, rewards, rendering and the vector environment."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from vgt7sim import RunSpec, run  # noqa: E402
from vgt7sim.errors import ParameterError, UnknownNameError  # noqa: E402
from vgt7sim.gym import ENVIRONMENTS, LAYOUT, TrackEnv  # noqa: E402
from vgt7sim.studies.runner import trial_spec  # noqa: E402
from vgt7sim.studies.spec import Study  # noqa: E402

pytestmark = pytest.mark.xdist_group("envstep")  # the worker that compiles the environments' step (conftest)


def episode(env, actions=None, *, seed=None, options=None):
    """Run an episode: (errors from the reset on, rewards, last info, terminated)."""
    obs, info = env.reset(seed=seed, options=options)
    errors, rewards = [info["error"]], []
    k = 0
    while True:
        a = np.zeros(7) if actions is None else actions[k]
        obs, reward, terminated, truncated, info = env.step(a)
        assert env.observation_space.contains(obs)
        errors.append(info["error"])
        rewards.append(reward)
        k += 1
        if terminated or truncated:
            return np.array(errors), np.array(rewards), info, terminated


@pytest.mark.parametrize("env_id", sorted(ENVIRONMENTS))
def test_check_env_passes(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, duration=0.05)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*symmetric and normalized space.*")  # forces in N, by design
        check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.dt == pytest.approx(1e-3)
    assert env.unwrapped.metadata["render_fps"] == 1000  # Gymnasium MuJoCo's convention: one frame per step


def test_zero_residual_is_the_run_bit_for_bit():
    """dob-hw with a zero residual, Case 2 with forces under industrial: the error series of vgt7sim.run."""
    env = TrackEnv(case=2, hardware="industrial", residual="dob-hw", duration=1.0)
    errors, rewards, _, terminated = episode(env, seed=3)
    r = run(RunSpec(case=2, controller="dob-hw", forces=True, hardware="industrial", seed=3, duration=1.0))
    assert not terminated and len(errors) == len(r.series["err"]) == 1001
    np.testing.assert_array_equal(errors, r.series["err"])
    assert rewards.sum() == pytest.approx(-r.series["err"][1:].sum() / 1e-3, rel=1e-12)
    assert r.series["err"].max() > 5e-6  # a real run under the counts' noise and the task's force, not zero


def test_force_action_replays_the_run():
    """The action as the forces: the commands a run of cfc recorded, fed back, give its error series again."""
    spec = RunSpec(case=2, controller="cfc", forces=True, hardware="budget", seed=1, duration=0.4)
    r = run(spec)
    env = TrackEnv(case=2, hardware="budget", duration=0.4)
    errors, _, info, _ = episode(env, r.series["force_cmd"], seed=1)
    np.testing.assert_array_equal(errors, r.series["err"])
    np.testing.assert_array_equal(info["force_command"], r.series["force_cmd"][-2])


def test_seeds_draw_the_studys_samples():
    kwargs = ENVIRONMENTS["vgt7sim/TrackMismatch-v0"]
    env = gym.make("vgt7sim/TrackMismatch-v0", duration=0.02).unwrapped
    dists = env._distributions
    study = Study(kind="montecarlo", case=2, controllers=("dob-hw",), forces=True, seed=11, distributions=dists,
                  samples=3, hardware="industrial")
    trials = study.trials()
    infos = [env.reset(seed=11)[1], env.reset()[1], env.reset()[1]]
    for i, (trial, info) in enumerate(zip(trials, infos, strict=True)):
        assert info["levels"] == trial.levels and set(info["levels"]) == set(kwargs["mismatch"])
        assert info["seed"] == 11 + i and info["episode_index"] == i
    assert infos[0]["levels"] != infos[1]["levels"]
    again = env.reset(seed=11)[1]
    assert again["levels"] == infos[0]["levels"]
    other = env.reset(seed=12)[1]
    assert other["levels"] != infos[0]["levels"]


def test_mismatch_episode_is_the_studys_trial():
    """Episode 1 after reset(seed=4) with a zero residual is the run of the study's trial 1 (its plant perturbed)."""
    env = TrackEnv(case=2, residual="dob-hw", duration=0.3, mismatch={"leg_mass": ("normal", 0.0, 20.0),
                                                                     "payload_mass": ("uniform", 0.0, 1.0)})
    env.reset(seed=4)
    errors, _, info, _ = episode(env)
    study = Study(kind="montecarlo", case=2, controllers=("dob-hw",), forces=True, seed=4, duration=0.3,
                  distributions=env._distributions, samples=2, hardware="industrial")
    trial = study.trials()[1]
    trial = type(trial)(index=1, controller="dob-hw", levels=trial.levels, seed=5)
    r = run(trial_spec(study.as_dict(), trial))
    assert info["levels"] == trial.levels and trial.levels["payload_mass"] > 0
    np.testing.assert_array_equal(errors, r.series["err"])
    nominal = run(RunSpec(case=2, controller="dob-hw", forces=True, hardware="industrial", seed=5, duration=0.3))
    assert not np.array_equal(nominal.series["err"], errors)  # the draw changed the plant


def test_same_seed_same_episode_other_seed_other():
    env = gym.make("vgt7sim/TrackResidual-v0", duration=0.2).unwrapped
    a, _, _, _ = episode(env, seed=7)
    b, _, _, _ = episode(env, seed=7)
    c, _, _, _ = episode(env, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_divergence_terminates_and_costs_the_runaway_to_the_end():
    env = TrackEnv(case=2, hardware="ideal", duration=1.0)
    push = np.array([1000.0, -1000.0, 1000.0, -1000.0, 1000.0, -1000.0, 0.0])
    errors, rewards, info, terminated = episode(env, [push] * 1000, seed=0)
    assert terminated and "runaway" in info["failure"]
    k = len(rewards)  # the step that ran away
    left = 1000 - k
    assert rewards[-1] == pytest.approx(-(left + 1) * 0.05 / 1e-3)
    assert math.isnan(errors[-1])
    with pytest.raises(ParameterError, match="call reset"):
        env.step(np.zeros(7))


def test_reward_weights_the_commanded_force():
    env = TrackEnv(case=2, residual="cfc", force_weight=0.5, error_scale=1e-4, duration=0.01)
    env.reset(seed=0)
    residual = np.full(7, 3.0)
    _, reward, _, _, info = env.step(residual)
    np.testing.assert_array_equal(info["force_command"], info["force_base"] + residual)
    f = info["force_command"] / env.bound
    assert reward == pytest.approx(-info["error"] / 1e-4 - 0.5 * float(f @ f) / 7, rel=1e-12)
    np.testing.assert_array_equal(env.bound, [200.0] * 6 + [20.0])  # industrial's limits
    assert TrackEnv(hardware="ideal").bound.tolist() == [1000.0] * 6 + [100.0]


def test_observation_is_what_the_controller_sees():
    env = TrackEnv(case=2, hardware="industrial", residual="dob-hw", duration=0.05)
    obs, info = env.reset(seed=0)
    seen = env.loop.observation()
    np.testing.assert_array_equal(obs[LAYOUT["q"]], seen.q)
    np.testing.assert_array_equal(obs[LAYOUT["r_des"]], info["r_des"])
    assert np.abs(obs[LAYOUT["q"]] - info["q"]).max() <= 0.05e-6 + 1e-12  # counted to 0.1 um, the truth in info
    assert not np.array_equal(obs[LAYOUT["q"]], info["q"])


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"residual": "pid"}, UnknownNameError, "pid"),
    ({"mismatch": {"leg_mas": ("normal", 0, 1)}}, UnknownNameError, "leg_mas"),
    ({"mismatch": {"leg_mass": ("gauss", 0, 1)}}, ParameterError, "gauss"),
    ({"mismatch": {"leg_mass": ("normal", 0, -1)}}, ParameterError, "std"),
    ({"perturb": "robot"}, UnknownNameError, "robot"),
    ({"error_scale": 0.0}, ParameterError, "error_scale"),
    ({"force_weight": float("nan")}, ParameterError, "force_weight"),
    ({"action_bound": -1.0}, ParameterError, "action_bound"),
    ({"render_mode": "human"}, UnknownNameError, "human"),
    ({"hardware": "nonesuch"}, UnknownNameError, "nonesuch"),
    ({"mismatch": "leg_mass"}, ParameterError, "mismatch must map"),
    ({"camera": "nope"}, UnknownNameError, "nope"),
    ({"width": 0}, ParameterError, "render size"),
])
def test_bad_arguments_are_named(kwargs, error, match):
    with pytest.raises(error, match=match):
        TrackEnv(**kwargs)


def test_bad_actions_are_named():
    env = TrackEnv(duration=0.01)
    with pytest.raises(ParameterError, match="reset"):
        env.step(np.zeros(7))
    with pytest.raises(ParameterError, match="seed"):
        env.reset(seed=-1)
    for levels in ("leg_mass", {"leg_mass": "x"}, {"leg_mass": float("inf")}):
        with pytest.raises(ParameterError, match="levels"):
            env.reset(seed=0, options={"levels": levels})
    with pytest.raises(ParameterError, match="outside its range"):
        env.reset(seed=0, options={"levels": {"leg_mass": 1e9}})
    env.reset(seed=0)
    for bad in (np.zeros(6), [0.0] * 6 + [float("nan")], "forces", np.ones(7) * 1j):
        with pytest.raises(ParameterError, match="7 finite forces"):
            env.step(bad)


def test_render_draws_the_robot():
    pytest.importorskip("mujoco")
    env = TrackEnv(residual="dob-hw", duration=0.01, render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    env.step(np.zeros(7))
    frame = env.render()
    env.close()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20  # a scene, not a blank frame


def test_vector_env_steps_each_plant_as_alone():
    envs = gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=2, vectorization_mode="sync", duration=0.1)
    envs.reset(seed=[5, 9])
    errs = [[], []]
    for _ in range(100):
        infos = envs.step(np.zeros((2, 7)))[4]
        for i in range(2):
            errs[i].append(infos["error"][i])
    envs.close()
    for i, seed in enumerate((5, 9)):
        alone, _, _, _ = episode(TrackEnv(residual="dob-hw", duration=0.1), seed=seed)
        np.testing.assert_array_equal(errs[i], alone[1:])


def test_controller_options_reach_the_residual_controller():
    options = {"disturbance_drift": 5.0}
    env = TrackEnv(residual="dob-hw", controller_options=options, duration=0.2)
    errors, _, _, _ = episode(env, seed=2)
    r = run(RunSpec(case=2, controller="dob-hw", controller_options=options, forces=True, hardware="industrial",
                    seed=2, duration=0.2))
    np.testing.assert_array_equal(errors, r.series["err"])
    plain, _, _, _ = episode(TrackEnv(residual="dob-hw", duration=0.2), seed=2)
    assert not np.array_equal(plain, errors)


@pytest.mark.parametrize("perturb", ["model", "both"])
def test_model_and_hardware_draws_are_the_studys_trials(perturb):
    """A draw that perturbs the controller's model (its plan too) and the hardware: episode 0 after a seeded reset is
    the study's trial 0, error for error."""
    mismatch = {"platform_mass": ("uniform", -20.0, 20.0), "force_lag_bandwidth": ("uniform", 200.0, 400.0)}
    env = TrackEnv(residual="dob-hw", duration=0.2, perturb=perturb, mismatch=mismatch)
    errors, _, info, _ = episode(env, seed=6)
    study = Study(kind="montecarlo", case=2, controllers=("dob-hw",), forces=True, seed=6, duration=0.2,
                  perturb=perturb, distributions=env._distributions, samples=1, hardware="industrial")
    trial = study.trials()[0]
    assert info["levels"] == trial.levels
    np.testing.assert_array_equal(errors, run(trial_spec(study.as_dict(), trial)).series["err"])


class _GoesBlind:
    """A user's sensor that reads NaN from 10 ms on (a broken cable)."""

    def reset(self, rng) -> None:
        pass

    def measure(self, t, q, qd):
        return (np.full(7, np.nan), qd) if t > 0.01 else (q, qd)


def test_a_sensor_that_reads_nan_terminates_the_episode_with_its_name():
    from vgt7sim.hardware.profile import Hardware

    env = TrackEnv(hardware=Hardware(name="blind", sensor=_GoesBlind()), duration=0.05)
    _, _, info, terminated = episode(env, seed=0)
    assert terminated and "sensor _GoesBlind measured a non-finite q" in info["failure"]
    assert 0.01 < info["t"] < 0.02


def test_an_action_beyond_its_bounds_meets_the_hardwares_limit_whatever_its_size():
    """1e9 and 1e12 N alike (the second beyond what MuJoCo takes as a control): the drives' limit holds both, the
    same force is applied, and info says the action was outside its space."""
    out = {}
    for big in (1e9, 1e12):
        env = TrackEnv(hardware="industrial-drive", duration=0.01)
        env.reset(seed=0)
        for _ in range(3):
            _, _, terminated, _, info = env.step(np.full(7, big))
            assert info["outside_action_space"] and not terminated
        out[big] = info["force_applied"]
    np.testing.assert_array_equal(out[1e9], out[1e12])
    np.testing.assert_allclose(out[1e9], env.bound, rtol=1e-9)
    env.reset(seed=0)
    assert not env.step(np.zeros(7))[4]["outside_action_space"]


def test_the_ecosystems_episode_statistics_pass_through():
    """Gymnasium's RecordEpisodeStatistics writes info["episode"] (return, length); the environment leaves the key
    to it (Stable-Baselines3's Monitor and learners read it there)."""
    env = gym.wrappers.RecordEpisodeStatistics(gym.make("vgt7sim/TrackResidual-v0", duration=0.02))
    _, info = env.reset(seed=0)
    assert "episode" not in info and info["episode_index"] == 0
    total, steps = 0.0, 0
    while True:
        _, reward, terminated, truncated, info = env.step(np.zeros(7))
        total, steps = total + reward, steps + 1
        if terminated or truncated:
            break
    assert info["episode"]["l"] == steps and info["episode"]["r"] == pytest.approx(total)


def test_a_learning_client_runs_on_the_environment():
    """Stable-Baselines3 (where installed): its checker, then PPO learning a few hundred steps through its Monitor on
    the residual environment, as its users would."""
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env
    from stable_baselines3.common.monitor import Monitor

    env = gym.make("vgt7sim/TrackResidual-v0", duration=0.05)
    check_env(env, warn=False)
    model = sb3.PPO("MlpPolicy", Monitor(env), n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert len(model.ep_info_buffer) >= 2 and all({"r", "l"} <= set(e) for e in model.ep_info_buffer)
