"""The drive train under the shipped drive profiles (``industrial-drive``: a 2.05 kg reflected rotor and 10 N of dry
friction behind each leg; ``budget-drive``: 1.58 kg, 20 N and 10 N s/m), each robot's controller told its drive
(known), told none (unknown), told what ``vgt7sim identify`` found on it (identified), or under ``industrial`` told
its inertia 30 % low or high; against today's rigid drive (``industrial``, ``budget``). Case 2 with forces and
drilling, seeds 0-4, for cfc, dob and dob-hw.

For each row: the worst of the seeds' largest and RMS tip errors [um] (drilling: plunge and lateral too), or the
first divergence. The controller is told a profile (``controller_hardware``); its model's M and C hold the drive that
profile names (``vgt7sim.sim.spec.controller_model``). The identified drive comes from one 20 s excitation on the
robot (``vgt7sim.calibration.identify_drive``, seed 0), identified once per profile before the runs.

Writes ``results/drive_study/{drive_study.json, drive_study.md}``. About 10 minutes on 2 cores::

    python experiments/drive_study.py [--seeds 0-4] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

from vgt7sim import RunSpec, load_hardware, run, summarize
from vgt7sim.calibration import identify_drive
from vgt7sim.errors import DivergenceError
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.hardware import Drive
from vgt7sim.studies.execution import run_pool, usable_workers

#: profile with its drive -> the same profile with the rigid drive of today.
PROFILES = {"industrial-drive": "industrial", "budget-drive": "budget"}
ROWS = ("rigid drive (today)", "drive known", "drive unknown", "drive identified")
EXTRA_ROWS = ("inertia believed 30 % low", "inertia believed 30 % high")
CONTROLLERS = ("cfc", "dob", "dob-hw")


def told(profile: str, row: str, identified: dict):
    """(the robot's hardware, what the controller is told, the controller's model parameters)."""
    drive, rigid = load_hardware(profile), load_hardware(PROFILES[profile])
    stage = drive.find(Drive)
    if row == "rigid drive (today)":
        return rigid, rigid, None
    if row == "drive known":
        return drive, drive, None
    if row == "drive unknown":
        return drive, rigid, None
    if row == "drive identified":
        found, params = identified[profile]
        return drive, drive.with_part(stage, found), params
    scale = 0.7 if "low" in row else 1.3
    return drive, drive.changed_part(stage, reflected_inertia=stage.reflected_inertia * scale), None


def one(profile: str, task: str, controller: str, row: str, seed: int, identified: dict) -> dict:
    hw, ctl_hw, params = told(profile, row, identified)
    kw = {"task": "drilling"} if task == "drilling" else {"case": 2}
    spec = RunSpec(controller=controller, forces=True, hardware=hw, controller_hardware=ctl_hw, model_params=params,
                   seed=seed, **kw)
    out = {"profile": profile, "task": task, "controller": controller, "row": row, "seed": seed}
    try:
        s = summarize(run(spec))
    except DivergenceError as exc:
        return {**out, "diverged_at_s": exc.time}
    m = s.get("task_metrics") or {}
    clip = s.get("hardware", {}).get("command_clip_fraction_any")
    return {**out, "max_um": s["max_error_mm"] * 1e3, "rms_um": s["rms_error_mm"] * 1e3,
            "plunge_um": m.get("plunge_um"), "lateral_um": m.get("lateral_um"), "clip": clip}


def _cells(rs: list[dict]) -> tuple[list[str], dict]:
    diverged = [r for r in rs if "diverged_at_s" in r]
    if diverged:
        first = min(diverged, key=lambda r: r["diverged_at_s"])
        return [f"diverged ({len(diverged)} of {len(rs)}; seed {first['seed']} at {first['diverged_at_s']:.2f} s)",
                "", "", "", ""], {"diverged": len(diverged)}
    worst = {k: max(r[k] for r in rs) if rs[0].get(k) is not None else None
             for k in ("max_um", "rms_um", "plunge_um", "lateral_um", "clip")}
    cells = [f"{worst['max_um']:.1f}", f"{worst['rms_um']:.2f}"]
    cells += ["" if worst[k] is None else f"{worst[k]:.2f}" for k in ("plunge_um", "lateral_um")]
    cells.append("" if worst["clip"] is None else f"{100 * worst['clip']:.1f} %")
    return cells, worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/drive_study")
    a = ap.parse_args()
    lo, _, hi = a.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    start = time.perf_counter()
    identified, found_report = {}, {}
    for profile in PROFILES:
        ident = identify_drive(None, profile, seed=0)
        identified[profile] = (ident.drive(), ident.params)
        found_report[profile] = ident.as_dict()
        print(f"{profile}: identified in {ident.wall_s:.1f} s\n{ident.report()}", file=sys.stderr, flush=True)
    jobs = []
    for profile in PROFILES:
        rows = ROWS + (EXTRA_ROWS if profile == "industrial-drive" else ())
        for task in ("case2", "drilling"):
            for c in CONTROLLERS:
                for r in (rows if (task, c) == ("case2", "dob-hw") else ROWS):
                    jobs += [(profile, task, c, r, s, identified) for s in seeds]
    results: list[dict] = [None] * len(jobs)  # type: ignore[list-item]

    def done(i: int, row: dict) -> None:
        results[i] = row
        print(f"[{sum(r is not None for r in results)}/{len(jobs)}] {row}", file=sys.stderr, flush=True)

    run_pool(one, jobs, workers=usable_workers(a.workers), on_result=done)
    table = ["| profile | task | controller | drive | max abs(e) [um] | RMS [um] | plunge [um] | lateral [um] | "
             "command clipped |", "|---|---|---|---|---:|---:|---:|---:|---:|"]
    summary = []
    for key in dict.fromkeys(j[:4] for j in jobs):
        rs = [r for r in results if (r["profile"], r["task"], r["controller"], r["row"]) == key]
        cells, entry = _cells(rs)
        table.append("| " + " | ".join(key) + " | " + " | ".join(cells) + " |")
        summary.append({"profile": key[0], "task": key[1], "controller": key[2], "row": key[3], **entry})
    meta = {"seeds": seeds, "machine": platform.machine(), "processor": platform.processor(),
            "wall_s": time.perf_counter() - start}
    out = Path(a.out)
    atomic_write_json(out / "drive_study.json", {"meta": meta, "rows": results, "summary": summary,
                                                  "identified": found_report})
    text = f"Drive train (worst of seeds {a.seeds})\n\n" + "\n".join(table) + "\n"
    atomic_write_text(out / "drive_study.md", text)
    print(text)
    print(f"{meta['wall_s']:.0f} s; wrote {out}/drive_study.{{json,md}}")


if __name__ == "__main__":
    main()
