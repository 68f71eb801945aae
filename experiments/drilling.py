"""Drilling through a bone plate: what each controller does at breakthrough, over seeds, with a nominal plant
and with the platforms' mass off by 20 %.

    python experiments/drilling.py [--task drilling|FILE.toml] [--controllers cfc,scm,scm-smooth,dob]
                                   [--seeds 0,1,2,3,4] [--mass-error 20] [--workers 2] [--out results/drilling]

Each run follows the task (:mod:`vgt7sim.tasks.drilling`: approach, feed through cortical / cancellous /
cortical bone, dwell, retract, the tool axis held) under one controller and one seed of the disturbance and the
GA, on the nominal plant and on a plant whose two platforms weigh ``--mass-error`` % more than the controller's
model says. The table gives the mean and spread over the seeds of:

* the lag the thrust holds at breakthrough [um]; the plunge [um]: how much further than its plan the tip moves in
  the 0.3 s after breakthrough, as the thrust drops and the lag is released, and the fastest it moves then
  [mm/s]; the overshoot past the plan (the tip ahead of where the plan puts it) and past the planned depth [um];
* the largest lateral deviation from the axis [um] and axis error [mrad] while in the bone;
* the depth error at the stop [um] and the largest leg force [N].

Every finished run is added to ``rows.json`` at once (atomically), and a second call with the same ``--out``
skips the runs it holds: an interrupted study loses nothing. Writes ``drilling.md`` and ``drilling.png``.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vgt7sim import RunSpec, run
from vgt7sim.files import atomic_write_bytes, atomic_write_json, atomic_write_text
from vgt7sim.kernels import warm_up
from vgt7sim.output.figures import COLORS
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.metrics import summarize
from vgt7sim.studies.factors import perturb
from vgt7sim.tasks.registry import load_task

METRICS = (("lag_at_breakthrough_um", "lag at breakthrough [um]", 1), ("plunge_um", "plunge [um]", 1),
           ("plunge_speed_mm_s", "plunge speed [mm/s]", 2), ("overshoot_past_plan_um", "overshoot past plan [um]", 2),
           ("overshoot_past_depth_um", "overshoot past depth [um]", 2), ("lateral_um", "max lateral [um]", 1),
           ("axis_error_mrad", "max axis error [mrad]", 3), ("depth_error_at_stop_um", "depth error at stop [um]", 2),
           ("max_leg_force_N", "max leg force [N]", 0))
_PLAN: dict = {}


def one_run(job: dict) -> dict:
    """One run: ``{task, controller, seed, mass_error}`` -> the job with its drilling metrics."""
    key = job["task"]
    if key not in _PLAN:
        _PLAN[key] = plan(load_task(key).path, Params.nominal())
    plant = perturb(Params.nominal(), {"platform_mass": job["mass_error"]})
    r = run(RunSpec(task=job["task"], controller=job["controller"], forces=True, seed=job["seed"],
                    plant_params=plant), plan=_PLAN[key])
    s = summarize(r)
    return {**job, **{k: s["task_metrics"][k] for k, _, _ in METRICS}, "rms_error_mm": s["rms_error_mm"],
            "wall_s": float(r.timing["wall_s"])}


def _key(job: dict) -> tuple:
    return (job["task"], job["controller"], job["seed"], job["mass_error"])


def _stat(rows: list[dict], key: str, digits: int) -> str:
    v = np.array([r[key] for r in rows if r[key] is not None], dtype=float)
    if v.size == 0:
        return "-"
    return f"{v.mean():.{digits}f} ± {v.std(ddof=1):.{digits}f}" if v.size > 1 else f"{v.mean():.{digits}f}"


def table(rows: list[dict], controllers: list[str], errors: list[float]) -> str:
    head = "| controller | plant | " + " | ".join(label for _, label, _ in METRICS) + " |"
    lines = [head, "|---|---|" + "---:|" * len(METRICS)]
    for err in errors:
        for c in controllers:
            sel = [r for r in rows if r["controller"] == c and r["mass_error"] == err]
            plant = "nominal" if err == 0 else f"platforms {err:+g} %"
            lines.append(f"| {c} | {plant} | " + " | ".join(_stat(sel, k, d) for k, _, d in METRICS) + " |")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], controllers: list[str], errors: list[float], out: Path) -> Path:
    keys = (("plunge_um", "plunge after breakthrough [um]"), ("plunge_speed_mm_s", "plunge speed [mm/s]"),
            ("lateral_um", "max lateral deviation [um]"), ("axis_error_mrad", "max axis error [mrad]"))
    fig, axes = plt.subplots(1, len(keys), figsize=(13, 3.8), layout="constrained")
    width = 0.8 / len(errors)
    for ax, (key, label) in zip(axes, keys, strict=True):
        for j, err in enumerate(errors):
            means, spread = [], []
            for c in controllers:
                v = np.array([r[key] for r in rows if r["controller"] == c and r["mass_error"] == err], dtype=float)
                means.append(v.mean() if v.size else np.nan)
                spread.append(v.std(ddof=1) if v.size > 1 else 0.0)
            x = np.arange(len(controllers)) + (j - (len(errors) - 1) / 2) * width
            ax.bar(x, means, width, yerr=spread, capsize=3, alpha=1.0 if err == 0 else 0.55,
                   color=[COLORS.get(c, "#7f7f7f") for c in controllers],
                   label="nominal plant" if err == 0 else f"platforms {err:+g} %", edgecolor="k", lw=0.5)
        if key == "plunge_um":
            ax.axhline(50.0, color="k", ls=":", lw=1.0, label="50 um")
        ax.set_xticks(np.arange(len(controllers)), [c.upper() for c in controllers], fontsize=8)
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=7)
    fig.suptitle("Drilling through the plate: mean and spread over the seeds (solid: nominal plant; pale: mass error)")
    path = out / "drilling.png"
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="drilling")
    ap.add_argument("--controllers", default="cfc,scm,scm-smooth,dob")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--mass-error", type=float, default=20.0, help="platform mass error of the plant [%%]")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/drilling")
    args = ap.parse_args()
    load_task(args.task)  # a bad task fails before anything runs
    controllers = [c.strip() for c in args.controllers.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    errors = [0.0, float(args.mass_error)] if args.mass_error else [0.0]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows_file = out / "rows.json"
    rows = json.loads(rows_file.read_text()) if rows_file.exists() else []
    done = {_key(r) for r in rows}
    jobs = [{"task": args.task, "controller": c, "seed": s, "mass_error": e} for e in errors for c in controllers
            for s in seeds]
    todo = [j for j in jobs if _key(j) not in done]
    print(f"{len(jobs)} runs, {len(jobs) - len(todo)} already in {rows_file}", flush=True)
    warm_up(notify=print)
    with ProcessPoolExecutor(args.workers) as pool:
        pending = {pool.submit(one_run, j) for j in todo}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                r = f.result()
                rows.append(r)
                atomic_write_json(rows_file, rows)
                print(f"{r['controller']} seed {r['seed']} plant {r['mass_error']:+g} %: lag "
                      f"{r['lag_at_breakthrough_um']:.1f} um, plunge {r['plunge_um']:.1f} um at up to "
                      f"{r['plunge_speed_mm_s']:.1f} mm/s, overshoot {r['overshoot_past_plan_um']:.2f} um, lateral "
                      f"{r['lateral_um']:.1f} um, run {r['wall_s']:.1f} s ({len(rows)}/{len(jobs)})", flush=True)
    rows = [r for r in rows if _key(r) in {_key(j) for j in jobs}]
    text = (f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores. Task {args.task}, seeds "
            f"{args.seeds}; mean ± standard deviation over the seeds.\n\n" + table(rows, controllers, errors))
    print(text)
    atomic_write_text(out / "drilling.md", text)
    print(f"wrote {figure(rows, controllers, errors, out)}")


if __name__ == "__main__":
    main()
