"""Is the SCM with forces converged in the time step? Its GA makes the run chaotic (a tiny state
difference changes one selection and from then on a different sequence of gains), so a single
seed's max error is not a converged figure. This compares the seed-to-seed spread with the
effect of halving the time step.

    python experiments/scm_seed_spread.py [--seeds 5] [--out results/scm_seeds]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from vgt7sim import RunSpec, run
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.metrics import summarize
from vgt7sim.sim.settings import PlantSettings
from vgt7sim.tasks.cases import case_study


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", default="results/scm_seeds")
    args = ap.parse_args()
    traj = plan(case_study(2).path, Params.nominal())
    base = PlantSettings()
    rows = {}
    for label, settings in (("dt", base), ("dt/2", base.halved())):
        vals = []
        for seed in range(args.seeds):
            s = summarize(run(RunSpec(case=2, controller="scm", forces=True, seed=seed, settings=settings),
                              plan=traj))
            vals.append((s["max_error_mm"], s["rms_error_mm"]))
            print(f"{label} seed {seed}: max {vals[-1][0]:.4f} mm, RMS {vals[-1][1]:.4f} mm", file=sys.stderr,
                  flush=True)
        rows[label] = np.array(vals)
    lines = [f"SCM, Case 2 with forces, {args.seeds} seeds; plant time step {base.timestep * 1e3:g} ms and "
             f"{base.timestep * 500:g} ms.", "",
             "| time step | max abs(e) [mm] mean +- std over seeds | RMS [mm] mean +- std |", "|---|---|---|"]
    for label, v in rows.items():
        lines.append(f"| {label} | {v[:, 0].mean():.4f} +- {v[:, 0].std(ddof=1):.4f} | "
                     f"{v[:, 1].mean():.4f} +- {v[:, 1].std(ddof=1):.4f} |")
    d_max = abs(rows["dt/2"][:, 0].mean() - rows["dt"][:, 0].mean()) / rows["dt"][:, 0].mean()
    d_rms = abs(rows["dt/2"][:, 1].mean() - rows["dt"][:, 1].mean()) / rows["dt"][:, 1].mean()
    lines += ["", f"Change of the seed mean on halving the time step: max {d_max:.2%}, RMS {d_rms:.2%}; "
                  f"seed-to-seed spread (std / mean at dt): max {rows['dt'][:, 0].std(ddof=1) / rows['dt'][:, 0].mean():.1%},"
                  f" RMS {rows['dt'][:, 1].std(ddof=1) / rows['dt'][:, 1].mean():.1%}."]
    out = Path(args.out)
    atomic_write_text(out / "scm_seeds.md", "\n".join(lines) + "\n")
    atomic_write_json(out / "scm_seeds.json", {k: v.tolist() for k, v in rows.items()})
    print("\n".join(lines))


if __name__ == "__main__":
    main()
