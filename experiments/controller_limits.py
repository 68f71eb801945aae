"""Controllers within their force limits: dob-kf (its Kalman filter designed from the task's declared forces) beside
dob-hw on Case 2 with forces, seeds 0-4, under every profile issue 44 names: the worst max and RMS error, how often
the command sat at its limit, the legs' force spent beyond the plan's, the largest leg force, the margins
``vgt7sim analyze`` certifies (and the rule they hold under) and the run's minimum-variance bound.

``-task`` is the controller with ``saturation="task"`` (a saturated command solved by the 7-bound QP that keeps the
tip's acceleration). ``budget-drive`` runs the force-optimal plan (``--redundancy forces``): the eq 12 plan is
beyond that hardware (``vgt7sim analyze --feasibility --case 2 --forces --hardware budget-drive``). ``ideal`` adds
CFC and dob, the references of the largest leg force and the RMS error::

    python experiments/controller_limits.py [--out results/controller_limits] [--seeds 5] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import platform
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from vgt7sim import RunSpec
from vgt7sim.analysis.bound import bound
from vgt7sim.analysis.stability import analyze
from vgt7sim.files import atomic_write_text, check_writable_dir
from vgt7sim.sim.metrics import summarize
from vgt7sim.sim.run import run

#: (hardware, redundancy, controllers): a controller's label is its name, or a variant's in :data:`VARIANTS`
ROWS = (("ideal", "joint-limits", ("cfc", "dob", "dob-hw", "dob-kf")),
        ("industrial", "joint-limits", ("dob-hw", "dob-kf")),
        ("budget", "joint-limits", ("dob-hw", "dob-hw-task", "dob-kf", "dob-kf-task")),
        ("budget-drive", "forces", ("dob-hw", "dob-hw-task", "dob-kf", "dob-kf-task")))
#: label -> (controller, options): the saturated command solved by the 7-bound QP that keeps the tip's acceleration
VARIANTS = {"dob-hw-task": ("dob-hw", {"saturation": "task"}), "dob-kf-task": ("dob-kf", {"saturation": "task"})}


def _spec(hw: str, redundancy: str, label: str, seed: int = 0) -> RunSpec:
    ctl, opts = VARIANTS.get(label, (label, {}))
    return RunSpec(case=2, forces=True, controller=ctl, hardware=hw, seed=seed, redundancy=redundancy,
                   controller_options=opts)


def one(args: tuple[str, str, str, int]) -> dict:
    hw, red, ctl, seed = args
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the feasibility warnings: this table's own columns say it
        s = summarize(run(_spec(hw, red, ctl, seed)))
    return {"hardware": hw, "controller": ctl, "seed": seed, "max_um": s["max_error_mm"] * 1e3,
            "rms_um": s["rms_error_mm"] * 1e3, "clip": s["hardware"].get("command_clip_fraction_any", 0.0),
            "spent_N": s["rms_leg_force_spent_N"], "max_force_N": s["max_leg_force_N"]}


def _entry(rs: list[dict], spec: RunSpec) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = analyze(spec)
    worst = {k: max(r[k] for r in rs) for k in ("max_um", "rms_um", "clip", "spent_N", "max_force_N")}
    gm = rep.gain_margin_db if rep.joints else None
    pm = rep.phase_margin_deg if rep.joints else None
    return worst | {"gm_db": gm, "pm_deg": pm, "ms": rep.peak_sensitivity if rep.joints else None,
                    "convention": rep.meets_convention}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/controller_limits")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    out = check_writable_dir(Path(args.out))
    jobs = [(hw, red, c, s) for hw, red, ctls in ROWS for c in ctls for s in range(args.seeds)]
    print(f"{len(jobs)} runs on {args.workers} workers", flush=True)
    with ProcessPoolExecutor(args.workers) as pool:
        rows = []
        for i, r in enumerate(pool.map(one, jobs), 1):
            rows.append(r)
            print(f"[{i}/{len(jobs)}] {r['hardware']} {r['controller']} seed {r['seed']}: {r['rms_um']:.2f} / "
                  f"{r['max_um']:.1f} um, clip {r['clip'] * 100:.1f} %", flush=True)
    table, lines = {}, [
        "| hardware (plan) | controller | bound [um] | RMS / max error, worst seed [um] | RMS / bound | command at "
        "its limit [%] | leg force spent, RMS [N] | largest leg force [N] | GM [dB] / PM [deg] / Ms (rule) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for hw, red, ctls in ROWS:
        floor = bound(_spec(hw, red, "dob-hw")).rms_um
        for c in ctls:
            e = _entry([r for r in rows if r["hardware"] == hw and r["controller"] == c], _spec(hw, red, c))
            e["bound_um"] = floor
            table[f"{hw}/{c}"] = e
            margins = "" if e["gm_db"] is None else (f"{e['gm_db']:.1f} / {e['pm_deg']:.1f} / {e['ms']:.2f} "
                                                      f"({'convention' if e['convention'] else 'own rule'})")
            lines.append(f"| {hw} ({red}) | {c} | {floor:.2f} | {e['rms_um']:.2f} / {e['max_um']:.1f} | "
                         f"{e['rms_um'] / floor:.2f} | {e['clip'] * 100:.1f} | {e['spent_N']:.2f} | "
                         f"{e['max_force_N']:.1f} | {margins} |")
    machine = platform.processor() or platform.machine()
    text = (f"Case 2 with forces, seeds 0-{args.seeds - 1}, worst seed per column ({machine})\n\n"
            + "\n".join(lines) + "\n")
    atomic_write_text(out / "controller_limits.md", text)
    atomic_write_text(out / "controller_limits.json", json.dumps({"rows": rows, "table": table}, indent=1))
    print(text)


if __name__ == "__main__":
    main()
