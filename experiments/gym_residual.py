"""The Gymnasium environment in use: shipped controllers through it against ``vgt7sim run``, and a residual on
dob-hw searched by the cross-entropy method (CEM), with no RL framework.

    python experiments/gym_residual.py [--out results/gym_residual] [--iterations 8] [--population 12]

1. **Evaluation.** cfc and dob-hw with a zero residual (``vgt7sim/TrackResidual-v0``, Case 2 with forces under
   ``industrial``, seeds 0-2), each beside ``vgt7sim.run`` of the same controller and seed: the episode's return
   against ``-sum(err) / error_scale`` of the run, and the RMS error of each.
2. **A residual by CEM.** A linear residual per joint on what the controller sees,
   ``dF_i = a_i e_i + b_i de_i + c_i qdd_des_i`` (e = q_des - q in um, de in mm/s, qdd_des in m/s^2: 21 numbers),
   searched on 1 s episodes of seeds 10-11, then evaluated on the whole path for seeds 0-4 against dob-hw alone.
   The bound of this task and profile (``vgt7sim analyze --bound``) is beside it.

Writes ``summary.json`` (atomically) and prints the tables.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np

import vgt7sim.gym  # noqa: F401 - registers the ids
from vgt7sim import RunSpec, run
from vgt7sim.files import atomic_write_json
from vgt7sim.gym import LAYOUT

ID = "vgt7sim/TrackResidual-v0"
SCALE = np.array([1e-6, 1e-3, 1.0])  # e [m -> um], de [m/s -> mm/s], qdd_des [m/s^2]


def features(obs: np.ndarray) -> np.ndarray:
    """(3, 7): the tracking error, its rate and the desired acceleration, each in the unit of its gain."""
    e = obs[LAYOUT["q_des"]] - obs[LAYOUT["q"]]
    de = obs[LAYOUT["qd_des"]] - obs[LAYOUT["qd"]]
    return np.stack([e, de, obs[LAYOUT["qdd_des"]]]) / SCALE[:, None]


def episode(env, theta: np.ndarray | None, seed: int) -> dict:
    """One episode of the linear residual ``theta`` (3, 7) (None: zero)."""
    obs, info = env.reset(seed=seed)
    errors, ret = [info["error"]], 0.0
    lo, hi = env.action_space.low, env.action_space.high
    while True:
        a = np.zeros(7) if theta is None else np.clip((theta * features(obs)).sum(axis=0), lo, hi)
        obs, reward, terminated, truncated, info = env.step(a)
        ret += reward
        errors.append(info["error"])
        if terminated or truncated:
            break
    e = np.asarray(errors)
    return {"return": ret, "terminated": bool(terminated), "rms_um": float(np.sqrt(np.nanmean(e ** 2)) * 1e6),
            "max_um": float(np.nanmax(e) * 1e6), "errors": e}


def evaluate(seeds: list[int]) -> list[dict]:
    rows = []
    for controller in ("cfc", "dob-hw"):
        env = gym.make(ID, residual=controller).unwrapped
        for seed in seeds:
            ep = episode(env, None, seed)
            r = run(RunSpec(case=2, controller=controller, forces=True, hardware="industrial", seed=seed))
            err = r.series["err"]
            rows.append({"controller": controller, "seed": seed, "env_return": ep["return"],
                         "run_return": float(-err[1:].sum() / env.error_scale),
                         "equal_errors": bool(np.array_equal(ep["errors"], err)), "env_rms_um": ep["rms_um"],
                         "run_rms_um": float(np.sqrt(np.mean(err ** 2)) * 1e6)})
            print(f"  {controller} seed {seed}: return {ep['return']:.6f} (run {rows[-1]['run_return']:.6f}), "
                  f"errors equal: {rows[-1]['equal_errors']}", flush=True)
    return rows


def cem(iterations: int, population: int, elite: int, seeds: list[int], duration: float, rng) -> tuple[np.ndarray, list]:
    """The cross-entropy method on the 21 residual gains: the mean return over ``seeds``, a diagonal Gaussian."""
    env = gym.make(ID, duration=duration).unwrapped
    # the first spread: a tenth of dob-hw's own stiffness (about 0.05 N/um per leg), 20 N s/m, 0.3 kg
    mean, std = np.zeros((3, 7)), np.array([0.005, 0.02, 0.3])[:, None] * np.ones((3, 7))
    history = []

    def score(theta):
        return float(np.mean([episode(env, theta, s)["return"] for s in seeds]))

    base = score(None)
    print(f"  dob-hw alone: mean return {base:.2f} over {duration:g} s episodes", flush=True)
    best, best_score = np.zeros((3, 7)), base
    for it in range(iterations):
        start = time.perf_counter()
        thetas = mean + std * rng.standard_normal((population, 3, 7))
        thetas[0] = best  # the best so far stays in the population (elitism): the search never loses it
        scores = np.array([score(t) for t in thetas])
        order = np.argsort(scores)[::-1][:elite]
        mean, std = thetas[order].mean(axis=0), thetas[order].std(axis=0) + 1e-3
        if scores[order[0]] > best_score:
            best, best_score = thetas[order[0]], float(scores[order[0]])
        history.append({"iteration": it, "best": float(scores[order[0]]), "best_new": float(scores[1:].max()),
                        "elite_mean": float(scores[order].mean()), "best_so_far": best_score,
                        "wall_s": time.perf_counter() - start})
        print(f"  iteration {it}: best {scores[order[0]]:.3f} (best new candidate {scores[1:].max():.3f}), elite mean "
              f"{scores[order].mean():.3f}, best so far {best_score:.3f} (dob-hw alone {base:.3f}), "
              f"{history[-1]['wall_s']:.0f} s", flush=True)
    return best, [{"dob_hw_alone": base}, *history]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/gym_residual")
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--population", type=int, default=12)
    ap.add_argument("--elite", type=int, default=3)
    ap.add_argument("--train-duration", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0, help="seed of the search")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    print("1. cfc and dob-hw through the environment, beside vgt7sim run:")
    evaluation = evaluate([0, 1, 2])
    print("2. a linear residual on dob-hw by CEM:")
    theta, history = cem(a.iterations, a.population, a.elite, [10, 11], a.train_duration, np.random.default_rng(a.seed))
    search_s = time.perf_counter() - clock
    env = gym.make(ID).unwrapped
    tested = []
    for seed in range(5):
        alone, tuned = episode(env, None, seed), episode(env, theta, seed)
        tested.append({"seed": seed, "dob_hw_rms_um": alone["rms_um"], "residual_rms_um": tuned["rms_um"],
                       "dob_hw_max_um": alone["max_um"], "residual_max_um": tuned["max_um"],
                       "residual_terminated": tuned["terminated"]})
    print("\n| seed | dob-hw RMS [um] | dob-hw + CEM residual RMS [um] | dob-hw max [um] | + residual max [um] |")
    print("|---:|---:|---:|---:|---:|")
    for t in tested:
        print(f"| {t['seed']} | {t['dob_hw_rms_um']:.2f} | {t['residual_rms_um']:.2f} | {t['dob_hw_max_um']:.1f} | "
              f"{t['residual_max_um']:.1f} |")
    worst = {k: max(t[k] for t in tested) for k in ("dob_hw_rms_um", "residual_rms_um", "dob_hw_max_um",
                                                   "residual_max_um")}
    worst["best_new_return"] = max(h["best_new"] for h in history[1:])
    worst["dob_hw_return"] = history[0]["dob_hw_alone"]
    print(f"worst of seeds 0-4: dob-hw {worst['dob_hw_rms_um']:.2f} um RMS, with the residual "
          f"{worst['residual_rms_um']:.2f} um; search and evaluation {time.perf_counter() - clock:.0f} s")
    atomic_write_json(out / "summary.json", {
        "environment": ID, "evaluation": evaluation, "cem": {"history": history, "theta": theta.tolist(),
                                                            "units": ["N/um", "N/(mm/s)", "N/(m/s^2)"],
                                                            "search_s": search_s, "population": a.population,
                                                            "iterations": a.iterations},
        "tested": tested, "worst": worst, "wall_s": time.perf_counter() - clock})
    print(f"wrote {out / 'summary.json'}")


if __name__ == "__main__":
    main()
