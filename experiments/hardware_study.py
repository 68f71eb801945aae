"""The controllers on the shipped hardware profiles: Case 2 with forces and drilling, seeds 0-4, against the targets
of the hardware issue, with the error floor of each profile beside them.

For each profile, controller, task and seed: the tip's largest and RMS error, drilling's plunge and lateral
deviation, the largest applied leg force and the fraction of periods at a limit, or the time of a divergence.

**The floor.** A step of the tool force that no one can see coming (eq 16's cutting force flipping as the tool
nearly stops, the thrust vanishing at breakthrough) moves the tip before any correction can act: it is seen at the
next sample, the correction computed then reaches the actuators D periods later and then lags by tau (and a
differenced velocity sees it half a period late). Over that blind time ``t_b = T (1 + D) + tau (+ T/2)`` the tip
moves ``0.5 (dF / m) t_b^2``, ``m`` the tip's apparent mass along the step, ``1 / (u' J M^-1 J' u)`` (the controller's
model at that instant). The floor of a run is that for its largest recorded force step; a run's largest error
within 1.5x of it meets the target where the floor is above the target (the issue's rule).

Writes ``results/hardware_study/{hardware_study.csv, hardware_study.json, hardware_study.md}``. About 6 minutes on
2 cores::

    python experiments/hardware_study.py [--seeds 0-4] [--workers 2] [--controllers cfc,dob,dob-hw] [--out DIR]

SCM and scm-smooth (their GA makes each run 5-15 s): ``--controllers scm,scm-smooth --seeds 0-1 --out
results/hardware_study_scm``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

from vgt7sim import DynamicsModel, Params, RunSpec, run, summarize
from vgt7sim.errors import DivergenceError
from vgt7sim.files import atomic_write_text
from vgt7sim.hardware import PROFILES
from vgt7sim.studies.execution import run_pool, usable_workers

OUT = Path("results/hardware_study")
#: The issue's targets for the hardened observer: profile -> (RMS, max, plunge, lateral) [um] (None: no target).
TARGETS = {"industrial": (5.0, 20.0, 20.0, 10.0), "budget": (10.0, 30.0, 40.0, None)}
TASKS = ("case2", "drilling")


def blind_time(profile: str, period: float) -> float:
    """``t_b`` [s] of a profile (module docstring)."""
    info = PROFILES[profile].info()
    tau = max(info.lag_time_constant[:6])
    return period * (1 + info.delay_periods) + tau + (0.5 * period if info.velocity != "true" else 0.0)


def floor_um(series: dict, profile: str, period: float) -> tuple[float, float, float]:
    """The floor of a run [um], with its largest force step [N] and the apparent mass along it [kg]."""
    f = series["f_ext"]
    steps = np.linalg.norm(np.diff(f, axis=0), axis=1)
    k = int(np.argmax(steps))
    df = float(steps[k])
    if df == 0.0:
        return 0.0, 0.0, math.nan
    u = (f[k + 1] - f[k]) / df
    terms = DynamicsModel(Params.nominal()).terms(series["q"][k], series["qd"][k], check=False)
    jac = terms.tip_jacobian
    mass = 1.0 / float(u @ jac @ np.linalg.solve(terms.mass_matrix, jac.T) @ u)
    tb = blind_time(profile, period)
    return 0.5 * df / mass * tb * tb * 1e6, df, mass


def one(task: str, controller: str, profile: str, seed: int) -> dict:
    kw = {"task": "drilling"} if task == "drilling" else {"case": 2}
    spec = RunSpec(controller=controller, forces=True, hardware=profile, seed=seed, **kw)
    row = {"task": task, "controller": controller, "hardware": profile, "seed": seed}
    try:
        r = run(spec)
    except DivergenceError as exc:
        row.update(diverged_at_s=exc.time, divergence=str(exc)[:140])
        return row
    s = summarize(r)
    hw = s["hardware"]
    tm = s.get("task_metrics") or {}
    fl, df, mass = floor_um(r.series, profile, spec.settings.control_period)
    row.update(diverged_at_s=None, max_um=s["max_error_mm"] * 1e3, rms_um=s["rms_error_mm"] * 1e3,
               plunge_um=tm.get("plunge_um"), lateral_um=tm.get("lateral_um"), max_leg_force_N=s["max_leg_force_N"],
               max_leg_force_cmd_N=hw.get("max_leg_force_cmd_N"), limit_fraction=hw.get("limit_fraction_any"),
               floor_um=fl, largest_force_step_N=df, apparent_mass_kg=mass, wall_s=r.timing["wall_s"])
    return row


def _range(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def table(rows: list[dict]) -> str:
    """The study's Markdown table: per task, profile and controller, the worst over the seeds."""
    out = ["| task | hardware | controller | diverged | max [um] | RMS [um] | floor [um] | plunge [um] | lateral [um] "
           "| max leg force [N] | at a limit | target (RMS / max / plunge / lateral) | met |",
           "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|---|"]
    keys = sorted({(r["task"], r["hardware"], r["controller"]) for r in rows},
                  key=lambda k: (TASKS.index(k[0]), list(PROFILES).index(k[1]), k[2]))
    for task, hw, ctl in keys:
        group = [r for r in rows if (r["task"], r["hardware"], r["controller"]) == (task, hw, ctl)]
        div = [r for r in group if r["diverged_at_s"] is not None]
        ok = [r for r in group if r["diverged_at_s"] is None]

        def worst(key: str) -> float | None:
            vals = [r[key] for r in ok if r.get(key) is not None]
            return max(vals) if vals else None

        def fmt(x: float | None, d: int = 1) -> str:
            return "-" if x is None else f"{x:.{d}f}"

        target = TARGETS.get(hw) if ctl == "dob-hw" else None
        met = "-"
        if target is not None:
            if div:
                met = "no (diverged)"
            else:
                fl = worst("floor_um") or 0.0
                checks = []
                if task == "case2":
                    checks.append(worst("rms_um") <= target[0])
                    mx = worst("max_um")
                    checks.append(mx <= target[1] or (fl > target[1] and mx <= 1.5 * fl))
                else:
                    if target[2] is not None and worst("plunge_um") is not None:
                        checks.append(worst("plunge_um") <= target[2] or
                                      (fl > target[2] and worst("plunge_um") <= 1.5 * fl))
                    if target[3] is not None and worst("lateral_um") is not None:
                        checks.append(worst("lateral_um") <= target[3])
                met = "yes" if all(checks) else "no"
        tgt = "-" if target is None else " / ".join("-" if t is None else f"{t:g}" for t in target)
        lim = worst("limit_fraction")
        out.append(f"| {task} | {hw} | {ctl} | {len(div)}/{len(group)}"
                   + (f" (first at {min(r['diverged_at_s'] for r in div):.2f} s)" if div else "")
                   + f" | {fmt(worst('max_um'))} | {fmt(worst('rms_um'), 2)} | {fmt(worst('floor_um'))} | "
                     f"{fmt(worst('plunge_um'))} | {fmt(worst('lateral_um'), 2)} | {fmt(worst('max_leg_force_N'))} | "
                     f"{'-' if lim is None else f'{100 * lim:.1f} %'} | {tgt} | {met} |")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--controllers", default="cfc,dob,dob-hw")
    ap.add_argument("--hardware", default=",".join(PROFILES))
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    out = Path(args.out)
    payloads = [(t, c, h, s) for t in args.tasks.split(",") for h in args.hardware.split(",")
                for c in args.controllers.split(",") for s in _range(args.seeds)]
    rows: list[dict] = []
    start = time.perf_counter()

    def done(_i: int, row: dict) -> None:
        rows.append(row)
        what = (f"diverged at {row['diverged_at_s']:.3f} s" if row["diverged_at_s"] is not None else
                f"max {row['max_um']:.1f} um, RMS {row['rms_um']:.2f} um, floor {row['floor_um']:.1f} um")
        print(f"[{len(rows)}/{len(payloads)}] {row['task']} {row['hardware']} {row['controller']} seed {row['seed']}: "
              f"{what}", flush=True)

    run_pool(one, payloads, workers=usable_workers(args.workers), on_result=done)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"wall_s": time.perf_counter() - start, "machine": platform.processor() or platform.machine(),
            "python": sys.version.split()[0], "blind_time_s": {p: blind_time(p, 1e-3) for p in PROFILES}}
    atomic_write_text(out / "hardware_study.json", json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    keys = sorted({k for r in rows for k in r})
    lines = [",".join(keys)] + [",".join("" if r.get(k) is None else str(r[k]).replace(",", ";") for k in keys)
                                for r in rows]
    atomic_write_text(out / "hardware_study.csv", "\n".join(lines) + "\n")
    md = table(rows)
    atomic_write_text(out / "hardware_study.md", md + "\n")
    print()
    print(md)
    print(f"\n{meta['wall_s']:.0f} s on {meta['machine']}; wrote {out}/hardware_study.{{csv,json,md}}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
