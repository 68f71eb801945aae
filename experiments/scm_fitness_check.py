"""Does the SCM fitness separate good gains from bad? Predicted vs measured (MuJoCo) error of
candidate gain pairs at a real state, as a figure and a table.

    python experiments/scm_fitness_check.py [--out results/scm_fitness] [--t 0.3]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vgt7sim.files import atomic_write_json
from vgt7sim.validation.scm_fitness import validate_fitness


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="results/scm_fitness")
    ap.add_argument("--t", type=float, default=0.3, help="time of the state in Case 2 with forces [s]")
    args = ap.parse_args()
    v = validate_fitness(t_state=args.t)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    big = np.nanmax(v.actual[np.isfinite(v.actual)]) * 3
    actual = np.where(np.isfinite(v.actual), v.actual, big)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, pred, name, rho in ((axes[0], v.predicted, f"{v.horizon}-period prediction (used)", v.spearman),
                                (axes[1], v.one_step, "one-period prediction", v.spearman_one_step)):
        for kind in sorted(set(v.kinds)):
            m = np.array([k == kind for k in v.kinds])
            ax.scatter(actual[m] * 1e3, np.minimum(pred[m], 1e3) * 1e3, label=kind, s=30)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("measured on MuJoCo [mm]  (diverged: plotted at the right edge)")
        ax.set_ylabel("predicted [mm]")
        ax.set_title(f"{name}: Spearman {rho:.2f}")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"SCM fitness vs the plant: Case 2 with forces, state at t = {v.t_state:.3f} s")
    fig.savefig(out / "fitness_vs_plant.png", dpi=120, bbox_inches="tight")
    atomic_write_json(out / "fitness_vs_plant.json", {
        "t_state_s": v.t_state, "horizon_periods": v.horizon, "spearman": v.spearman,
        "spearman_one_step": v.spearman_one_step, "kinds": list(v.kinds), "predicted_m": v.predicted,
        "actual_m": np.where(np.isfinite(v.actual), v.actual, None).tolist(), "one_step_m": v.one_step})
    spread = lambda x: x[np.isfinite(x)].max() / x[np.isfinite(x)].min()  # noqa: E731
    print(f"Spearman rank correlation, prediction vs plant: {v.spearman:.3f} (one-period prediction: "
          f"{v.spearman_one_step:.3f}); spread max/min of finite values: measured {spread(v.actual):.1f}, "
          f"predicted {spread(v.predicted):.1f}, one-period {spread(v.one_step):.4f}; "
          f"{int((~np.isfinite(v.actual)).sum())} of {len(v.actual)} candidates diverge on the plant")
    print(f"wrote {out / 'fitness_vs_plant.png'}")


if __name__ == "__main__":
    main()
