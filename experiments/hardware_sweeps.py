"""The error of each controller against encoder resolution and against computation delay: two hardware mismatch
sweeps (``vgt7sim mismatch --factor encoder_resolution|computation_delay --perturb both --hardware industrial``)
on Case 2 with its forces, from the industrial profile (the velocity differenced from the encoders, a 300 Hz
lag, +-200 N; only the swept feature changes), and one figure of both.

``perturb = "both"``: the robot gets the swept hardware and the controller is told it (``dob-hw`` designs for it;
CFC and ``dob`` have nothing to design). A divergence is drawn as a cross at the top of the plot.

Writes the two studies' directories (``results.csv``, ``results.md``, ``plot.png``, one file per trial; a study
interrupted resumes) under ``results/hardware_sweeps/`` and ``results/hardware_sweeps/hardware_sweeps.png``. About
2 minutes on 2 cores::

    python experiments/hardware_sweeps.py [--workers 2] [--duration 4]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from vgt7sim.output.figures import COLORS
from vgt7sim.studies.runner import run_study
from vgt7sim.studies.spec import Study

OUT = Path("results/hardware_sweeps")
CONTROLLERS = ("cfc", "dob", "dob-hw")
SWEEPS = {
    "encoder_resolution": (0.0, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0),
    "computation_delay": (0.0, 1.0, 2.0, 3.0, 4.0),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--hardware", default="industrial", help="the profile the sweeps start from")
    args = ap.parse_args()
    results = {}
    for name, levels in SWEEPS.items():
        study = Study(kind="sweep", case=2, controllers=CONTROLLERS, forces=True, perturb="both", seed=0,
                      duration=args.duration, factor=name, levels=levels, name=f"{name}_sweep", hardware=args.hardware)
        results[name] = run_study(study, OUT / name, workers=args.workers, progress=print)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    for ax, (name, res) in zip(axes, results.items(), strict=True):
        top = 0.0
        for c in CONTROLLERS:
            rows = sorted((r for r in res.rows if r["controller"] == c), key=lambda r: r[f"level_{name}"])
            ok = [r for r in rows if r["status"] == "ok"]
            x = [r[f"level_{name}"] for r in ok]
            ax.plot(x, [r["max_error_mm"] * 1e3 for r in ok], "o-", color=COLORS.get(c), label=f"{c} max")
            ax.plot(x, [r["rms_error_mm"] * 1e3 for r in ok], "s--", color=COLORS.get(c), alpha=0.6, label=f"{c} RMS")
            top = max([top] + [r["max_error_mm"] * 1e3 for r in ok])
            failed = [r[f"level_{name}"] for r in rows if r["status"] != "ok"]
            if failed:
                ax.plot(failed, [None] * len(failed))  # keeps the colour cycle honest
                ax.scatter(failed, [1.0] * len(failed), marker="x", s=80, color=COLORS.get(c),
                           transform=ax.get_xaxis_transform(), clip_on=False, label=f"{c} diverged")
        ax.set_yscale("log")
        unit = "um" if name == "encoder_resolution" else "control periods"
        ax.set_xlabel(f"{name.replace('_', ' ')} [{unit}]")
        levels = SWEEPS[name]
        if name == "encoder_resolution":
            ax.set_xscale("symlog", linthresh=0.03)
        ax.set_xlim(0, max(levels) * (1.3 if name == "encoder_resolution" else 1.05))
        ax.set_ylabel("tip error [um]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, ncol=2)
        ax.set_title(f"Case 2 with forces: error against {name.replace('_', ' ')}")
    fig.suptitle(f"Hardware sweeps from the {args.hardware} profile (the swept feature changed; the controller told "
                 "it; x at the top: diverged)")
    fig.tight_layout()
    path = OUT / "hardware_sweeps.png"
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
