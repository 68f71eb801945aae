"""The controllers on the shipped hardware profiles: Case 2 with forces and drilling, seeds 0-4, against the targets
of the hardware issue, with the minimum-variance bound of each task and profile beside them.

For each profile, controller, task and seed: the tip's largest and RMS error, drilling's plunge and lateral
deviation, the largest applied leg force, how often the plant's limit bound and how often the controller clipped
its own command, or the time of a divergence.

**The bound** (:mod:`vgt7sim.analysis.bound`, ``vgt7sim analyze --bound``): no causal controller's RMS tip error is
below it on the sampled linear model of the plant with the task's white force. A row gives RMS / bound; a run below
its bound is a bug and is listed. Beside it the estimate of the largest error from the task's step (a controller
that does not model the force law / one that does). The targets are absolute.

Writes ``results/hardware_study/{hardware_study.csv, hardware_study.json, hardware_study.md}``. About 12 minutes on
2 cores for the six shipped profiles::

    python experiments/hardware_study.py [--seeds 0-4] [--workers 2] [--controllers cfc,dob,dob-hw] [--out DIR]

``--margins-only`` adds ``vgt7sim analyze``'s margins to a study already written (a minute), the table's margin
column (the rule a figure holds under).

SCM and scm-smooth (their GA makes each run 5-15 s): ``--controllers scm,scm-smooth --seeds 0-1 --out
results/hardware_study_scm``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

from vgt7sim import RunSpec, run, summarize
from vgt7sim.errors import DivergenceError
from vgt7sim.files import atomic_write_text
from vgt7sim.hardware import PROFILES
from vgt7sim.studies.execution import run_pool, usable_workers

OUT = Path("results/hardware_study")
#: The issue's targets for the hardened observer: profile -> (RMS, max, plunge, lateral) [um] (None: no target).
TARGETS = {"industrial": (5.0, 20.0, 20.0, 10.0), "budget": (10.0, 30.0, 40.0, None)}
TASKS = ("case2", "drilling")


def bounds(tasks: list[str], profiles: list[str], points: int = 11) -> dict:
    """The bound of each task under each profile (:func:`vgt7sim.analysis.bound.bound`), by ``task/profile``."""
    from vgt7sim.analysis.bound import bound

    out = {}
    for task in tasks:
        for hw in profiles:
            kw = {"task": "drilling"} if task == "drilling" else {"case": 2}
            b = bound(RunSpec(controller="cfc", forces=True, hardware=hw, **kw), points=points)
            out[f"{task}/{hw}"] = {"rms_um": b.rms_um, "parts_um": b.parts_um, "exact_um": b.exact_um,
                                   "lateral_rms_um": b.lateral_rms_um, "max_estimate_um": b.max_estimate_um,
                                   "max_estimate_known_um": b.max_estimate_known_um, "step_N": b.step_N}
            print(f"bound {task} {hw}: {b.rms_um:.2f} um", flush=True)
    return out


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
    row.update(diverged_at_s=None, max_um=s["max_error_mm"] * 1e3, rms_um=s["rms_error_mm"] * 1e3,
               plunge_um=tm.get("plunge_um"), lateral_um=tm.get("lateral_um"), max_leg_force_N=s["max_leg_force_N"],
               max_leg_force_cmd_N=hw.get("max_leg_force_cmd_N"), limit_fraction=hw.get("limit_fraction_any"),
               clip_fraction=hw.get("command_clip_fraction_any"), wall_s=r.timing["wall_s"])
    return row


def margins(keys) -> dict:
    """``vgt7sim analyze``'s margins of each (task, profile, controller), by ``task/profile/controller``: the least
    gain and phase margin and the largest peak sensitivity over the joints, whether the loop is stable (coupled
    included) and whether it meets the motion-control convention (Ms <= 2); the rule a figure holds under."""
    import warnings

    from vgt7sim.analysis.stability import analyze

    out = {}
    for task, hw, ctl in keys:
        kw = {"task": "drilling"} if task == "drilling" else {"case": 2}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rep = analyze(RunSpec(controller=ctl, forces=True, hardware=hw, **kw))
        if not rep.joints:
            continue
        out[f"{task}/{hw}/{ctl}"] = {"gm_db": rep.gain_margin_db,
                                     "pm_deg": rep.phase_margin_deg,
                                     "ms": rep.peak_sensitivity, "stable": bool(rep.stable),
                                     "convention": bool(rep.meets_convention)}
    return out


def _range(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def table(rows: list[dict], bnd: dict, marg: dict | None = None) -> str:
    """The study's Markdown table: per task, profile and controller, the worst over the seeds, with the bound and
    the margins ``analyze`` certifies (the rule a figure holds under)."""
    marg = marg or {}
    out = ["| task | hardware | controller | diverged | max [um] | RMS [um] | bound [um] | RMS / bound | "
           "largest-error estimate [um] | plunge [um] | lateral [um] | max leg force [N] | at a limit | "
           "command clipped | GM [dB] / PM [deg] / Ms (convention?) | target (RMS / max / plunge / lateral) | met |",
           "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---|"]
    keys = sorted({(r["task"], r["hardware"], r["controller"]) for r in rows},
                  key=lambda k: (TASKS.index(k[0]), list(PROFILES).index(k[1]), k[2]))
    for task, hw, ctl in keys:
        group = [r for r in rows if (r["task"], r["hardware"], r["controller"]) == (task, hw, ctl)]
        div = [r for r in group if r["diverged_at_s"] is not None]
        ok = [r for r in group if r["diverged_at_s"] is None]

        def worst(key: str, among=ok) -> float | None:
            vals = [r[key] for r in among if r.get(key) is not None]
            return max(vals) if vals else None

        def fmt(x: float | None, d: int = 1) -> str:
            return "-" if x is None else f"{x:.{d}f}"

        def pct(x: float | None) -> str:
            return "-" if x is None else f"{100 * x:.1f} %"

        b = bnd[f"{task}/{hw}"]
        target = TARGETS.get(hw) if ctl == "dob-hw" else None
        met = "-"
        if target is not None:
            checks = [not div]
            if task == "case2":
                checks += [ok and worst("rms_um") <= target[0], ok and worst("max_um") <= target[1]]
            else:
                checks += [ok and worst(k) <= t for k, t in (("plunge_um", target[2]), ("lateral_um", target[3]))
                           if t is not None and worst(k) is not None]
            met = "yes" if all(checks) else "no"
        tgt = "-" if target is None else " / ".join("-" if t is None else f"{t:g}" for t in target)
        rms = worst("rms_um")
        ratio = "-" if rms is None else f"{rms / b['rms_um']:.2f} ({min(r['rms_um'] for r in ok) / b['rms_um']:.2f})"
        out.append(f"| {task} | {hw} | {ctl} | {len(div)}/{len(group)}"
                   + (f" (first at {min(r['diverged_at_s'] for r in div):.2f} s)" if div else "")
                   + f" | {fmt(worst('max_um'))} | {fmt(rms, 2)} | {b['rms_um']:.2f} | "
                     f"{ratio} | "
                     f"{b['max_estimate_um']:.1f} / {b['max_estimate_known_um']:.1f} | "
                     f"{fmt(worst('plunge_um'))} | {fmt(worst('lateral_um'), 2)} | {fmt(worst('max_leg_force_N'))} | "
                     f"{pct(worst('limit_fraction'))} | {pct(worst('clip_fraction'))} | {_margin_cell(marg, task, hw, ctl)}"
                     f" | {tgt} | {met} |")
    return "\n".join(out)


def _margin_cell(marg: dict, task: str, hw: str, ctl: str) -> str:
    m = marg.get(f"{task}/{hw}/{ctl}")
    if m is None:
        return "-"
    if not m["stable"]:
        return "unstable"
    return f"{m['gm_db']:.1f} / {m['pm_deg']:.1f} / {m['ms']:.2f} ({'yes' if m['convention'] else 'no'})"


def below(rows: list[dict], bnd: dict) -> list[str]:
    """Every run whose RMS is below its bound (a bug in the bound or the run)."""
    return [f"{r['task']} {r['hardware']} {r['controller']} seed {r['seed']}: RMS {r['rms_um']:.3f} um below the bound "
            f"{bnd[r['task'] + '/' + r['hardware']]['rms_um']:.3f} um" for r in rows
            if r["diverged_at_s"] is None and r["rms_um"] < bnd[f"{r['task']}/{r['hardware']}"]["rms_um"]]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--controllers", default="cfc,dob,dob-hw")
    ap.add_argument("--hardware", default=",".join(PROFILES))
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--margins-only", action="store_true",
                    help="add analyze's margins to the study in --out without running it again (a minute)")
    args = ap.parse_args()
    out = Path(args.out)
    if args.margins_only:
        return _add_margins(out)
    payloads = [(t, c, h, s) for t in args.tasks.split(",") for h in args.hardware.split(",")
                for c in args.controllers.split(",") for s in _range(args.seeds)]
    rows: list[dict] = []
    start = time.perf_counter()
    bnd = bounds(args.tasks.split(","), args.hardware.split(","))

    def done(_i: int, row: dict) -> None:
        rows.append(row)
        what = (f"diverged at {row['diverged_at_s']:.3f} s" if row["diverged_at_s"] is not None else
                f"max {row['max_um']:.1f} um, RMS {row['rms_um']:.2f} um, bound "
                f"{bnd[row['task'] + '/' + row['hardware']]['rms_um']:.2f} um")
        print(f"[{len(rows)}/{len(payloads)}] {row['task']} {row['hardware']} {row['controller']} seed {row['seed']}: "
              f"{what}", flush=True)

    run_pool(one, payloads, workers=usable_workers(args.workers), on_result=done)
    out.mkdir(parents=True, exist_ok=True)
    marg = margins(sorted({(r["task"], r["hardware"], r["controller"]) for r in rows}))
    meta = {"wall_s": time.perf_counter() - start, "machine": platform.processor() or platform.machine(),
            "python": sys.version.split()[0]}
    atomic_write_text(out / "hardware_study.json", json.dumps({"meta": meta, "bounds": bnd, "rows": rows,
                                                               "margins": marg}, indent=1) + "\n")
    keys = sorted({k for r in rows for k in r})
    lines = [",".join(keys)] + [",".join("" if r.get(k) is None else str(r[k]).replace(",", ";") for k in keys)
                                for r in rows]
    atomic_write_text(out / "hardware_study.csv", "\n".join(lines) + "\n")
    md = _write_table(out, rows, bnd, marg)
    print()
    print(md)
    print(f"\n{meta['wall_s']:.0f} s on {meta['machine']}; wrote {out}/hardware_study.{{csv,json,md}}")
    return 1 if below(rows, bnd) else 0


def _write_table(out: Path, rows: list[dict], bnd: dict, marg: dict) -> str:
    md = table(rows, bnd, marg)
    bad = below(rows, bnd)
    md += "\n\n" + (f"{len(bad)} runs below their bound:\n" + "\n".join(bad) if bad else
                     f"No run of {len(rows)} is below its bound.")
    atomic_write_text(out / "hardware_study.md", md + "\n")
    return md


def _add_margins(out: Path) -> int:
    """``--margins-only``: the margins of the study already in ``out``, added to its JSON and table."""
    path = out / "hardware_study.json"
    if not path.is_file():
        print(f"error: {path} does not exist: run the study first", file=sys.stderr)
        return 2
    data = json.loads(path.read_text())
    rows = data["rows"]
    data["margins"] = margins(sorted({(r["task"], r["hardware"], r["controller"]) for r in rows}))
    atomic_write_text(path, json.dumps(data, indent=1) + "\n")
    print(_write_table(out, rows, data["bounds"], data["margins"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
