"""Are the tracking figures converged in the plant time step? Every case-study run at the
chosen time step and at half of it (solref halved with it), side by side.

    python experiments/timestep_convergence.py [--out results/convergence] [--duration T]
        [--controllers cfc,scm] [--hardware NAME] [--forces-only] [--tasks drilling]

Spec: halving the plant time step changes every reported tracking figure by less than 1 %.
Writes ``convergence.md`` and ``convergence.json``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from vgt7sim import run
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.metrics import summarize
from vgt7sim.sim.settings import PlantSettings
from vgt7sim.studies.case_runs import default_runs
from vgt7sim.tasks.cases import case_study

FIGURES = ("max_error_mm", "rms_error_mm", "max_error_after_transient_mm")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/convergence")
    ap.add_argument("--duration", type=float, default=None, help="simulate only the first T seconds")
    ap.add_argument("--controllers", default="cfc,scm")
    ap.add_argument("--keep-solref", action="store_true",
                    help="halve the time step only, keeping the constraint time constant (solref): separates what "
                         "the integration step contributes from what the constraint softness does")
    ap.add_argument("--hardware", default="ideal", help="the hardware profile of every run (default ideal)")
    ap.add_argument("--forces-only", action="store_true", help="Case 2 with its forces only (and the tasks)")
    ap.add_argument("--tasks", default="", help="tasks to add, comma-separated (e.g. drilling)")
    args = ap.parse_args()
    base = PlantSettings()
    half = base.replace(timestep=base.timestep / 2) if args.keep_solref else base.halved()
    plans = {c: plan(case_study(c).path, Params.nominal()) for c in (1, 2)}
    rows, records = [], []
    specs = default_runs(cases=(2,) if args.forces_only else (1, 2), controllers=args.controllers.split(","),
                         duration=args.duration, hardware=args.hardware, forces=True if args.forces_only else None,
                         tasks=[t for t in args.tasks.split(",") if t])
    for spec in specs:
        res, viol = {}, {}
        for name, settings in (("dt", base), ("dt/2", half)):
            r = run(replace(spec, settings=settings), plan=plans[spec.case] if spec.task is None else None)
            res[name] = summarize(r)
            viol[name] = res[name]["max_loop_violation_um"]
            print(f"{spec.label:18s} {name:5s} max {res[name]['max_error_mm']:.5f} mm  "
                  f"rms {res[name]['rms_error_mm']:.5f} mm", file=sys.stderr, flush=True)
        change = {f: abs(res["dt/2"][f] - res["dt"][f]) / abs(res["dt"][f]) for f in FIGURES}
        records.append({"label": spec.label, "dt_s": base.timestep, "half_dt_s": half.timestep,
                        "dt": {f: res["dt"][f] for f in FIGURES}, "half": {f: res["dt/2"][f] for f in FIGURES},
                        "relative_change": change})
        rows.append(f"| {spec.label} | " + " | ".join(
            f"{res['dt'][f]:.4g} / {res['dt/2'][f]:.4g} ({change[f]:.2%})" for f in FIGURES)
            + f" | {viol['dt']:.3g} / {viol['dt/2']:.3g} |")
    head = (f"Plant time step {base.timestep * 1e3:g} ms vs {half.timestep * 1e3:g} ms (solref "
            f"{base.eq_timeconst * 1e3:g} / {half.eq_timeconst * 1e3:g} ms), {base.integrator} integrator, hardware "
            f"{args.hardware}.\n\n"
            "| run | max abs(e) [mm] dt / dt/2 (change) | RMS [mm] | max after 0.2 s [mm] | max loop violation [um] |"
            "\n|---|---|---|---|---|")
    out = Path(args.out)
    text = head + "\n" + "\n".join(rows) + "\n"
    atomic_write_text(out / "convergence.md", text)
    atomic_write_json(out / "convergence.json", records)
    print(text)


if __name__ == "__main__":
    main()
