"""SCM with bounded forces: largest leg force against RMS tracking error, Case 2 with forces.

Two knobs of :class:`vgt7sim.control.scm.SwitchingControl`: ``force_weight`` W [m/N] puts the change of
actuator force into the GA's fitness, ``blend`` moves the applied gains only part of the way to the GA's
choice each period. Each point is one full Case 2 run with forces (seed 0 unless --seeds), written as it
completes (resumable); the table and the curve go to ``--out``.

    python experiments/scm_smooth_tradeoff.py                  # about 15 min on 2 cores
    python experiments/scm_smooth_tradeoff.py --duration 1     # a quick look
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from vgt7sim import RunSpec, run
from vgt7sim.errors import Vgt7Error
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.params import Params
from vgt7sim.planning.paths import TimeWindow
from vgt7sim.planning.planner import plan
from vgt7sim.sim.metrics import summarize
from vgt7sim.tasks.cases import case_study

#: (label, controller, options)
POINTS = [
    ("CFC", "cfc", {}),
    ("SCM (paper)", "scm", {}),
    ("blend 0.5", "scm", {"blend": 0.5}),
    ("blend 0.3", "scm", {"blend": 0.3}),
    ("blend 0.1", "scm", {"blend": 0.1}),        # scm-smooth
    ("blend 0.05", "scm", {"blend": 0.05}),
    ("W 1e-5", "scm", {"force_weight": 1e-5}),
    ("W 1e-4", "scm", {"force_weight": 1e-4}),
    ("W 1e-5, blend 0.3", "scm", {"force_weight": 1e-5, "blend": 0.3}),
]


#: label placement [points] where labels would overlap
OFFSETS = {"W 1e-5, blend 0.3": (-92, -3), "blend 0.05": (6, -3), "blend 0.1": (6, 1), "CFC": (-22, 6)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/scm_smooth", help="output directory (resumes)")
    ap.add_argument("--duration", type=float, default=None, help="simulate only the first T seconds")
    ap.add_argument("--seeds", type=int, default=1, help="seeds 0..N-1 (default 1)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    path = case_study(2).path
    traj = plan(path if args.duration is None else TimeWindow(path, args.duration), Params.nominal())
    rows = []
    for seed in range(args.seeds):
        for label, ctl, opts in POINTS:
            key = f"{label.replace(' ', '_').replace(',', '').replace('(', '').replace(')', '')}_seed{seed}"
            path = out / "points" / f"{key}.json"
            if path.exists():
                rows.append(json.loads(path.read_text()))
                continue
            spec = RunSpec(case=2, controller=ctl, forces=True, seed=seed, duration=args.duration,
                           controller_options=opts)
            row = {"label": label, "controller": ctl, "options": opts, "seed": seed}
            try:
                s = summarize(run(spec, plan=traj))
            except Vgt7Error as exc:  # a diverging setting is a result too: recorded, and the study goes on
                row.update(status="failed", failure=f"{type(exc).__name__}: {exc}")
                atomic_write_json(path, row)
                rows.append(row)
                print(f"{label:22s} seed {seed}: FAILED {row['failure']}", file=sys.stderr, flush=True)
                continue
            row.update(status="ok", **{k: s[k] for k in ("max_error_mm", "rms_error_mm", "max_leg_force_N",
                                                         "rms_leg_force_N", "scm_active_steps")})
            atomic_write_json(path, row)
            rows.append(row)
            print(f"{label:22s} seed {seed}: max |e| {row['max_error_mm']:.3f} mm, RMS {row['rms_error_mm']:.3f} mm, "
                  f"max leg force {row['max_leg_force_N']:.1f} N", file=sys.stderr, flush=True)
    cfc = {r["seed"]: r for r in rows if r["controller"] == "cfc"}
    scm = {r["seed"]: r for r in rows if r["label"] == "SCM (paper)"}
    lines = ["| setting | seed | max abs(e) [mm] | RMS [mm] | RMS / paper SCM | max leg force [N] | / CFC |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        if r.get("status") == "failed":
            lines.append(f"| {r['label']} | {r['seed']} | diverged: {r['failure'][:90]} | | | | |")
            continue
        lines.append(f"| {r['label']} | {r['seed']} | {r['max_error_mm']:.3f} | {r['rms_error_mm']:.3f} | "
                     f"{r['rms_error_mm'] / scm[r['seed']]['rms_error_mm']:.2f} | {r['max_leg_force_N']:.1f} | "
                     f"{r['max_leg_force_N'] / cfc[r['seed']]['max_leg_force_N']:.2f} |")
    table = "\n".join(lines) + "\n"
    atomic_write_text(out / "tradeoff.md", table)
    atomic_write_json(out / "tradeoff.json", rows)
    print(table)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    ok = [r for r in rows if r.get("status") != "failed" and r["seed"] == 0]
    curve = [r for r in ok if r["label"] == "SCM (paper)" or r["label"].startswith("blend")]
    ax.plot([r["rms_error_mm"] for r in curve], [r["max_leg_force_N"] for r in curve], "-", color="#9467bd",
            lw=1, alpha=0.6, label="gain blending 1 (paper) to 0.05")
    for r in ok:
        colour = {"cfc": "#1f77b4"}.get(r["controller"], "#d62728" if r["label"] == "SCM (paper)" else "#9467bd")
        ax.plot(r["rms_error_mm"], r["max_leg_force_N"], "o", color=colour)
        ax.annotate(r["label"], (r["rms_error_mm"], r["max_leg_force_N"]), fontsize=7,
                    xytext=OFFSETS.get(r["label"], (5, 3)), textcoords="offset points")
    c0 = cfc[0]
    ax.axhline(2 * c0["max_leg_force_N"], ls=":", color="grey", label="2x CFC's largest leg force")
    ax.axvline(1.2 * scm[0]["rms_error_mm"], ls="--", color="grey", label="RMS of the paper's SCM + 20 %")
    ax.set_xlabel("RMS tracking error [mm]")
    ax.set_ylabel("largest leg force [N]")
    ax.set_title("Case 2 with forces: SCM's force against its error (gain blending, force weight)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(out / "tradeoff.png", dpi=120, bbox_inches="tight")
    return 0


if __name__ == "__main__":
    sys.exit(main())
