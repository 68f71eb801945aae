"""Throughput of the Gymnasium environment: one environment, Gymnasium's sync vector environment over N plants in one
process, and (for reference) the async one with a process per plant; beside them the plant alone and the loop
alone, measured side by side in one run.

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

import vgt7sim.gym  # noqa: F401 - registers the ids
from vgt7sim.gym import TrackEnv

ID = "vgt7sim/TrackResidual-v0"


def rate(envs, n_envs: int, steps: int) -> float:
    """Plant steps per second of a (vector) environment: ``steps`` steps of each of its ``n_envs`` plants."""
    zero = np.zeros((n_envs, 7)) if n_envs > 1 or hasattr(envs, "num_envs") else np.zeros(7)
    envs.reset(seed=list(range(n_envs)) if hasattr(envs, "num_envs") else 0)
    start = time.perf_counter()
    for _ in range(steps):
        envs.step(zero)
    return n_envs * steps / (time.perf_counter() - start)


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


def mujoco_part(steps: int, nsim: int, nthread: int) -> tuple[float, float]:
    """Control periods per second of MuJoCo alone (the plant's sub-steps, nothing of vgt7sim): one ``MjData``, and
    ``mujoco.batch`` over ``nsim`` copies of the same state on ``nthread`` threads."""
    import mujoco
    from mujoco import batch

    env = TrackEnv(residual="dob-hw")
    env.reset(seed=0)
    for _ in range(50):  # a state of the run, not the first sample's
        env.step(np.zeros(7))
    plant = env.loop.plant
    m, d, sub = plant.model, plant.data, plant._substeps
    state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_step(m, d, sub)
    one = steps / (time.perf_counter() - start)
    b = batch.Batch(m, nsim=nsim, nthread=nthread)
    rounds = max(steps // nsim, 50)
    start = time.perf_counter()
    for _ in range(rounds):
        b.qpos, b.qvel = d.qpos, d.qvel  # every simulation from the same state each round, as above
        b.step(nstep=sub)
    return one, nsim * rounds / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps of each plant per measurement")
    ap.add_argument("--sizes", default="1,2,4,8", help="numbers of plants of the vector environments")
    ap.add_argument("--async-size", type=int, default=2, help="plants of the async (a process each) reference")
    a = ap.parse_args()
    sizes = [int(s) for s in a.sizes.split(",")]
    print(_common.machine())
    plant_rate, loop_rate = plant_only(a.steps)
    single = rate(gym.make(ID).unwrapped, 1, a.steps)
    rows = [["the plant alone (Plant.step: its sub-steps, no hardware)", 1, f"{plant_rate:,.0f}", f"{plant_rate / single:.2f}"],
            ["loop alone (ClosedLoop.advance, dob-hw)", 1, f"{loop_rate:,.0f}", f"{loop_rate / single:.2f}"],
            ["one environment (TrackEnv.step)", 1, f"{single:,.0f}", "1.00"]]
    one, batched = mujoco_part(a.steps, 8, 2)
    rows += [["MuJoCo alone: the sub-steps on one MjData", 1, f"{one:,.0f}", f"{one / single:.2f}"],
             ["MuJoCo alone: mujoco.batch, 2 threads", 8, f"{batched:,.0f}", f"{batched / single:.2f}"]]
    for n in sizes:
        envs = gym.make_vec(ID, num_envs=n, vectorization_mode="sync")
        r = rate(envs, n, max(a.steps // n, 200))
        envs.close()
        rows.append(["sync vector environment, one process", n, f"{r:,.0f}", f"{r / single:.2f}"])
    if a.async_size:
        envs = gym.make_vec(ID, num_envs=a.async_size, vectorization_mode="async")
        r = rate(envs, a.async_size, max(a.steps // a.async_size, 200))
        envs.close()
        rows.append(["async vector environment, a process per plant", a.async_size, f"{r:,.0f}", f"{r / single:.2f}"])
    print(_common.table(["what steps", "plants", "plant steps / s", "/ one environment"], rows))


if __name__ == "__main__":
    main()
