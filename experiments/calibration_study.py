"""The geometric Monte Carlo three ways, and how many poses a calibration needs.

Robots as built (:func:`vgt7sim.calibration.random_robot`: b, d of each module and h1 off by 1 mm, the legs'
encoder offsets 0.5 mm, the twist's 1 mrad, standard deviations), each calibrated from a tracker at an unknown pose
(50 D-optimal poses at 10 um; 100 at 50 um), then run on Case 2 with forces by ``dob`` and ``cfc`` with

* the **nominal** model (what the controller had before),
* the **calibrated** model (``vgt7sim calibrate``'s result),
* the plant's **true** parameters (the reference: what a perfect calibration gives),

and on the drilling task by ``dob`` (the first ``--drilling`` robots). Then the **poses curve**: for each robot,
the calibrated model's tip error along Case 2's joint path (kinematic: ``|P_true(q + o_model - o_true) -
P_model(q)|``, max over the path) against the number of poses, D-optimal and random, at 10 and 50 um.

Each robot's results are written atomically to ``OUT/robots/ROBOT.json`` as it finishes; running again skips what is
done. Ideal hardware throughout (the encoders' offsets aside), so the figures are the geometry's alone.

    python experiments/calibration_study.py [--robots 30] [--drilling 10] [--workers 2] [--out results/calibration_study]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from vgt7sim import Params, RunSpec
from vgt7sim.calibration import calibrate, candidate_poses, identify, measure_poses, model_tip_error, random_robot
from vgt7sim.calibration.poses import select_poses
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.sim.metrics import summarize
from vgt7sim.sim.run import plan_run, run
from vgt7sim.sim.tracker import Tracker

LABELS = {"nominal": "nominal", "calibrated": "calibrated\n50 poses\n10 um",
          "calibrated_100": "calibrated\n100 poses\n10 um", "calibrated_50um": "calibrated\n100 poses\n50 um",
          "calibrated_50um_300": "calibrated\n300 poses\n50 um",
          "calibrated_50um_100x10": "calibrated\n100 poses\n50 um x10",
          "calibrated_task_50": "I-optimal\nCase 2\n50 poses\n10 um",
          "calibrated_task_100": "I-optimal\nCase 2\n100 poses\n10 um",
          "calibrated_task_50um_300": "I-optimal\nCase 2\n300 poses\n50 um", "true": "true\nparameters"}
POSE_COUNTS = (15, 20, 25, 35, 50, 75, 100, 150, 200, 300)
#: More calibrations of each robot, each run by dob on Case 2 with forces: name -> (poses, tracker noise [um]).
#: (poses, tracker noise [um], samples averaged per pose)
VARIANTS = {"calibrated_100": (100, 10.0, 1, "d-optimal"), "calibrated_50um_300": (300, 50.0, 1, "d-optimal"),
            "calibrated_50um_100x10": (100, 50.0, 10, "d-optimal"), "calibrated_task_50": (50, 10.0, 1, "i-optimal"),
            "calibrated_task_100": (100, 10.0, 1, "i-optimal"), "calibrated_task_50um_300": (300, 50.0, 1, "i-optimal")}
NOISES_UM = (10.0, 50.0)
CANDIDATES = 2000


def _tracker(seed: int, noise_um: float) -> Tracker:
    return Tracker.placed_at_random(np.random.default_rng([seed, 7]), noise=noise_um * 1e-6)


def _case2_joints() -> np.ndarray:
    return plan_run(RunSpec(case=2)).q


def _runs(plant, hw, models: dict[str, Params], drilling: bool) -> dict:
    out: dict = {}
    for name, model in models.items():
        spec = RunSpec(case=2, controller="dob", forces=True, plant_params=plant, model_params=model, hardware=hw)
        plan = plan_run(spec)
        for ctl in ("dob", "cfc") if name != "calibrated_50um" else ("dob",):
            s = summarize(run(RunSpec(case=2, controller=ctl, forces=True, plant_params=plant, model_params=model,
                                      hardware=hw), plan=plan))
            out[f"case2_{ctl}_{name}_max_um"] = s["max_error_mm"] * 1e3
            out[f"case2_{ctl}_{name}_rms_um"] = s["rms_error_mm"] * 1e3
        if drilling and name in ("nominal", "calibrated", "true"):
            s = summarize(run(RunSpec(task="drilling", controller="dob", forces=True, plant_params=plant,
                                      model_params=model, hardware=hw)))
            m = s["task_metrics"]
            out[f"drilling_dob_{name}_lateral_um"] = m["lateral_um"]
            out[f"drilling_dob_{name}_axis_mrad"] = m["axis_error_mrad"]
            out[f"drilling_dob_{name}_max_um"] = s["max_error_mm"] * 1e3
    return out


def _poses_curve(seed: int, plant, hw, joints: np.ndarray) -> dict:
    """Kinematic tip error along Case 2 of the model calibrated from the first N poses, D-optimal (greedy, so the
    first N of 300 are its choice of N) and random, among the 2000 candidates ``calibrate`` chooses from; the
    tracker's noise is added to one noise-free measurement of the poses (white noise: the same as measuring with it)."""
    nominal = Params.nominal()
    cand = candidate_poses(nominal, CANDIDATES, np.random.default_rng([seed, 11]))
    top = max(POSE_COUNTS)
    order = {"d-optimal": select_poses(cand, top, nominal, selection="d-optimal"), "random": np.arange(top)}
    union = np.unique(np.concatenate(list(order.values())))
    where = {int(c): i for i, c in enumerate(union)}
    exact = Tracker.placed_at_random(np.random.default_rng([seed, 7]), noise=0.0)
    m = measure_poses(cand[union], plant, hw, exact, np.random.default_rng([seed, 12]))
    off = hw.encoder_offset
    noise_rng = np.random.default_rng([seed, 13])
    curve: dict = {}
    for noise_um in NOISES_UM:
        noisy = m.tracker + noise_rng.normal(0.0, noise_um * 1e-6, m.tracker.shape)
        for sel, idx in order.items():
            for n in POSE_COUNTS:
                k = [where[int(c)] for c in idx[:n]]
                try:
                    ident = identify(m.readings[k], noisy[k], nominal, noise=noise_um * 1e-6)
                    err = float(model_tip_error(ident.params, plant, off, joints).max() * 1e6)
                except Exception as exc:  # noqa: BLE001 - a refused fit is a point of the curve too
                    err = math.nan
                    curve.setdefault("refused", []).append(f"{sel} {n} {noise_um:g} um: {exc}"[:200])
                curve[f"{sel}_{n}_{noise_um:g}um"] = err
    return curve


def one_robot(seed: int, drilling: bool) -> dict:
    start = time.perf_counter()
    plant, hw, levels = random_robot(np.random.default_rng(seed))
    joints = _case2_joints()
    off = hw.encoder_offset
    cal = calibrate(plant, hw, _tracker(seed, 10.0), poses=50, seed=seed)
    cal50 = calibrate(plant, hw, _tracker(seed, 50.0), poses=100, seed=seed)
    true_model = plant.replace(encoder_offset=off)
    models = {"nominal": Params.nominal(), "calibrated": cal.params, "calibrated_50um": cal50.params,
              "true": true_model}
    row: dict = {"robot": seed, "levels": levels, "calibration_s": cal.seconds["total"],
                 "calibration_50um_s": cal50.seconds["total"], "condition_number": cal.identification.identifiability
                 .condition_number, "validation_rms_um": float(np.sqrt(np.mean(cal.validation_residual**2)) * 1e6),
                 "parameters": cal.table()}
    for name, model in models.items():
        row[f"kinematic_{name}_max_um"] = float(model_tip_error(model, plant, off, joints).max() * 1e6)
    row.update(_runs(plant, hw, models, drilling))
    row.update(more(seed, {}))
    row["wall_s"] = time.perf_counter() - start
    return row


def more(seed: int, row: dict) -> dict:
    """The :data:`VARIANTS` and the poses curve, for a robot whose record lacks them."""
    plant, hw, _ = random_robot(np.random.default_rng(seed))
    off = hw.encoder_offset
    joints = _case2_joints()
    out: dict = {}
    for name, (poses, noise_um, samples, selection) in VARIANTS.items():
        if f"case2_dob_{name}_max_um" in row:
            continue
        cal = calibrate(plant, hw, _tracker(seed, noise_um), poses=poses, seed=seed, samples=samples,
                        selection=selection, task_joints=joints[::10] if selection == "i-optimal" else None)
        out[f"kinematic_{name}_max_um"] = float(model_tip_error(cal.params, plant, off, joints).max() * 1e6)
        s = summarize(run(RunSpec(case=2, controller="dob", forces=True, plant_params=plant, model_params=cal.params,
                                  hardware=hw)))
        out[f"case2_dob_{name}_max_um"] = s["max_error_mm"] * 1e3
        out[f"{name}_s"] = cal.seconds["total"]
    if row.get("curve", {}).get("candidates") != CANDIDATES:
        out["curve"] = {**_poses_curve(seed, plant, hw, joints), "candidates": CANDIDATES}
    return out


def _median_p95(values) -> tuple[float, float]:
    v = np.array([x for x in values if x is not None and math.isfinite(x)])
    return (float(np.median(v)), float(np.percentile(v, 95))) if len(v) else (math.nan, math.nan)


def summarise(rows: list[dict], out: Path) -> dict:
    keys = sorted({k for r in rows for k in r if k.endswith(("_um", "_mrad")) and k != "validation_rms_um"})
    table = {k: dict(zip(("median", "p95"), _median_p95([r.get(k) for r in rows]), strict=True),
                     n=sum(1 for r in rows if r.get(k) is not None)) for k in keys}
    curve = {}
    for noise_um in NOISES_UM:
        for sel in ("d-optimal", "random"):
            curve[f"{sel}_{noise_um:g}um"] = {n: _median_p95([r["curve"].get(f"{sel}_{n}_{noise_um:g}um")
                                                              for r in rows]) for n in POSE_COUNTS}
    times = [r["calibration_s"] for r in rows]
    summary = {"robots": len(rows), "metrics": table, "poses_curve": curve,
               "calibration_s": {"median": float(np.median(times)), "max": float(np.max(times))},
               "calibration_50um_s": float(np.median([r["calibration_50um_s"] for r in rows])),
               "condition_number_median": float(np.median([r["condition_number"] for r in rows]))}
    atomic_write_json(out / "summary.json", summary)
    lines = [f"# Calibration study: {len(rows)} robots as built (b, d, h1 1 mm; leg offsets 0.5 mm; twist 1 mrad)",
             "", "| metric | median | 95th percentile | robots |", "|---|---:|---:|---:|"]
    lines += [f"| {k} | {v['median']:.4g} | {v['p95']:.4g} | {v['n']} |" for k, v in table.items()]
    lines += ["", "## Kinematic tip error along Case 2 [um], median (95th percentile), by poses", "",
              "| poses | " + " | ".join(curve) + " |", "|---:|" + "---:|" * len(curve)]
    for n in POSE_COUNTS:
        lines.append(f"| {n} | " + " | ".join(f"{c[n][0]:.1f} ({c[n][1]:.1f})" for c in curve.values()) + " |")
    lines += ["", f"calibration time (50 poses, 2000 candidates, identification included): median "
                  f"{summary['calibration_s']['median']:.2f} s, max {summary['calibration_s']['max']:.2f} s"]
    atomic_write_text(out / "summary.md", "\n".join(lines) + "\n")
    _figures(rows, curve, out)
    return summary


def _figures(rows: list[dict], curve: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(16, 5.5), gridspec_kw={"width_ratios": [3, 1]})
    for i, ctl in enumerate(("dob", "cfc")):
        names = (["nominal", "calibrated", "calibrated_100", "calibrated_task_50", "calibrated_task_100",
                  "calibrated_50um", "calibrated_50um_300", "calibrated_task_50um_300", "calibrated_50um_100x10", "true"]
                 if ctl == "dob" else ["nominal", "calibrated", "true"])
        data = [[r[f"case2_{ctl}_{n}_max_um"] for r in rows if f"case2_{ctl}_{n}_max_um" in r] for n in names]
        ax[i].boxplot(data, showfliers=True)
        ax[i].set_xticks(range(1, len(names) + 1), [LABELS.get(n, n) for n in names])
        ax[i].set_yscale("log")
        ax[i].set_ylabel("Case 2 with forces: max |e| [um]")
        ax[i].set_title(f"{ctl}: {len(rows)} robots as built, ideal hardware")
        ax[i].grid(True, which="both", alpha=0.3)
        if ctl == "dob":
            for level, style, text in ((20, ":", "target, median (10 um)"), (40, "--", "target, 95th percentile"),
                                       (60, "-.", "target, median (50 um)")):
                ax[i].axhline(level, color="tab:red", lw=0.9, ls=style, label=text)
            ax[i].legend(loc="upper right", fontsize=8)
    fig.suptitle("Tip error before and after calibration (nominal / calibrated / the plant's own parameters)")
    fig.tight_layout()
    fig.savefig(out / "before_after.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for key, c in curve.items():
        ns = list(c)
        ax.plot(ns, [c[n][0] for n in ns], "o-" if key.startswith("d-opt") else "s--", label=f"{key} (median)")
    ax.axhline(20, color="gray", lw=0.8, ls=":")
    ax.set_xlabel("poses in the fit")
    ax.set_ylabel("max tip error along Case 2, kinematic [um]")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title(f"Residual error against poses and tracker noise ({len(rows)} robots)")
    fig.tight_layout()
    fig.savefig(out / "poses_curve.png", dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, default=30)
    ap.add_argument("--drilling", type=int, default=10, help="run the drilling task on the first N robots")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/calibration_study")
    args = ap.parse_args(argv)
    out = Path(args.out)
    (out / "robots").mkdir(parents=True, exist_ok=True)
    todo = [s for s in range(args.robots) if not (out / "robots" / f"robot{s:03d}.json").exists()]
    print(f"{args.robots - len(todo)} robots done, {len(todo)} to run", file=sys.stderr)
    with ProcessPoolExecutor(args.workers) as pool:
        futures = {pool.submit(one_robot, s, s < args.drilling): s for s in todo}
        for i, f in enumerate(as_completed(futures), 1):
            row = f.result()
            atomic_write_json(out / "robots" / f"robot{row['robot']:03d}.json", row)
            print(f"[{i}/{len(todo)}] robot {row['robot']}: dob nominal {row['case2_dob_nominal_max_um']:.0f} um, "
                  f"calibrated {row['case2_dob_calibrated_max_um']:.1f} um, true {row['case2_dob_true_max_um']:.1f} "
                  f"um ({row['wall_s']:.0f} s)", file=sys.stderr, flush=True)
        done = {s: json.loads((out / "robots" / f"robot{s:03d}.json").read_text()) for s in range(args.robots)}
        futures = {pool.submit(more, s, r): s for s, r in done.items()}
        for i, f in enumerate(as_completed(futures), 1):  # records of an earlier version get what they lack
            s = futures[f]
            extra = f.result()
            if extra:
                atomic_write_json(out / "robots" / f"robot{s:03d}.json", {**done[s], **extra})
                print(f"[{i}/{len(done)}] robot {s}: completed", file=sys.stderr, flush=True)
    rows = [json.loads((out / "robots" / f"robot{s:03d}.json").read_text()) for s in range(args.robots)]
    summarise(rows, out)
    print((out / "summary.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
