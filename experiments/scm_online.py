"""SCM with forces made fast enough to run beside the loop: the prediction horizon, and the GA's latency.

    python experiments/scm_online.py [--part horizon|latency|both] [--seeds 0,1,2,3] [--workers 2]

* ``horizon``: Case 2 with forces under SCM with the GA's prediction horizon H = 64 (the paper-era default),
  32 and 16 periods, over seeds: RMS and max of the tip error with the seed-to-seed spread, and the GA's
  wall time per activation. A shorter horizon is cheaper; it is acceptable where the errors stay within the
  spread of the seeds.
* ``latency``: the same run with the GA's gains applied L = 0, 1, 2, 5, 10, 20 periods after the state they were
  chosen from (``--ga-latency``, as with the GA on its own core beside a 1 kHz loop), next to the GA's measured
  wall time: SCM is real-time on this machine at the smallest L with L periods >= one GA activation.

Writes ``scm_online.json`` and ``scm_online.md`` (atomically) under ``--out`` and prints the tables.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from vgt7sim import RunSpec, run
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.kernels import warm_up
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.metrics import summarize
from vgt7sim.tasks.cases import case_study

LATENCIES = (0, 1, 2, 5, 10, 20)
HORIZONS = (64, 32, 16)


def one_run(args: tuple[int, int, int]) -> dict:
    """One SCM run with forces: (seed, horizon, latency) -> its figures and the GA's timing."""
    seed, horizon, latency = args
    traj = plan(case_study(2).path, Params.nominal())
    r = run(RunSpec(case=2, controller="scm", forces=True, seed=seed,
                    controller_options={"horizon": horizon, "latency": latency}), plan=traj)
    s = summarize(r)
    ga = np.asarray(r.timing["ga_time"])
    ga = ga[ga > 0]
    return {"seed": seed, "horizon": horizon, "latency": latency, "rms_error_mm": s["rms_error_mm"],
            "max_error_mm": s["max_error_mm"], "max_leg_force_N": s["max_leg_force_N"],
            "activations": int(ga.size), "ga_median_ms": float(np.median(ga) * 1e3) if ga.size else 0.0,
            "ga_p99_ms": float(np.percentile(ga, 99) * 1e3) if ga.size else 0.0, "wall_s": float(r.timing["wall_s"])}


def _mean_std(rows: list[dict], key: str) -> str:
    v = np.array([r[key] for r in rows])
    return f"{v.mean():.4f} +- {v.std(ddof=1):.4f}" if v.size > 1 else f"{v.mean():.4f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=["horizon", "latency", "both"], default="both")
    ap.add_argument("--seeds", default="0,1,2,3")
    ap.add_argument("--horizon", type=int, default=None, help="horizon of the latency part (default: SCM's)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/scm_online")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    horizon = args.horizon or RunSpec(case=2, controller="scm").horizon
    jobs = []
    if args.part in ("horizon", "both"):
        jobs += [(s, h, 0) for h in HORIZONS for s in seeds]
    if args.part in ("latency", "both"):
        jobs += [(s, horizon, L) for L in LATENCIES for s in seeds if (s, horizon, L) not in jobs]
    warm_up(notify=print)
    with ProcessPoolExecutor(args.workers) as pool:
        rows = []
        for r in pool.map(one_run, jobs):
            rows.append(r)
            print(f"seed {r['seed']} H {r['horizon']} L {r['latency']}: RMS {r['rms_error_mm']:.4f} mm, max "
                  f"{r['max_error_mm']:.4f} mm, GA {r['ga_median_ms']:.2f} ms x {r['activations']}, "
                  f"run {r['wall_s']:.1f} s", flush=True)
    lines = [f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; {args.workers} runs at a "
             f"time. Case 2 with forces, SCM, seeds {args.seeds}.", ""]
    if args.part in ("horizon", "both"):
        lines += ["| horizon [periods] | RMS [mm] mean +- std | max [mm] mean +- std | GA per activation, median [ms] "
                  "| run wall [s] |", "|---:|---|---|---:|---:|"]
        for h in HORIZONS:
            sel = [r for r in rows if r["horizon"] == h and r["latency"] == 0]
            lines.append(f"| {h} | {_mean_std(sel, 'rms_error_mm')} | {_mean_std(sel, 'max_error_mm')} | "
                         f"{np.median([r['ga_median_ms'] for r in sel]):.2f} | {np.mean([r['wall_s'] for r in sel]):.1f} |")
        lines.append("")
    if args.part in ("latency", "both"):
        ga_ms = float(np.median([r["ga_median_ms"] for r in rows if r["horizon"] == horizon]))
        p99 = float(np.median([r["ga_p99_ms"] for r in rows if r["horizon"] == horizon]))
        need = math.ceil(p99)  # periods of 1 ms
        lines += [f"GA latency, horizon {horizon}: one activation takes {ga_ms:.2f} ms (median; 99th percentile "
                  f"{p99:.2f} ms), so beside a 1 kHz loop its gains arrive {need} period(s) late at the 99th "
                  "percentile.", "",
                  "| latency L [periods] | RMS [mm] mean +- std | max [mm] mean +- std | max leg force [N] | "
                  "real-time here |", "|---:|---|---|---:|---|"]
        for L in LATENCIES:
            sel = [r for r in rows if r["horizon"] == horizon and r["latency"] == L]
            lines.append(f"| {L} | {_mean_std(sel, 'rms_error_mm')} | {_mean_std(sel, 'max_error_mm')} | "
                         f"{np.mean([r['max_leg_force_N'] for r in sel]):.0f} | {'yes' if L >= need else 'no'} |")
    text = "\n".join(lines)
    print(text)
    out = Path(args.out)
    atomic_write_text(out / "scm_online.md", text + "\n")
    atomic_write_json(out / "scm_online.json", {"rows": rows, "seeds": seeds, "horizon": horizon})


if __name__ == "__main__":
    main()
