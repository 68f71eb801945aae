"""Loop stiffness and cost across plant settings (issue 2): which time step, integrator,
solref/solimp, solver and tolerance keep every loop closed to 1 micrometre, and at what cost.

    python experiments/stiffness_study.py [--out results/stiffness] [--quick]

Writes ``study.csv`` and ``study.md`` (the table in docs/stiffness.md) and prints the table.
Each row runs :func:`vgt7sim.validation.stiffness.hold_and_drive`: hold home 2 s, then drive the legs
+-2 cm at 1 Hz for 2 s under PD at 1 kHz.
"""

from __future__ import annotations

import argparse
import csv
import io
import platform
from pathlib import Path

import mujoco

from vgt7sim.files import atomic_write_text
from vgt7sim.sim.settings import PlantSettings
from vgt7sim.validation.stiffness import hold_and_drive

DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)  # MuJoCo's default
STIFF_SOLIMP = PlantSettings().eq_solimp


def grid(quick: bool) -> list[tuple[str, PlantSettings]]:
    rows: list[tuple[str, PlantSettings]] = []
    base = PlantSettings()
    rows.append(("MuJoCo defaults (solref 0.02)", base.replace(integrator="implicitfast", timestep=1e-3,
                                                             eq_timeconst=0.02, eq_solimp=DEFAULT_SOLIMP)))
    for integ in ("implicitfast", "discrete", "euler"):
        for dt in ((5e-4, 2e-4, 1e-4) if quick else (1e-3, 5e-4, 2e-4, 1e-4, 5e-5)):
            if integ == "euler" and dt > 2e-4:
                continue
            rows.append((f"{integ}, solref 2 dt, stiff solimp",
                         base.replace(integrator=integ, timestep=dt, eq_timeconst=2 * dt)))
            if dt in (2e-4, 1e-4):
                rows.append((f"{integ}, solref 2 dt, default solimp",
                             base.replace(integrator=integ, timestep=dt, eq_timeconst=2 * dt,
                                          eq_solimp=DEFAULT_SOLIMP)))
    rows.append(("discrete, solimp dmax 0.99999", base.replace(integrator="discrete", timestep=2e-4, eq_timeconst=4e-4,
                                                                eq_solimp=(0.99999, 0.99999, 0.001, 0.5, 2.0))))
    for tol in (1e-8, 1e-6):
        rows.append((f"discrete, tolerance {tol:g}", base.replace(integrator="discrete", timestep=2e-4,
                                                                 eq_timeconst=4e-4, tolerance=tol)))
    rows.append(("discrete, CG solver", base.replace(integrator="discrete", timestep=2e-4, eq_timeconst=4e-4,
                                                    solver="cg")))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/stiffness")
    ap.add_argument("--quick", action="store_true", help="fewer time steps")
    args = ap.parse_args()
    out = Path(args.out)
    fields = ["label", "integrator", "timestep_ms", "solref_ms", "solimp", "solver", "tolerance",
              "violation_hold_um", "violation_drive_um", "warnings", "wall_s_per_sim_s", "max_leg_error_mm", "diverged_at_s"]
    records = []
    for label, s in grid(args.quick):
        r = hold_and_drive(s)
        rec = dict(label=label, integrator=s.integrator, timestep_ms=s.timestep * 1e3, solref_ms=s.eq_timeconst * 1e3,
                   solimp=" ".join(f"{x:g}" for x in s.eq_solimp), solver=s.solver, tolerance=s.tolerance,
                   violation_hold_um=r.max_violation_hold * 1e6, violation_drive_um=r.max_violation_drive * 1e6,
                   warnings=r.warnings, wall_s_per_sim_s=r.wall_per_sim_second, max_leg_error_mm=r.max_tracking_error * 1e3,
                   diverged_at_s="" if r.diverged_at is None else r.diverged_at)
        records.append(rec)
        print(f"{label:42s} dt {rec['timestep_ms']:6.3f} ms  hold {rec['violation_hold_um']:10.3f} um  "
              f"drive {rec['violation_drive_um']:10.3f} um  warn {r.warnings}  {r.wall_per_sim_second:6.3f} s/s"
              + ("" if r.diverged_at is None else f"  DIVERGED at {r.diverged_at:.3f} s"), flush=True)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    w.writerows(records)
    atomic_write_text(out / "study.csv", buf.getvalue())
    lines = [f"Machine: {platform.processor() or platform.machine()}, {platform.system()}, Python "
             f"{platform.python_version()}, MuJoCo {mujoco.__version__}.", "",
             "| setting | dt [ms] | solref [ms] | solimp | max violation hold [um] | max violation drive [um] "
             "| warnings | wall per sim s [s] | diverged at [s] |", "|---|---:|---:|---|---:|---:|---:|---:|---:|"]
    for r in records:
        lines.append(f"| {r['label']} | {r['timestep_ms']:g} | {r['solref_ms']:g} | {r['solimp']} | "
                     f"{r['violation_hold_um']:.3g} | {r['violation_drive_um']:.3g} | {r['warnings']} | "
                     f"{r['wall_s_per_sim_s']:.3f} | {r['diverged_at_s'] or '-'} |")
    atomic_write_text(out / "study.md", "\n".join(lines) + "\n")
    print(f"wrote {out / 'study.csv'} and {out / 'study.md'}")


if __name__ == "__main__":
    main()
