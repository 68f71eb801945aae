"""Dynamic identification on random robots: each robot's drives (reflected inertia, viscous and dry friction, drawn
by ``vgt7sim.calibration.drive_procedure.random_drive_robot``) and payload under the ``industrial`` profile's other
parts, identified from one 20 s excitation (``vgt7sim identify``), then dob-hw on Case 2 with forces, seeds 0-2,
told the drive identified, the true drive, or none.

Per robot: the estimates' relative errors, the identification's wall time, and the worst max / RMS tip error of
dob-hw over the seeds with the drive known (the truth), identified, and unknown (seed 0 only). Results are written
after every robot, and a run that is started again skips the robots it has (an interrupted study loses nothing).

Writes ``results/identify_study/{identify_study.json, identify_study.md}``. About 15 minutes on 2 cores::

    python experiments/identify_study.py [--robots 30] [--seeds 0-2] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from vgt7sim import RunSpec, load_hardware, run, summarize
from vgt7sim.calibration.drive_procedure import identify_drive, random_drive_robot
from vgt7sim.errors import DivergenceError
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.hardware import Drive
from vgt7sim.studies.execution import run_pool, usable_workers

PROFILE = "industrial"


def _dob_hw(plant, hw, model, told, seed: int) -> dict:
    spec = RunSpec(case=2, controller="dob-hw", forces=True, hardware=hw, controller_hardware=told, seed=seed,
                   plant_params=plant, model_params=model)
    try:
        s = summarize(run(spec))
    except DivergenceError as exc:
        return {"seed": seed, "diverged_at_s": exc.time}
    return {"seed": seed, "max_um": s["max_error_mm"] * 1e3, "rms_um": s["rms_error_mm"] * 1e3}


def one_robot(robot: int, seeds: list[int]) -> dict:
    plant, hw, truth = random_drive_robot(np.random.default_rng(robot), hardware=PROFILE)
    ident = identify_drive(plant, hw, seed=robot, truth=truth)
    errors = {k: v.tolist() for k, v in ident.errors().items()}
    profile = load_hardware(PROFILE)
    known = profile.with_part(None, hw.find(Drive))
    identified = profile.with_part(None, ident.drive())
    runs = {"known": [_dob_hw(plant, hw, plant, known, s) for s in seeds],
            "identified": [_dob_hw(plant, hw, ident.params, identified, s) for s in seeds],
            "unknown": [_dob_hw(plant, hw, None, profile, seeds[0])]}
    return {"robot": robot, "truth": {k: np.asarray(v).tolist() for k, v in truth.items()}, "errors": errors,
            "identify_wall_s": ident.wall_s, "condition_number": ident.fit.condition_number, "runs": runs}


def worst(rs: list[dict]) -> tuple[float, float] | None:
    if any("diverged_at_s" in r for r in rs):
        return None
    return max(r["max_um"] for r in rs), max(r["rms_um"] for r in rs)


def table(rows: list[dict]) -> str:
    inertia = np.abs([r["errors"]["inertia"] for r in rows])  # (robots, 7)
    coulomb = np.abs([r["errors"]["coulomb"] for r in rows])
    viscous = np.abs([r["errors"]["viscous"] for r in rows])
    payload = np.abs([r["errors"]["payload_mass"][0] for r in rows])
    walls = [r["identify_wall_s"] for r in rows]
    lines = [f"{len(rows)} robots under {PROFILE} (drives and payload drawn at random); one 20 s excitation each", "",
             "| estimate | median abs error | 90th percentile | worst |", "|---|---:|---:|---:|"]
    for name, e, unit in (("reflected inertia, legs", inertia[:, :6], "%"), ("reflected inertia, twist",
                          inertia[:, 6], "%"), ("dry friction, legs", coulomb[:, :6], "%"),
                          ("dry friction, twist", coulomb[:, 6], "%")):
        lines.append(f"| {name} | {100 * np.median(e):.2f} {unit} | {100 * np.percentile(e, 90):.2f} {unit} | "
                     f"{100 * np.max(e):.2f} {unit} |")
    lines.append(f"| viscous friction, legs | {np.median(viscous[:, :6]):.3f} N s/m | "
                 f"{np.percentile(viscous[:, :6], 90):.3f} N s/m | {np.max(viscous[:, :6]):.3f} N s/m |")
    lines.append(f"| payload mass | {1e3 * np.median(payload):.2f} g | {1e3 * np.percentile(payload, 90):.2f} g | "
                 f"{1e3 * np.max(payload):.2f} g |")
    lines += ["", f"identification wall time per robot: median {np.median(walls):.1f} s, worst {max(walls):.1f} s", "",
              "| robot | leg inertia [kg] | dob-hw known max / RMS [um] | identified max / RMS [um] | ratio max / RMS "
              "| unknown (seed 0) |", "|---:|---|---:|---:|---:|---|"]
    ratios = []
    for r in rows:
        k, i = worst(r["runs"]["known"]), worst(r["runs"]["identified"])
        u = r["runs"]["unknown"][0]
        unk = f"diverged at {u['diverged_at_s']:.2f} s" if "diverged_at_s" in u else f"{u['max_um']:.1f} / {u['rms_um']:.2f}"
        legs = ", ".join(f"{x:.1f}" for x in r["truth"]["inertia"][:6])
        if k is None or i is None:
            cells = ["diverged" if k is None else f"{k[0]:.1f} / {k[1]:.2f}",
                     "diverged" if i is None else f"{i[0]:.1f} / {i[1]:.2f}", "-"]
        else:
            ratios.append((i[0] / k[0], i[1] / k[1]))
            cells = [f"{k[0]:.1f} / {k[1]:.2f}", f"{i[0]:.1f} / {i[1]:.2f}", f"{i[0] / k[0]:.3f} / {i[1] / k[1]:.3f}"]
        lines.append(f"| {r['robot']} | {legs} | " + " | ".join(cells) + f" | {unk} |")
    if ratios:
        a = np.array(ratios)
        lines += ["", f"identified / known, worst over robots: max {a[:, 0].max():.3f}, RMS {a[:, 1].max():.3f}; "
                      f"median: max {np.median(a[:, 0]):.3f}, RMS {np.median(a[:, 1]):.3f}"]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, default=30)
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/identify_study")
    a = ap.parse_args()
    lo, _, hi = a.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    out = Path(a.out)
    path = out / "identify_study.json"
    done: dict[int, dict] = {}
    if path.exists():
        for r in json.loads(path.read_text())["rows"]:  # a robot run on these seeds or more is kept, on these
            if set(seeds) <= set(r.get("seeds", ())):
                r["runs"] = {k: [x for x in v if x["seed"] in seeds] for k, v in r["runs"].items()}
                done[r["robot"]] = {**r, "seeds": seeds}
    todo = [(r, seeds) for r in range(a.robots) if r not in done]
    start = time.perf_counter()
    meta = {"seeds": seeds, "profile": PROFILE, "machine": platform.machine(), "processor": platform.processor(),
            "python": platform.python_version()}

    def save() -> None:
        rows = [done[k] for k in sorted(done)]
        atomic_write_json(path, {"meta": {**meta, "wall_s": time.perf_counter() - start}, "rows": rows})

    def finished(i: int, row: dict) -> None:
        done[row["robot"]] = {**row, "seeds": seeds}
        save()
        print(f"[{len(done)}/{a.robots}] robot {row['robot']}: inertia errors "
              f"{np.round(np.array(row['errors']['inertia']) * 100, 2).tolist()} %, {row['identify_wall_s']:.1f} s",
              file=sys.stderr, flush=True)

    if todo:
        run_pool(one_robot, todo, workers=usable_workers(a.workers), on_result=finished)
    save()
    text = table([done[k] for k in sorted(done) if k < a.robots])
    atomic_write_text(out / "identify_study.md", text)
    print(text)
    print(f"{time.perf_counter() - start:.0f} s; wrote {out}/identify_study.{{json,md}}")


if __name__ == "__main__":
    main()
