"""What the margin rule costs: dob-hw on Case 2 with forces under ``industrial`` and ``budget``, designed to its own
rule (3.3 dB, 15 deg) and to the motion-control convention (peak sensitivity <= 2: 6 dB, 29 deg), seeds 0-4: the
worst max and RMS error, how often the command sat at its limit, the legs' force spent beyond the plan's, and the
margins ``vgt7sim analyze`` certifies.

    python experiments/margin_rules.py [--out results/margin_rules] [--seeds 5] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import platform
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from vgt7sim import RunSpec
from vgt7sim.analysis.stability import analyze
from vgt7sim.files import atomic_write_text, check_writable_dir
from vgt7sim.sim.metrics import summarize
from vgt7sim.sim.run import run

PROFILES = ("industrial", "budget")
RULES = ("dob-hw", "convention")


def _spec(hw: str, rule: str, seed: int = 0) -> RunSpec:
    return RunSpec(case=2, forces=True, controller="dob-hw", hardware=hw, seed=seed,
                   controller_options={"margins": rule})


def one(args: tuple[str, str, int]) -> dict:
    hw, rule, seed = args
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the convention's warning on budget's twist: reported by analyze below
        s = summarize(run(_spec(hw, rule, seed)))
    return {"hardware": hw, "rule": rule, "seed": seed, "max_um": s["max_error_mm"] * 1e3,
            "rms_um": s["rms_error_mm"] * 1e3, "clip": s["hardware"].get("command_clip_fraction_any"),
            "spent_N": s["rms_leg_force_spent_N"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/margin_rules")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    out = check_writable_dir(Path(args.out))
    jobs = [(hw, rule, s) for hw in PROFILES for rule in RULES for s in range(args.seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, jobs))
    table = {}
    lines = ["| hardware | rule | Ms (worst joint) | gain / phase margin [dB, deg] | max / RMS error, worst seed [um] | "
             "command at its limit, worst seed [%] | leg force spent, RMS [N] |", "|---|---|---:|---|---:|---:|---:|"]
    for hw in PROFILES:
        for rule in RULES:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rep = analyze(_spec(hw, rule))
            rs = [r for r in rows if r["hardware"] == hw and r["rule"] == rule]
            gm = rep.gain_margin_db
            pm = rep.phase_margin_deg
            entry = {"max_um": max(r["max_um"] for r in rs), "rms_um": max(r["rms_um"] for r in rs),
                     "clip": max(r["clip"] for r in rs), "spent_N": max(r["spent_N"] for r in rs),
                     "ms": rep.peak_sensitivity, "gm_db": gm, "pm_deg": pm, "convention": rep.meets_convention}
            table[f"{hw}/{rule}"] = entry
            lines.append(f"| {hw} | {rule} | {entry['ms']:.2f} | {gm:.1f} / {pm:.1f} | {entry['max_um']:.1f} / "
                         f"{entry['rms_um']:.2f} | {entry['clip'] * 100:.1f} | {entry['spent_N']:.2f} |")
    machine = platform.processor() or platform.machine()
    text = (f"dob-hw on Case 2 with forces by margin rule, seeds 0-{args.seeds - 1} ({machine})\n\n"
            + "\n".join(lines) + "\n")
    atomic_write_text(out / "margin_rules.md", text)
    atomic_write_text(out / "margin_rules.json", json.dumps({"rows": rows, "table": table}, indent=1))
    print(text)


if __name__ == "__main__":
    main()
