"""The feasibility report against the runs: on every plan (Case 1, Case 2 with forces and its force-optimal plan,
drilling, hard bone with its feed plan, hard bone at a constant feed and at the feed ``--strict`` names, a path
whose timing is fitted to the drives, without and with Case 2's forces) under each
limited profile, the report's verdict beside what the runs did (seeds 0-4, dob-hw): how often the plant's limit bound
and whether a run diverged. A plan called feasible must bind in under 1 % of periods in every seed; one called
beyond the hardware must bind (1 % or more, in some seed) or diverge; one short of headroom (its forces fit, not
its margin) makes no claim, and what its runs did is shown.

    python experiments/feasibility_study.py [--out results/feasibility] [--seeds 5] [--workers 2]

Writes ``feasibility.json`` and ``feasibility.md`` in ``--out`` (each finished run kept: a second call goes on).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

from vgt7sim.errors import DivergenceError, FeasibilityError
from vgt7sim.files import atomic_write_text, check_writable_dir
from vgt7sim.sim.feasibility import check_plan
from vgt7sim.sim.metrics import summarize
from vgt7sim.sim.run import plan_run, run
from vgt7sim.sim.spec import RunSpec
from vgt7sim.tasks.registry import run_task

PROFILES = ("industrial", "budget", "industrial-drive", "budget-drive")
CONSTANT = "examples/tasks/hard_bone_constant.toml"
FITTED = "examples/paths/fit_to_drives.toml"
#: the plan at the feed `run --strict` names for the constant-feed hard bone under budget (0.5 of its feed)
FIT_SHARE = 0.5


def plans() -> list[tuple[str, dict]]:
    constant = run_task(case=2, path=None, task=CONSTANT)
    fit = replace(constant.slower(FIT_SHARE), name="hard_bone_constant_fit")
    return [("case 1", {"case": 1}), ("case 2", {"case": 2, "forces": True}),
            ("case 2 force-optimal", {"case": 2, "forces": True, "redundancy": "forces"}),
            ("drilling", {"task": "drilling", "forces": True}), ("hard bone", {"task": "hard_bone", "forces": True}),
            ("hard bone, constant feed", {"task": CONSTANT, "forces": True}),
            (f"hard bone, {FIT_SHARE:.0%} feed", {"task": fit, "forces": True}),
            ("path, timing fitted", {"case": 1, "path": FITTED}), ("path, timing fitted, forces",
                                                                   {"case": 2, "path": FITTED, "forces": True})]


def one(name: str, fields: dict, hw: str, seeds: list[int]) -> list[dict]:
    """The plan of ``name`` under ``hw``, checked, and run once per seed."""
    spec = RunSpec(controller="dob-hw", hardware=hw, **fields)
    try:
        plan = plan_run(spec)
    except FeasibilityError as exc:  # a timing fitted to the drives: none keeps the headroom
        return [{"plan": name, "hardware": hw, "seed": seed, "feasible": False, "verdict": "no timing fits",
                 "least_headroom": None, "why": str(exc), "diverged": None, "limit_fraction": None} for seed in seeds]
    report = check_plan(spec, plan).summary()
    out = []
    for seed in seeds:
        row = {"plan": name, "hardware": hw, "seed": seed, "feasible": report["feasible"], "verdict": report["verdict"],
               "least_headroom": report.get("least_headroom"), "why": report.get("why")}
        try:
            r = run(replace(spec, seed=seed), plan=plan)
        except DivergenceError as exc:
            out.append({**row, "diverged": str(exc), "limit_fraction": None})
            continue
        s = summarize(r)
        tm = s.get("task_metrics") or {}
        out.append({**row, "diverged": None, "limit_fraction": s["hardware"].get("limit_fraction_any"),
                    "clip_fraction": s["hardware"].get("command_clip_fraction_any"), "max_um": s["max_error_mm"] * 1e3,
                    "rms_um": s["rms_error_mm"] * 1e3, **{k: tm.get(k) for k in (
                        "plunge_um", "lateral_um", "detection_latency_ms", "past_breakthrough_um", "plan_time_ratio",
                        "feed_time_ratio", "ended_s")}})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/feasibility")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    out = check_writable_dir(Path(args.out))
    done_file = out / "runs.json"
    done = json.loads(done_file.read_text()) if done_file.exists() else []
    have = {(d["plan"], d["hardware"], d["seed"]) for d in done}
    jobs = [(n, f, hw, [s for s in range(args.seeds) if (n, hw, s) not in have]) for n, f in plans() for hw in PROFILES]
    jobs = [j for j in jobs if j[3]]
    start = time.time()
    with ProcessPoolExecutor(args.workers) as pool:
        futures = {pool.submit(one, *j): j for j in jobs}
        for i, fut in enumerate(as_completed(futures)):
            done.extend(fut.result())
            atomic_write_text(done_file, json.dumps(done, indent=1))
            n, _, hw, _ = futures[fut]
            print(f"[{i + 1}/{len(jobs)}] {n} under {hw}: {time.time() - start:.0f} s", flush=True)
    rows, agree = [], True
    lines = ["| plan | hardware | report | least headroom [N, N m] | plant's limit bound, worst seed [%] | diverged "
             "(seeds) | max / RMS error, worst seed [um] | verdict holds |", "|---|---|---|---:|---:|---:|---:|---|"]
    for n, _ in plans():
        for hw in PROFILES:
            rs = [d for d in done if d["plan"] == n and d["hardware"] == hw]
            if not rs:
                continue
            if rs[0]["verdict"] == "no timing fits":
                rows.append({"plan": n, "hardware": hw, "feasible": False, "verdict": "no timing fits", "holds": None})
                lines.append(f"| {n} | {hw} | no timing fits (refused before the run) | - | - | - | - | - |")
                continue
            lim = max((d["limit_fraction"] or 0.0) for d in rs)
            div = sum(d["diverged"] is not None for d in rs)
            feasible, verdict = rs[0]["feasible"], rs[0]["verdict"]
            holds = ((lim < 0.01 and div == 0) if feasible else (lim >= 0.01 or div > 0)
                     if verdict == "beyond the hardware" else None)  # short of headroom: what it did, reported
            agree &= holds is not False
            ok = [d for d in rs if d["diverged"] is None]
            err = (f"{max(d['max_um'] for d in ok):.1f} / {max(d['rms_um'] for d in ok):.2f}" if ok else "-")
            worst = {f"{k}_worst": max(d[k] for d in ok) for k in ("max_um", "rms_um", "clip_fraction", "plunge_um",
                                                                    "lateral_um",
                                                                    "detection_latency_ms", "past_breakthrough_um",
                                                                    "plan_time_ratio", "feed_time_ratio")
                     if ok and all(d.get(k) is not None for d in ok)}
            rows.append({"plan": n, "hardware": hw, "feasible": feasible, "verdict": verdict, "limit_fraction_worst": lim,
                         "diverged": div, "holds": holds, "least_headroom": rs[0]["least_headroom"], **worst})
            lines.append(f"| {n} | {hw} | {verdict} | {rs[0]['least_headroom']:.1f} | "
                         f"{lim * 100:.2f} | {div}/{len(rs)} | {err} | "
                         f"{'-' if holds is None else 'yes' if holds else '**no**'} |")
    text = (f"Feasibility report against the runs (dob-hw, seeds 0-{args.seeds - 1}; rule: 3 sigma and a 10 % "
            f"reserve); {sum(r['holds'] is True for r in rows)} of {sum(r['holds'] is not None for r in rows)} "
            f"verdicts of feasible or beyond hold (short of headroom: what the runs did, no claim). Machine: "
            f"{platform.processor() or platform.machine()}.\n\n" + "\n".join(lines) + "\n")
    atomic_write_text(out / "feasibility.md", text)
    atomic_write_text(out / "feasibility.json", json.dumps({"rows": rows, "all_hold": agree}, indent=1))
    print(text)


if __name__ == "__main__":
    main()
