"""The drive train under the industrial profile: a 2.05 kg reflected rotor and 10 N of dry friction behind each leg
(``examples/hardware/industrial_drive.toml``), known to the controller's model, unknown, or believed 30 % low or
high; Case 2 with forces (and drilling), seeds 0-4, against today's rigid drive.

For each row: the worst of the seeds' largest and RMS tip errors [um] (drilling: plunge and lateral too), or the
time of the first divergence. The controller is told a profile (``controller_hardware``); its model's M and C hold
the drive that profile names (``vgt7sim.sim.spec.controller_model``).

Writes ``results/drive_study/{drive_study.json, drive_study.md}``. About 3 minutes on 2 cores::

    python experiments/drive_study.py [--seeds 0-4] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

from vgt7sim import RunSpec, load_hardware, run, summarize
from vgt7sim.errors import DivergenceError
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.hardware import Drive
from vgt7sim.studies.execution import run_pool, usable_workers

DRIVE_FILE = Path(__file__).resolve().parents[1] / "examples" / "hardware" / "industrial_drive.toml"


def profiles() -> dict[str, tuple]:
    """label -> (the robot's hardware, what the controller is told)."""
    rigid, drive = load_hardware("industrial"), load_hardware(str(DRIVE_FILE))
    stage = drive.find(Drive)

    def told(scale: float = 1.0, friction: bool = True):
        changed = drive.changed_part(stage, reflected_inertia=stage.reflected_inertia * scale,
                                     coulomb=stage.coulomb if friction else stage.coulomb * 0.0)
        return changed.renamed(drive.name)

    return {"rigid drive (today)": (rigid, rigid), "drive known": (drive, drive), "drive unknown": (drive, rigid),
            "inertia believed 30 % low": (drive, told(0.7)), "inertia believed 30 % high": (drive, told(1.3)),
            "inertia known, friction not": (drive, told(1.0, friction=False))}


CONTROLLER_ROWS = {"dob-hw": list(profiles()), "cfc": ["rigid drive (today)", "drive known", "drive unknown"]}
DRILLING_ROWS = ["rigid drive (today)", "drive known", "drive unknown"]


def one(task: str, controller: str, row: str, seed: int) -> dict:
    hw, told = profiles()[row]
    kw = {"task": "drilling"} if task == "drilling" else {"case": 2}
    spec = RunSpec(controller=controller, forces=True, hardware=hw, controller_hardware=told, seed=seed, **kw)
    out = {"task": task, "controller": controller, "row": row, "seed": seed}
    try:
        s = summarize(run(spec))
    except DivergenceError as exc:
        return {**out, "diverged_at_s": exc.time}
    m = s.get("task_metrics") or {}
    return {**out, "max_um": s["max_error_mm"] * 1e3, "rms_um": s["rms_error_mm"] * 1e3,
            "plunge_um": m.get("plunge_um"), "lateral_um": m.get("lateral_um")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/drive_study")
    a = ap.parse_args()
    lo, _, hi = a.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    jobs = [("case2", c, r, s) for c, rows in CONTROLLER_ROWS.items() for r in rows for s in seeds]
    jobs += [("drilling", "dob-hw", r, s) for r in DRILLING_ROWS for s in seeds]
    results: list[dict] = [None] * len(jobs)  # type: ignore[list-item]
    start = time.perf_counter()

    def done(i: int, row: dict) -> None:
        results[i] = row
        print(f"[{sum(r is not None for r in results)}/{len(jobs)}] {row}", file=sys.stderr, flush=True)

    run_pool(one, jobs, workers=usable_workers(a.workers), on_result=done)
    table = ["| task | controller | drive | max abs(e) [um] | RMS [um] | plunge [um] | lateral [um] |",
             "|---|---|---|---:|---:|---:|---:|"]
    summary = []
    for task, controller, row in dict.fromkeys((j[0], j[1], j[2]) for j in jobs):
        rs = [r for r in results if (r["task"], r["controller"], r["row"]) == (task, controller, row)]
        diverged = [r for r in rs if "diverged_at_s" in r]
        if diverged:
            cells = [f"diverged (seed {diverged[0]['seed']}, {diverged[0]['diverged_at_s']:.2f} s)", "", "", ""]
            entry = {"diverged": len(diverged)}
        else:
            worst = {k: max(r[k] for r in rs) if rs[0][k] is not None else None
                     for k in ("max_um", "rms_um", "plunge_um", "lateral_um")}
            cells = [f"{worst[k]:.1f}" if k == "max_um" else ("" if worst[k] is None else f"{worst[k]:.2f}")
                     for k in worst]
            entry = worst
        table.append(f"| {task} | {controller} | {row} | " + " | ".join(cells) + " |")
        summary.append({"task": task, "controller": controller, "row": row, **entry})
    meta = {"seeds": seeds, "machine": platform.machine(), "processor": platform.processor(),
            "wall_s": time.perf_counter() - start}
    out = Path(a.out)
    atomic_write_json(out / "drive_study.json", {"meta": meta, "rows": results, "summary": summary})
    text = (f"Drive train under industrial (worst of seeds {a.seeds}), {DRIVE_FILE.name}\n\n" + "\n".join(table) + "\n")
    atomic_write_text(out / "drive_study.md", text)
    print(text)
    print(f"{meta['wall_s']:.0f} s; wrote {out}/drive_study.{{json,md}}")


if __name__ == "__main__":
    main()
