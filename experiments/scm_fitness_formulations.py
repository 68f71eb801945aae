"""What does the SCM's fitness need to rank candidate gains as the plant does? Horizon, sampling and step of the
error prediction against the ranking measured on MuJoCo, next to what each costs.

    python experiments/scm_fitness_formulations.py [--out results/scm_fitness_formulations] [--seeds 0,1,2]

From states of Case 2 with forces (CFC up to t = 0.1, 0.3, 0.6 and 1.0 s, for each seed), candidate gains (the
fixed ones, diagonal scalings, random full matrices as the GA draws them, the fixed ones with random couplings)
are scored on the plant: the norm of the tip errors at 1, 2, 4, ... 64 periods with the candidate held
(:func:`vgt7sim.validation.scm_fitness.measure_candidates`). Each formulation of the prediction is then ranked
against that (Spearman), and its compiled fitness timed on a population of 50 (one GA generation):

* ``H`` the horizon [periods]; ``samples`` where the error enters the norm (``log2``: 1, 2, 4, ... H with the
  time each stands for as weight, today's; ``every``: every period); ``step`` the period of the propagation in
  control periods (1: today's exact zero-order hold; 2 or 4: the same map with a longer step, an approximation).

Writes ``formulations.json`` and ``formulations.png`` (rank correlation against cost) and prints the table.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vgt7sim.control import kernels
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.tasks.cases import case_study
from vgt7sim.validation.scm_fitness import MeasuredCandidates, measure_candidates, rank_correlation


@dataclass(frozen=True)
class Formulation:
    """One way of predicting the fitness: horizon [periods], samples (``log2`` or ``every``), propagation step."""

    horizon: int
    samples: str = "log2"
    step: int = 1

    @property
    def label(self) -> str:
        return f"H={self.horizon} {self.samples} step={self.step}"

    def steps_and_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Sample indices in propagation steps and their weights (time each stands for, in control periods)."""
        n = self.horizon // self.step
        if self.samples == "every":
            steps = np.arange(1, n + 1)
        else:
            steps = 1 << np.arange(int(np.log2(n)) + 1)
        weights = np.diff(np.concatenate(([0], steps))).astype(float) * self.step
        return steps.astype(np.int64), weights

    def fitness(self, m: MeasuredCandidates, genes: np.ndarray) -> np.ndarray:
        steps, weights = self.steps_and_weights()
        z7 = np.zeros(7)
        return kernels.predicted_fitness(genes, m.e, m.ed, m.delta, np.ascontiguousarray(m.jac), m.period * self.step, steps,
                                     weights, 0.0, np.zeros((7, 7)), z7, z7)


FORMULATIONS = (Formulation(64), Formulation(32), Formulation(16), Formulation(8), Formulation(64, "every"),
                Formulation(32, "every"), Formulation(64, step=2), Formulation(64, step=4), Formulation(32, step=2))


def cost_per_generation(f: Formulation, m: MeasuredCandidates, rng: np.random.Generator) -> float:
    """Median wall time [s] of the compiled fitness on one GA population (50 candidates drawn in the bounds)."""
    cs = case_study(2)
    genes = np.concatenate((rng.uniform(*cs.kp_bounds, (50, 49)), rng.uniform(*cs.kv_bounds, (50, 49))), axis=1)
    f.fitness(m, genes)
    times = []
    for _ in range(7):
        t0 = time.perf_counter()
        for _ in range(20):
            f.fitness(m, genes)
        times.append((time.perf_counter() - t0) / 20)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/scm_fitness_formulations")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--times", default="0.1,0.3,0.6,1.0", help="times of the states [s]")
    ap.add_argument("--n-random", type=int, default=12, help="random candidates of each random kind per state")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    states = []
    for seed in (int(s) for s in args.seeds.split(",")):
        for t in (float(x) for x in args.times.split(",")):
            start = time.perf_counter()
            states.append(measure_candidates(t_state=t, seed=seed, n_random=args.n_random))
            print(f"state seed {seed}, t = {t:.2f} s: {len(states[-1].kinds)} candidates scored on the plant "
                  f"({time.perf_counter() - start:.1f} s)", flush=True)
    rng = np.random.default_rng(0)
    rows = []
    for f in FORMULATIONS:
        rho = np.array([rank_correlation(f.fitness(m, m.genes), m.actual) for m in states])
        rows.append({"formulation": f.label, "horizon": f.horizon, "samples": f.samples, "step": f.step,
                     "spearman_mean": float(rho.mean()), "spearman_min": float(rho.min()),
                     "spearman": rho.tolist(), "cost_per_generation_s": cost_per_generation(f, states[0], rng)})
    base = rows[0]
    lines = ["| formulation | Spearman (mean) | vs today | Spearman (min) | fitness per generation [us] | vs today |",
             "|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['formulation']} | {r['spearman_mean']:.3f} | {r['spearman_mean'] - base['spearman_mean']:+.3f} "
                     f"| {r['spearman_min']:.3f} | {r['cost_per_generation_s'] * 1e6:.0f} "
                     f"| {r['cost_per_generation_s'] / base['cost_per_generation_s']:.2f}x |")
    table = "\n".join(lines)
    print(table)
    atomic_write_text(out / "formulations.md", table + "\n")
    atomic_write_json(out / "formulations.json", {"states": [{"t_state_s": m.t_state, "candidates": len(m.kinds)}
                                                             for m in states], "rows": rows})
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r in rows:
        ax.scatter(r["cost_per_generation_s"] * 1e6, r["spearman_mean"], s=40)
        ax.annotate(r["formulation"], (r["cost_per_generation_s"] * 1e6, r["spearman_mean"]), fontsize=8,
                    xytext=(4, 3), textcoords="offset points")
    ax.axhline(base["spearman_mean"] - 0.01, color="grey", ls="--", lw=1, label="today's ranking - 0.01")
    ax.set_xlabel("compiled fitness of one generation (50 candidates) [us]")
    ax.set_ylabel(f"Spearman vs the plant (mean of {len(states)} states)")
    ax.set_title("SCM fitness: ranking against cost")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(out / "formulations.png", dpi=120, bbox_inches="tight")
    print(f"wrote {out / 'formulations.png'}")


if __name__ == "__main__":
    main()
