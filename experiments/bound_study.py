"""How close a controller with margins comes to the minimum-variance bound: Case 2 with forces under `industrial`
and `budget`.

1. **The bound against the force a controller spends** (:func:`vgt7sim.analysis.bound.bound` with ``force_budget``):
   the least RMS tip error of any controller whose force varies by at most that much (RMS, per leg) about its
   nominal. The bound of the table (``vgt7sim analyze --bound``) allows each leg its limit plus its nominal force.
   And the bound of a plant without the legs' viscous friction: what a controller that cancels the friction, as
   every shipped one does (``F = M a + C``), works against.
2. **dob-hw and its options**, seeds 0-4: the worst RMS and largest error, RMS / bound, and the margins the
   analysis certifies on the design model (the 3.3 dB and 15 deg dob-hw keeps by default).

Writes ``results/bound_study/{bound_study.json, bound_study.md, bound_study.png}``. About 4 minutes on 2 cores::

    python experiments/bound_study.py [--seeds 0-4] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

from vgt7sim import Params, RunSpec, run, summarize
from vgt7sim.analysis.bound import bound
from vgt7sim.analysis.stability import analyze
from vgt7sim.errors import DivergenceError
from vgt7sim.files import atomic_write_text
from vgt7sim.studies.execution import run_pool, usable_workers

OUT = Path("results/bound_study")
PROFILES = ("industrial", "budget")
BUDGETS_N = (5.0, 10.0, 20.0, 50.0, 100.0)
#: dob-hw's variants: label -> options.
VARIANTS = {
    "dob-hw": {},
    "dob-hw, disturbance_drift=5": {"disturbance_drift": 5.0},
    "dob-hw, 80 Hz": {"natural_frequency_hz": 80.0},
    "dob-hw, 80 Hz, disturbance_drift=5": {"natural_frequency_hz": 80.0, "disturbance_drift": 5.0},
}


def one(label: str, profile: str, seed: int) -> dict:
    spec = RunSpec(case=2, controller="dob-hw", hardware=profile, forces=True, seed=seed,
                   controller_options=VARIANTS[label])
    row = {"variant": label, "hardware": profile, "seed": seed}
    try:
        s = summarize(run(spec))
    except DivergenceError as exc:
        return {**row, "diverged_at_s": exc.time}
    return {**row, "diverged_at_s": None, "rms_um": s["rms_error_mm"] * 1e3, "max_um": s["max_error_mm"] * 1e3,
            "clip_fraction": s["hardware"].get("command_clip_fraction_any")}


def figure(data: dict, path: Path) -> Path:
    """The bound against the force spent, with dob-hw's variants at their RMS (worst of the seeds), per profile."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PROFILES), figsize=(10, 4), sharey=False)
    for ax, hw in zip(axes, PROFILES, strict=True):
        xs = [float(k) for k in data["curve"][hw]]
        ys = [data["curve"][hw][k] for k in data["curve"][hw]]
        ax.plot(xs, ys, "k.-", label="bound, force spent at most x")
        ax.axhline(data["bounds"][hw], color="k", ls=":", label="bound, limit + nominal")
        ax.axhline(1.2 * data["bounds"][hw], color="0.5", ls="--", label="1.2 x bound")
        for i, label in enumerate(VARIANTS):
            ok = [r["rms_um"] for r in data["rows"] if (r["variant"], r["hardware"]) == (label, hw)
                  and r["diverged_at_s"] is None]
            if ok:
                ax.axhline(max(ok), color=f"C{i}", lw=1.2, label=f"{label}: {max(ok):.2f} um")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("RMS force variation per leg [N]")
        ax.set_ylabel("RMS tip error [um]")
        ax.set_title(f"Case 2 with forces, {hw}")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _range(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--figure-only", action="store_true", help="redraw the figure from the study's JSON")
    args = ap.parse_args()
    out = Path(args.out)
    if args.figure_only:
        print(f"wrote {figure(json.loads((out / 'bound_study.json').read_text()), out / 'bound_study.png')}")
        return 0
    start = time.perf_counter()
    bounds, curve, margins, frictionless = {}, {}, {}, {}
    for hw in PROFILES:
        spec = RunSpec(case=2, controller="dob-hw", hardware=hw, forces=True)
        bounds[hw] = bound(spec).rms_um
        frictionless[hw] = bound(dataclasses.replace(
            spec, plant_params=dataclasses.replace(Params.nominal(), friction=0.0))).rms_um
        curve[hw] = {f"{n:g}": bound(spec, force_budget=[n] * 6 + [n / 10.0]).rms_um for n in BUDGETS_N}
        print(f"bound {hw}: {bounds[hw]:.2f} um ({frictionless[hw]:.2f} without the legs' friction); by force budget "
              f"{curve[hw]}", flush=True)
        for label, opts in VARIANTS.items():
            report = analyze(RunSpec(case=2, controller="dob-hw", hardware=hw, controller_options=opts))
            margins[f"{label}/{hw}"] = {"gain_margin_db": report.gain_margin_db,
                                        "phase_margin_deg": report.phase_margin_deg,
                                        "coupled_radius": report.critical[0]}
    payloads = [(label, hw, s) for label in VARIANTS for hw in PROFILES for s in _range(args.seeds)]
    rows: list[dict] = []

    def done(_i: int, row: dict) -> None:
        rows.append(row)
        what = "diverged" if row["diverged_at_s"] is not None else f"RMS {row['rms_um']:.2f} um, max {row['max_um']:.1f}"
        print(f"[{len(rows)}/{len(payloads)}] {row['variant']} {row['hardware']} seed {row['seed']}: {what}", flush=True)

    run_pool(one, payloads, workers=usable_workers(args.workers), on_result=done)
    lines = ["| controller | hardware | diverged | RMS [um] | RMS / bound | max [um] | command clipped | gain margin "
             "[dB] | phase margin [deg] | coupled radius |", "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for label in VARIANTS:
        for hw in PROFILES:
            group = [r for r in rows if (r["variant"], r["hardware"]) == (label, hw)]
            ok = [r for r in group if r["diverged_at_s"] is None]
            m = margins[f"{label}/{hw}"]
            rms = max((r["rms_um"] for r in ok), default=float("nan"))
            lines.append(f"| {label} | {hw} | {len(group) - len(ok)}/{len(group)} | {rms:.2f} | {rms / bounds[hw]:.2f} | "
                         f"{max((r['max_um'] for r in ok), default=float('nan')):.1f} | "
                         f"{100 * max((r['clip_fraction'] or 0.0 for r in ok), default=0.0):.1f} % | "
                         f"{m['gain_margin_db']:.2f} | {m['phase_margin_deg']:.1f} | {m['coupled_radius']:.4f} |")
    curve_lines = ["| RMS force budget per leg [N] | " + " | ".join(f"{n:g}" for n in BUDGETS_N) + " | limit + nominal |",
                   "|---|" + "---:|" * (len(BUDGETS_N) + 1)]
    curve_lines += [f"| bound under {hw} [um] | " + " | ".join(f"{curve[hw][f'{n:g}']:.2f}" for n in BUDGETS_N)
                    + f" | {bounds[hw]:.2f} (without the legs' friction: {frictionless[hw]:.2f}) |" for hw in PROFILES]
    md = "\n".join([*curve_lines, "", *lines])
    out.mkdir(parents=True, exist_ok=True)
    meta = {"wall_s": time.perf_counter() - start, "machine": platform.processor() or platform.machine(),
            "python": sys.version.split()[0]}
    atomic_write_text(out / "bound_study.json", json.dumps({"meta": meta, "bounds": bounds, "curve": curve,
                                                            "frictionless": frictionless,
                                                            "margins": margins, "rows": rows}, indent=1) + "\n")
    atomic_write_text(out / "bound_study.md", md + "\n")
    figure({"bounds": bounds, "curve": curve, "rows": rows}, out / "bound_study.png")
    print()
    print(md)
    print(f"\n{meta['wall_s']:.0f} s on {meta['machine']}; wrote {out}/bound_study.{{json,md}}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
