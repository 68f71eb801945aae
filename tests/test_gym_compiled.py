"""The compiled environment step (:mod:`vgt7sim.sim.envstep`) and the vector environment on it
(:class:`vgt7sim.gym.TrackVecEnv`), held bit for bit to the Python loop's environment and to Gymnasium's own sync
vector environment: every observation, reward, end and info, through the periods the kernel hands back."""

from __future__ import annotations

import collections

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import vgt7sim.gym  # noqa: E402 - registers the ids
from vgt7sim.errors import ParameterError  # noqa: E402
from vgt7sim.gym import TrackEnv, TrackVecEnv  # noqa: E402
from vgt7sim.sim import envstep, rollout  # noqa: E402

pytestmark = pytest.mark.xdist_group("envstep")  # one worker compiles the batch kernels for every test here


def same(a, b, path="") -> None:
    """``a`` and ``b`` equal bit for bit, through tuples, lists, dicts and arrays (NaN where NaN)."""
    if isinstance(a, dict):
        assert set(a) == set(b), (path, set(a) ^ set(b))
        for k in a:
            same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        b = np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), (path, a, b)
    else:
        assert type(a) is type(b) and (a == b or (a != a and b != b)), (path, a, b)


def episode(compiled: bool, steps: int, scale: float, seed: int = 3, **kwargs) -> tuple[list, bool]:
    """An episode of random actions: every reset's and step's return, and whether it stepped compiled."""
    with rollout.compiled(compiled):
        env = TrackEnv(**kwargs)
        out = [env.reset(seed=seed)]
        was = env.compiled
        rng = np.random.default_rng(0)
        for _ in range(steps):
            out.append(env.step(rng.normal(0.0, scale, 7)))
            if out[-1][2] or out[-1][3]:
                break
    return out, was


@pytest.fixture
def handed_back(monkeypatch):
    """The periods the kernel hands back to the Python loop, by code."""
    seen = collections.Counter()
    original = envstep.Episode.handback

    def spy(self, why, controller):
        seen[why] += 1
        return original(self, why, controller)

    monkeypatch.setattr(envstep.Episode, "handback", spy)
    return seen


@pytest.mark.parametrize(("kwargs", "scale", "codes"), [
    ({"hardware": "industrial", "residual": "dob-hw"}, 2.0, set()),
    ({"hardware": "ideal", "residual": None}, 60.0, {envstep.CHECK}),  # the forces themselves: a runaway
    ({"hardware": "budget", "residual": "dob-hw", "controller_options": {"saturation": "task"}}, 1.0,
     {envstep.BAIL}),  # every saturated period is the loop's
    ({"hardware": "budget", "residual": "dob-hw", "controller_options": {"saturation": "task"}}, 100.0,
     {envstep.BAIL}),  # a runaway inside a period the loop computes: its step count as the loop leaves it
    ({"hardware": "budget-drive", "residual": "dob-hw"}, 1.0, set()),  # the motors' line in each sub-step
    ({"hardware": "industrial-drive", "residual": "cfc"}, 1.0, set()),
    ({"hardware": "ideal", "residual": "dob"}, 1.0, set()),
], ids=["industrial-dob-hw", "ideal-forces-runaway", "budget-saturated-task", "budget-saturated-runaway",
        "budget-drive", "industrial-drive-cfc", "ideal-dob"])
def test_the_compiled_step_is_the_python_loops_bit_for_bit(kwargs, scale, codes, handed_back):
    fast, was_fast = episode(True, 300, scale, force_weight=0.2, **kwargs)
    assert was_fast  # the kernel stepped it (else this compares the loop with itself)
    assert set(handed_back) == codes
    slow, was_slow = episode(False, 300, scale, force_weight=0.2, **kwargs)
    assert not was_slow
    same(fast, slow)
    if envstep.CHECK in codes or scale > 50:
        assert fast[-1][2] and "runaway" in fast[-1][4]["failure"]  # terminated, and named as the loop names it
    else:
        assert len(fast) == 301 and fast[-1][4]["error"] > 0.0


def test_the_mismatch_environment_across_its_resets():
    """A fresh robot at each reset (TrackMismatch-v0): three episodes, the second and third from unseeded resets."""
    def three(compiled):
        with rollout.compiled(compiled):
            env = gym.make("vgt7sim/TrackMismatch-v0", duration=0.03).unwrapped
            out = [env.reset(seed=11)]
            for _ in range(3):
                while True:
                    out.append(env.step(np.full(7, 0.5)))
                    if out[-1][3]:
                        break
                out.append(env.reset())
                assert env.compiled is compiled
        return out

    fast = three(True)
    same(fast, three(False))
    assert len({o[1]["levels"]["leg_mass"] for o in fast if len(o) == 2}) == 4  # four robots


def test_the_loop_is_the_episode_s_own_once_asked_for():
    """``env.loop`` brings the loop's objects up to date and steps the rest of the episode on them."""
    def run(compiled):
        with rollout.compiled(compiled):
            env = TrackEnv(hardware="industrial", residual="dob-hw", duration=0.1)
            out = [env.reset(seed=4)]
            for k in range(100):
                if k == 40:
                    assert env.loop.k == 40 and not env.compiled
                out.append(env.step(np.full(7, 0.3)))
        return out

    same(run(True), run(False))


def vector_run(make, n: int, steps: int, scale, seed=5) -> list:
    envs = make()
    out = [envs.reset(seed=seed)]
    rng = np.random.default_rng(1)
    for _ in range(steps):
        out.append(envs.step(rng.normal(0.0, 1.0, (n, 7)) * scale))
    envs.close()
    return out


@pytest.mark.parametrize("threads", [1, 2])
def test_the_vector_env_is_gymnasiums_sync_vector_bit_for_bit(threads):
    """Three plants through two autoresets each (51-sample episodes), residuals and a force weight."""
    if threads > envstep.max_threads():
        pytest.skip(f"numba has {envstep.max_threads()} thread(s) here (NUMBA_NUM_THREADS)")
    kw = {"duration": 0.05, "hardware": "industrial", "force_weight": 0.3}
    ours = vector_run(lambda: gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=3, threads=threads, **kw), 3, 130,
                      2.0)
    theirs = vector_run(lambda: gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=3, vectorization_mode="sync",
                                             **kw), 3, 130, 2.0)
    same(ours, theirs)
    assert sum(int(o[3].sum()) for o in ours[1:]) == 6


def test_a_vector_env_where_one_plant_runs_away_and_the_others_go_on():
    """The forces as actions, one plant's far too large: it ends (the loop's check), resets the step after, while
    the others step on compiled."""
    kw = {"duration": 0.2, "hardware": "ideal", "residual": None}
    scale = np.array([[0.0], [200.0], [0.0]])
    ours = vector_run(lambda: TrackVecEnv(3, **kw), 3, 120, scale)
    theirs = vector_run(lambda: gym.make_vec("vgt7sim/Track-v0", num_envs=3, vectorization_mode="sync", **kw), 3, 120,
                        scale)
    same(ours, theirs)
    ends = np.array([o[2] for o in ours[1:]])
    assert ends[:, 1].any() and not ends[:, [0, 2]].any()


def test_a_vector_env_of_episodes_the_kernel_does_not_step():
    """dob-kf has no compiled law: every plant steps its Python loop, as Gymnasium's vector would."""
    kw = {"duration": 0.02, "hardware": "industrial", "residual": "dob-kf"}
    ours = vector_run(lambda: TrackVecEnv(2, **kw), 2, 30, 1.0)
    theirs = vector_run(lambda: gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=2, vectorization_mode="sync", **kw),
                        2, 30, 1.0)
    same(ours, theirs)


def test_make_vec_builds_the_vector_env_and_sync_still_gymnasiums():
    envs = gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=2, duration=0.01)
    assert isinstance(envs, TrackVecEnv) and envs.single_action_space.shape == (7,)
    assert envs.observation_space.shape == (2, vgt7sim.gym.OBSERVATION_SIZE)
    envs.close()
    sync = gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=2, vectorization_mode="sync", duration=0.01)
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    sync.close()


def test_bad_vector_arguments_are_named():
    with pytest.raises(ParameterError, match="num_envs"):
        TrackVecEnv(0)
    with pytest.raises(ParameterError, match="threads = 99"):
        TrackVecEnv(2, threads=99)
    envs = TrackVecEnv(2, duration=0.01)
    with pytest.raises(ParameterError, match="one each"):
        envs.reset(seed=[1, 2, 3])
    envs.reset(seed=0)
    for bad in (np.zeros((3, 7)), "forces", [[0.0] * 7, [0.0] * 6], np.zeros((2, 7)) * 1j):
        with pytest.raises(ParameterError, match=r"\(2, 7\)"):
            envs.step(bad)
    bad = np.zeros((2, 7))
    bad[1, 3] = np.nan
    with pytest.raises(ParameterError, match=r"actions\[1\]"):
        envs.step(bad)


def test_the_vector_env_clips_to_the_observation_box_as_gymnasiums(monkeypatch):
    """A box narrower than the runs (the joint rates within 1 mm/s): the observations the vector environment clips
    in its compiled call are those of Gymnasium's sync vector over the same environments, at the bounds."""
    original = TrackEnv._observation_space

    def narrow(p, t_end, settings):
        box = original(p, t_end, settings)
        low, high = box.low.copy(), box.high.copy()
        low[8:15], high[8:15] = -1e-3, 1e-3
        return gym.spaces.Box(low, high, dtype=np.float64)

    monkeypatch.setattr(TrackEnv, "_observation_space", staticmethod(narrow))
    kw = {"duration": 0.03, "hardware": "industrial"}
    ours = vector_run(lambda: gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=2, **kw), 2, 40, 5.0)
    theirs = vector_run(lambda: gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=2, vectorization_mode="sync", **kw),
                        2, 40, 5.0)
    same(ours, theirs)
    rates = np.array([o[0][:, 8:15] for o in ours[1:]])
    assert (np.abs(rates) == 1e-3).mean() > 0.5


def test_a_vector_envs_loop_read_mid_episode_moves_that_plant_to_the_python_loop():
    """Reading one environment's ``loop`` mid-episode moves its episode to the Python loop (and out of the batch's
    compiled call), as in Gymnasium's sync vector; the others go on compiled."""
    kw = {"duration": 0.03, "hardware": "industrial"}

    def run(make, env_of):
        envs = make()
        out = [envs.reset(seed=3)]
        rng = np.random.default_rng(2)
        for k in range(40):
            if k in (12, 20):  # the loop read (and from then on stepped) is up to date
                assert env_of(envs).loop.k == k
            out.append(envs.step(rng.normal(0.0, 2.0, (2, 7))))
        compiled = [e.compiled for e in (envs.envs if isinstance(envs, TrackVecEnv) else [])]
        envs.close()
        return out, compiled

    ours, compiled = run(lambda: gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=2, **kw), lambda e: e.envs[1])
    theirs, _ = run(lambda: gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=2, vectorization_mode="sync", **kw),
                    lambda e: e.envs[1].unwrapped)
    same(ours, theirs)
    assert compiled == [True, True]  # both reset since (31-sample episodes), compiled again


def test_a_refused_action_steps_no_plant():
    """The usual step checks the actions inside the compiled call, before any period: a refused one leaves every
    plant where it was (the run goes on as if the call had not been made), on one thread and two."""
    assert envstep.OBSERVATION == vgt7sim.gym.OBSERVATION_SIZE
    for threads in (1, min(2, envstep.max_threads())):
        def run(refuse_at):
            envs = gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=3, duration=0.02, hardware="industrial",
                                force_weight=0.3, threads=threads)
            out = [envs.reset(seed=2)]
            rng = np.random.default_rng(4)
            for k in range(25):
                a = rng.normal(0.0, 2.0, (3, 7))
                if k == refuse_at:
                    bad = a.copy()
                    bad[2, 0] = np.inf
                    with pytest.raises(ParameterError, match=r"actions\[2\]"):
                        envs.step(bad)
                out.append(envs.step(a))
            envs.close()
            return out

        same(run(7), run(None))


def test_a_changed_callee_drops_the_batch_kernels_cache(tmp_path, monkeypatch):
    """numba checks a kernel's own file only, and the batch's cache holds the period's code: a change in any file
    the period calls drops the caches of the period's and the batch's files, and nothing else."""
    monkeypatch.setattr(rollout.periods._cache, "_cache_path", str(tmp_path))
    names = ("envstep.steps-90.py311.nbi", "envstep.steps-90.py311.1.nbc", "period_kernels.periods-30.py311.nbi",
             "stage_kernels.measure-41.py311.1.nbc", "plant.other-3.py311.nbi")
    for name in names:
        (tmp_path / name).write_text("x")
    (tmp_path / "period_kernels.deps").write_text("a fingerprint of other sources")
    rollout._fresh_cache()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["period_kernels.deps", "plant.other-3.py311.nbi"]
    (tmp_path / names[0]).write_text("x")  # compiled again from the sources the fingerprint now holds: kept
    rollout._fresh_cache()
    assert (tmp_path / names[0]).exists()
