"""Throughput of the Gymnasium environment: one environment (its compiled step and the Python loop's),
:class:`~vgt7sim.gym.TrackVecEnv` over N plants on 1 and 2 threads, Gymnasium's sync vector environment and (for
reference) the async one with a process per plant; beside them MuJoCo alone stepping the same plants through the
same controls (``mujoco.rollout`` and ``mujoco.batch`` replaying the environments' periods, bit for bit), the plant
alone and the loop alone, measured side by side in one run.

    python benchmarks/bench_gym.py [--steps 2000] [--sizes 1,2,4,8]

Each environment steps ``vgt7sim/TrackResidual-v0`` (dob-hw with a zero residual, Case 2 with forces, industrial).
A step is one control period: the sensor, dob-hw, the hardware, the task's force and 10 MuJoCo sub-steps.
"""

from __future__ import annotations

import argparse
import time

import _common
import gymnasium as gym
import numpy as np

import vgt7sim.gym
from vgt7sim.gym import TrackEnv, TrackVecEnv
from vgt7sim.sim import rollout

ID = "vgt7sim/TrackResidual-v0"


def rate(envs, n_envs: int, steps: int) -> float:
    """Plant steps per second of a (vector) environment: ``steps`` steps of each of its ``n_envs`` plants (a
    warm-up of 20 steps first: the kernels' load)."""
    zero = np.zeros((n_envs, 7)) if n_envs > 1 or hasattr(envs, "num_envs") else np.zeros(7)
    envs.reset(seed=list(range(n_envs)) if hasattr(envs, "num_envs") else 0)
    for _ in range(20):
        envs.step(zero)
    start = time.perf_counter()
    for _ in range(steps):
        envs.step(zero)
    return n_envs * steps / (time.perf_counter() - start)


def python_single(steps: int) -> float:
    """One environment on the Python loop (the compiled step off): the reference the compiled step is held to."""
    with rollout.compiled(False):
        return rate(gym.make(ID).unwrapped, 1, steps)


def plant_only(steps: int) -> tuple[float, float]:
    """Steps per second of the plant alone (the held force, no hardware or controller) and of the loop alone."""
    env = TrackEnv(residual="dob-hw")
    env.reset(seed=0)
    loop = env.loop
    force = np.zeros(7)
    plant = loop.plant
    start = time.perf_counter()
    for _ in range(steps):
        plant.step(force, f_tip=None, substep=loop._substep)
    plant_rate = steps / (time.perf_counter() - start)
    env.reset(seed=0)
    loop = env.loop
    start = time.perf_counter()
    for _ in range(steps):
        loop.advance()
    return plant_rate, steps / (time.perf_counter() - start)


def replayed(n_envs: int, steps: int, threads: int, rounds: int = 5) -> dict:
    """Environments stepping ``steps`` periods against MuJoCo alone stepping the same plants through the same
    controls, in ``rounds`` interleaved rounds (this machine's speed drifts by tens of per cent within a minute, so
    each round times ours and the references back to back and the ratio is the rounds' median).

    Ours: :class:`TrackEnv` (``n_envs`` 1) or :class:`TrackVecEnv` on ``threads`` threads, seeded, from a fresh
    start. The references replay what the same episodes applied (each period's ``ctrl`` and ``xfrc_applied``, the
    tool's force, recorded in a pass of their own) from the same states on as many threads: ``mujoco.rollout``
    (one MjData per thread) and ``mujoco.batch`` (mjbatch: live control arrays set from Python each period, as an
    environment would; an MjData per plant, as each environment has). Each replay must end bit for bit where the
    environments did (then it is the same MuJoCo work). Returns the median rates (plant periods/s), the median
    ratios and the checks."""
    import mujoco
    from mujoco import rollout as mj_rollout

    def started():
        if n_envs == 1:
            env = TrackEnv(**vgt7sim.gym.ENVIRONMENTS[ID])
            env.reset(seed=0)
            zero, envs = np.zeros(7), [env]
        else:
            env = TrackVecEnv(n_envs, threads=threads, **vgt7sim.gym.ENVIRONMENTS[ID])
            env.reset(seed=0)
            zero, envs = np.zeros((n_envs, 7)), env.envs
        for _ in range(20):  # past the first period (its drives primed at the start) and the kernels' load
            env.step(zero)
        return env, zero, [e._loop.plant for e in envs]

    env, zero, plants = started()
    m0 = plants[0].model
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    init = np.stack([_state(p.model, p.data, spec) for p in plants])
    init_fields = _fields(plants)
    warm = np.stack([p.data.qacc_warmstart.copy() for p in plants])
    control = np.zeros((n_envs, steps, mujoco.mj_stateSize(m0, control_spec)))
    for s in range(steps):
        env.step(zero)
        for i, p in enumerate(plants):  # what the period applied
            control[i, s] = _state(p.model, p.data, control_spec)
    final = np.stack([_state(p.model, p.data, spec) for p in plants])
    final_fields = _fields(plants)
    env.close()
    per_step = np.repeat(control, plants[0]._substeps, axis=1)  # the period's inputs held over its sub-steps
    models = [p.model for p in plants]
    datas = [mujoco.MjData(m0) for _ in range(threads)]
    rates: dict[str, list[float]] = {"ours": [], "rollout": [], "batch": []}
    same = {"rollout": True, "batch": True}
    with mj_rollout.Rollout(nthread=threads) as runner:
        for _ in range(rounds):
            env, zero, _ = started()
            start = time.perf_counter()
            for _ in range(steps):
                env.step(zero)
            rates["ours"].append(n_envs * steps / (time.perf_counter() - start))
            env.close()
            start = time.perf_counter()
            states, _ = runner.rollout(models, datas, init, per_step, control_spec=control_spec,
                                       initial_warmstart=warm)
            rates["rollout"].append(n_envs * steps / (time.perf_counter() - start))
            same["rollout"] &= bool(np.array_equal(states[:, -1, :], final))
            rate, ok = _batch_replay(plants, init_fields, control, threads, final_fields)
            rates["batch"].append(rate)
            same["batch"] &= ok
    ours = np.array(rates["ours"])
    return {"ours": float(np.median(ours)), **{f"{k}": float(np.median(rates[k])) for k in ("rollout", "batch")},
            **{f"{k}_ratio": float(np.median(ours / np.array(rates[k]))) for k in ("rollout", "batch")},
            **{f"{k}_same": same[k] for k in same}, "rounds": rounds}


_FIELDS = ("time", "qpos", "qvel", "act", "qacc_warmstart")


def _fields(plants) -> dict:
    return {f: np.stack([np.atleast_1d(np.array(getattr(p.data, f), dtype=float)) for p in plants]) for f in _FIELDS}


def _batch_replay(plants, init: dict, control: np.ndarray, threads: int, final: dict, persistent: bool = True):
    """The recorded periods replayed by ``mujoco.batch`` (mjbatch: a C++ pool, the GIL released, live control
    arrays set each period from Python as an environment would; ``persistent``: an MjData per plant, as each
    environment's plant has, else one per thread): its rate and whether it ends bit for bit where the environments
    did."""
    from mujoco import batch

    m0, n = plants[0].model, len(plants)
    nu, sub = m0.nu, plants[0]._substeps
    b = batch.Batch(m0, nsim=n, nthread=threads, persistent=persistent)
    for f in _FIELDS:
        b.bind(f)[:] = init[f].reshape(b.bind(f).shape)
    ctrl, xfrc = b.bind("ctrl"), b.bind("xfrc_applied")
    start = time.perf_counter()
    for s in range(control.shape[1]):
        ctrl[:] = control[:, s, :nu]
        xfrc[:] = control[:, s, nu:].reshape(xfrc.shape)
        b.step(nstep=sub)
    best = n * control.shape[1] / (time.perf_counter() - start)
    same = all(np.array_equal(b.bind(f).reshape(final[f].shape), final[f]) for f in ("qpos", "qvel", "act"))
    return best, same


def _state(m, d, spec) -> np.ndarray:
    import mujoco

    out = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, out, spec)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps of each plant per measurement")
    ap.add_argument("--sizes", default="1,8", help="numbers of plants of the vector environments")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds of each replayed comparison")
    ap.add_argument("--replay-steps", type=int, default=1000, help="periods of each plant in a replayed comparison "
                                                                       "(the same stretch of the path whatever the size)")
    ap.add_argument("--async-size", type=int, default=2, help="plants of the async (a process each) reference")
    a = ap.parse_args()
    sizes = [int(s) for s in a.sizes.split(",")]
    print(_common.machine())
    plant_rate, loop_rate = plant_only(a.steps)
    single = rate(gym.make(ID).unwrapped, 1, a.steps)
    slow = python_single(a.steps)
    rows = [["the plant alone (Plant.step: its sub-steps, no hardware)", 1, 1, f"{plant_rate:,.0f}", "-"],
            ["loop alone (ClosedLoop.advance, dob-hw)", 1, 1, f"{loop_rate:,.0f}", "-"],
            ["one environment (TrackEnv.step, compiled)", 1, 1, f"{single:,.0f}", "-"],
            ["one environment on the Python loop", 1, 1, f"{slow:,.0f}", f"{slow / single:.2f} of the compiled"]]
    for n in sizes:
        for threads in sorted({1, min(2, n)}):
            r = replayed(n, a.replay_steps, threads, a.rounds)
            what = "TrackEnv" if n == 1 else "TrackVecEnv"
            rows += [[f"{what} (median of {r['rounds']} rounds)", n, threads, f"{r['ours']:,.0f}", "-"],
                     ["MuJoCo alone: mujoco.rollout replaying its periods" + ("" if r["rollout_same"] else
                      " (NOT bit for bit)"), n, threads, f"{r['rollout']:,.0f}", f"ours {r['rollout_ratio']:.2f}x"],
                     ["MuJoCo alone: mujoco.batch (an MjData per plant) replaying them" + ("" if r["batch_same"] else
                      " (NOT bit for bit)"), n, threads, f"{r['batch']:,.0f}", f"ours {r['batch_ratio']:.2f}x"]]
    for n in sizes[1:]:
        envs = gym.make_vec(ID, num_envs=n, vectorization_mode="sync")
        r = rate(envs, n, max(a.steps // n, 200))
        envs.close()
        rows.append(["Gymnasium's sync vector environment, one process", n, 1, f"{r:,.0f}", "-"])
    if a.async_size:
        envs = gym.make_vec(ID, num_envs=a.async_size, vectorization_mode="async")
        r = rate(envs, a.async_size, max(a.steps // a.async_size, 200))
        envs.close()
        rows.append(["async vector environment, a process per plant", a.async_size, a.async_size, f"{r:,.0f}", "-"])
    print(_common.table(["what steps", "plants", "threads", "plant periods / s", "ratio"], rows))


if __name__ == "__main__":
    main()
