"""The disturbance-observer controller (``dob``): which form, and does it hold the tool to micrometres?

1. Forms (Case 2 with forces, seed 0): the raw time-delay estimate and first-order filters of it, with the
   case's CFC gains and with the observer's own critically damped gains; CFC with both gain sets beside.
2. Targets over seeds 0-4 (plant time step 0.1 ms): Case 2 with forces (max |e| <= 10 um, RMS <= 2 um,
   largest leg force <= 1.3x CFC's on the same seed) and Case 1 (max |e| after 0.5 s <= 2 um).
3. Platform mass off by -30 % and +30 % (plant perturbed, controller nominal; the mismatch runner), Case 1:
   max |e| after the start-up (0.2 s) <= 20 um.

    python experiments/dob_study.py            # about 3 min on 2 cores; tables in results/dob_study/
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vgt7sim import RunSpec, run
from vgt7sim.control.dob import critical_gains
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.metrics import summarize
from vgt7sim.studies.runner import run_study
from vgt7sim.studies.spec import Study
from vgt7sim.tasks.cases import case_study

FORMS = [("raw estimate", None), ("filter 300 Hz", 300.0), ("filter 200 Hz", 200.0), ("filter 100 Hz", 100.0)]
GAINS = [("case gains (Kp 1.5e4, Kv 600)", None), ("critical, 90 Hz (Kp 3.2e5, Kv 1131)", 90.0)]


def _um(x_mm: float) -> str:
    return f"{x_mm * 1e3:.2f}"


def forms_table(traj2) -> str:
    lines = ["| gains | observer | max abs(e) [um] | RMS [um] | largest leg force [N] | / CFC (case gains) |",
             "|---|---|---:|---:|---:|---:|"]
    cfc = summarize(run(RunSpec(case=2, controller="cfc", forces=True), plan=traj2))
    ref = cfc["max_leg_force_N"]
    for g_label, fn in GAINS:
        if fn is not None:
            kp, kv = critical_gains(fn)
            c = summarize(run(RunSpec(case=2, controller="cfc", forces=True, kp=kp, kv=kv), plan=traj2))
        else:
            c = cfc
        lines.append(f"| {g_label} | none (CFC) | {_um(c['max_error_mm'])} | {_um(c['rms_error_mm'])} | "
                     f"{c['max_leg_force_N']:.1f} | {c['max_leg_force_N'] / ref:.2f} |")
        for f_label, bw in FORMS:
            s = summarize(run(RunSpec(case=2, controller="dob", forces=True, controller_options={
                "bandwidth_hz": bw, "natural_frequency_hz": fn}), plan=traj2))
            lines.append(f"| {g_label} | {f_label} | {_um(s['max_error_mm'])} | {_um(s['rms_error_mm'])} | "
                         f"{s['max_leg_force_N']:.1f} | {s['max_leg_force_N'] / ref:.2f} |")
            print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines) + "\n"


def seeds_table(traj1, traj2, seeds: int) -> tuple[str, list[dict]]:
    rows = []
    for seed in range(seeds):
        c2 = summarize(run(RunSpec(case=2, controller="cfc", forces=True, seed=seed), plan=traj2))
        d2 = summarize(run(RunSpec(case=2, controller="dob", forces=True, seed=seed), plan=traj2))
        d1 = run(RunSpec(case=1, controller="dob", seed=seed), plan=traj1)
        after = d1.series["err"][d1.t >= 0.5].max()
        rows.append({"seed": seed, "case2_max_um": d2["max_error_mm"] * 1e3, "case2_rms_um": d2["rms_error_mm"] * 1e3,
                     "case2_force_N": d2["max_leg_force_N"], "case2_cfc_force_N": c2["max_leg_force_N"],
                     "case2_cfc_max_um": c2["max_error_mm"] * 1e3, "case1_after_0.5s_um": float(after * 1e6)})
        print(rows[-1], file=sys.stderr, flush=True)
    lines = ["| seed | Case 2 forces: max abs(e) [um] (<= 10) | RMS [um] (<= 2) | largest leg force [N] | CFC's [N] | "
             "ratio (<= 1.3) | CFC max abs(e) [um] | Case 1: max abs(e) after 0.5 s [um] (<= 2) |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['case2_max_um']:.2f} | {r['case2_rms_um']:.2f} | {r['case2_force_N']:.1f} | "
                     f"{r['case2_cfc_force_N']:.1f} | {r['case2_force_N'] / r['case2_cfc_force_N']:.2f} | "
                     f"{r['case2_cfc_max_um']:.1f} | {r['case1_after_0.5s_um']:.3f} |")
    return "\n".join(lines) + "\n", rows


def mismatch_table(out: Path) -> str:
    study = Study(kind="sweep", case=1, controllers=("cfc", "dob"), factor="platform_mass", levels=(-30.0, 0.0, 30.0),
                  name="dob platform mass")
    res = run_study(study, out / "platform_mass", progress=lambda m: print(m, file=sys.stderr, flush=True))
    lines = ["| platform mass | controller | max abs(e) after 0.2 s [um] (dob: <= 20) | max abs(e) [um] |",
             "|---:|---|---:|---:|"]
    for r in res.rows:
        lines.append(f"| {r['level_platform_mass']:+.0f} % | {r['controller']} | "
                     f"{r['max_error_after_transient_mm'] * 1e3:.2f} | {r['max_error_mm'] * 1e3:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/dob_study", help="output directory")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 of the targets table (default 5)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    p = Params.nominal()
    traj1, traj2 = plan(case_study(1).path, p), plan(case_study(2).path, p)
    forms = forms_table(traj2)
    seeds, rows = seeds_table(traj1, traj2, args.seeds)
    mismatch = mismatch_table(out)
    text = (f"## Forms (Case 2 with forces, seed 0)\n\n{forms}\n## Targets, seeds 0-{args.seeds - 1}\n\n{seeds}\n"
            f"## Platform mass off (Case 1, plant perturbed)\n\n{mismatch}")
    atomic_write_text(out / "dob_study.md", text)
    atomic_write_json(out / "seeds.json", rows)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
