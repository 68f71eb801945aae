"""The stability boundary in the believed / true drive inertia: the analysis (``vgt7sim analyze``: the plant's
acceleration per commanded acceleration ``M_plant^-1 M_model``, coupled through the legs' and the drives' viscous
friction) against runs.

The robot: the drive of the ``industrial-drive`` profile (2.05 kg reflected on each leg, 10 N dry friction) behind
``ideal`` or ``industrial`` without its force limit (the analysis leaves limits out: a limit caps an unstable mode's
growth without removing it, as in ``experiments/stability_check.py``). The controller is told the
drive with the legs' inertia scaled by the ratio (0: no drive; the twist's known, as the ``drive_inertia`` factor
keeps it). Case 2 with forces, seed 0, 4 s: a run is unstable when it
diverges. For each controller and hardware the boundaries in the ratio where the coupled loop's spectral radius
crosses 1 (bisection), and where dob-hw's design margins (3.3 dB, 15 deg) hold.

Writes ``results/drive_stability/{drive_stability.json, drive_stability.md}``. About 3 minutes on 2 cores::

    python experiments/drive_stability.py [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

from vgt7sim import RunSpec, load_hardware, run, summarize
from vgt7sim.analysis.stability import analyze
from vgt7sim.control.hdob import MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG
from vgt7sim.errors import DivergenceError
from vgt7sim.files import atomic_write_json, atomic_write_text
from vgt7sim.hardware import Drive, ForceLimit
from vgt7sim.studies.execution import run_pool, usable_workers

DRIVE_PROFILE = "industrial-drive"
RATIOS = (0.0, 0.25, 0.5, 0.7, 1.0, 1.3, 1.6, 2.0, 3.0)
CONTROLLERS = ("cfc", "dob", "dob-hw")
HARDWARE = ("ideal", "industrial")


def profiles(hardware: str, ratio: float):
    """(the robot's hardware, what its controller is told)."""
    drive = load_hardware(DRIVE_PROFILE).find(Drive)
    base = load_hardware(hardware)
    limit = base.find(ForceLimit)
    if limit is not None:
        base = base.without(limit)
    scale = np.array([ratio] * 6 + [1.0])  # the legs' inertia believed off, the twist's known (the drive_inertia factor)
    told = base if ratio == 0 else base.with_part(None, Drive(reflected_inertia=drive.reflected_inertia * scale,
                                                              viscous=drive.viscous, coulomb=drive.coulomb))
    return base.with_part(None, drive), told


def spec(hardware: str, controller: str, ratio: float) -> RunSpec:
    plant, told = profiles(hardware, ratio)
    return RunSpec(case=2, controller=controller, forces=True, hardware=plant, controller_hardware=told, seed=0)


def line(result, hz: float) -> float:
    """The largest amplitude [m] of any leg's tracking error at a frequency within 10 % of ``hz``, over the run's
    second half (a mode's line in the spectrum)."""
    e = result.series["q"][:, :6] - result.series["q_des"][:, :6]
    e = e[len(e) // 2:] - e[len(e) // 2:].mean(axis=0)
    f = np.fft.rfftfreq(len(e), 1e-3)
    band = (f >= 0.9 * hz) & (f <= min(1.1 * hz, 500.0))
    return float((np.abs(np.fft.rfft(e, axis=0))[band] * 2 / len(e)).max())


def one(hardware: str, controller: str, ratio: float) -> dict:
    s = spec(hardware, controller, ratio)
    report = analyze(s)
    radius = max(v[0] for v in report.coupled.values())
    critical = max(report.coupled.values())[1]
    gm = report.gain_margin_db
    pm = report.phase_margin_deg
    out = {"hardware": hardware, "controller": controller, "ratio": ratio, "predicted_stable": bool(report.stable),
           "radius": radius, "gain_margin_db": gm, "phase_margin_deg": pm}
    try:
        result = run(s)
        summ = summarize(result)
        out.update(diverged=False, max_um=summ["max_error_mm"] * 1e3, rms_um=summ["rms_error_mm"] * 1e3)
    except DivergenceError as exc:
        out.update(diverged=True, diverged_at_s=exc.time)
        return out
    if not report.stable:  # a mode the analysis calls growing, in a run that finished: is it there, held?
        reference = run(spec(hardware, controller, 1.0))
        out.update(critical_hz=critical, line_um=line(result, critical) * 1e6,
                   line_told_truth_um=line(reference, critical) * 1e6)
    return out


def boundary(hardware: str, controller: str, lo: float, hi: float, test, steps: int = 12) -> float:
    """The ratio in [lo, hi] where ``test(report)`` changes (bisection), assuming it changes once."""
    a, b = lo, hi
    fa = test(analyze(spec(hardware, controller, a)))
    for _ in range(steps):
        m = 0.5 * (a + b)
        if test(analyze(spec(hardware, controller, m))) == fa:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def bands(hardware: str, controller: str, rows: list[dict]) -> dict:
    """Where the analysis calls the loop stable (and, dob-hw, keeps its margins), around the ratio 1."""
    def stable(r):
        return bool(r.stable)

    def kept(r):
        return r.gain_margin_db >= MIN_GAIN_MARGIN_DB and \
            r.phase_margin_deg >= MIN_PHASE_MARGIN_DEG

    out = {}
    grid = [1e-3, *RATIOS[1:], 5.0]
    for name, test in (("stable", stable), ("margins", kept)):
        ok = [test(analyze(spec(hardware, controller, r))) for r in grid]
        one = grid.index(1.0)
        if not ok[one]:
            out[name] = None
            continue
        below = [i for i in range(one) if not ok[i]]  # the bracket of the nearest change on each side of 1
        above = [i for i in range(one + 1, len(grid)) if not ok[i]]
        low = 0.0 if not below else boundary(hardware, controller, grid[below[-1]], grid[below[-1] + 1], test)
        high = float("inf") if not above else boundary(hardware, controller, grid[above[0] - 1], grid[above[0]], test)
        out[name] = (low, high)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/drive_stability")
    a = ap.parse_args()
    start = time.perf_counter()
    jobs = [(h, c, r) for h in HARDWARE for c in CONTROLLERS for r in RATIOS]
    rows: list[dict] = [None] * len(jobs)  # type: ignore[list-item]

    def done(i: int, row: dict) -> None:
        rows[i] = row
        print(f"[{sum(r is not None for r in rows)}/{len(jobs)}] {row}", file=sys.stderr, flush=True)

    run_pool(one, jobs, workers=usable_workers(a.workers), on_result=done)
    agree = sum(r["predicted_stable"] == (not r["diverged"]) for r in rows)
    lines = [f"Believed / true drive inertia ({DRIVE_PROFILE}'s drive, force limit removed; Case 2 with forces, "
             f"seed 0): the analysis agrees with {agree} of {len(rows)} runs", "",
             "| hardware | controller | " + " | ".join(f"{r:g}" for r in RATIOS) + " |",
             "|---|---|" + "---|" * len(RATIOS)]
    for h in HARDWARE:
        for c in CONTROLLERS:
            cells = []
            for r in RATIOS:
                row = next(x for x in rows if (x["hardware"], x["controller"], x["ratio"]) == (h, c, r))
                ran = f"div {row['diverged_at_s']:.2f} s" if row["diverged"] else f"{row['max_um']:.0f} um"
                mark = "" if row["predicted_stable"] == (not row["diverged"]) else " **disagree**"
                if "line_um" in row:
                    mark = (f" (held: a {row['line_um']:.2g} um line at {row['critical_hz']:.0f} Hz, "
                            f"{row['line_um'] / row['line_told_truth_um']:.0f}x the truth's){mark}")
                cells.append(f"{'S' if row['predicted_stable'] else 'U'} {row['radius']:.3f} / {ran}{mark}")
            lines.append(f"| {h} | {c} | " + " | ".join(cells) + " |")
    lines += ["", "Cells: the analysis' verdict (S stable, U unstable) and coupled spectral radius / the run's max "
              "error or its divergence; where a run called unstable finished, the largest line of the legs' error "
              "within 10 % of the predicted critical frequency (second half of the run), against the same "
              "controller told the true inertia.", "", "| hardware | controller | stable for ratios in | dob-hw's margins "
              f"({MIN_GAIN_MARGIN_DB} dB, {MIN_PHASE_MARGIN_DEG:g} deg) for ratios in |", "|---|---|---|---|"]
    found = {}
    for h in HARDWARE:
        for c in CONTROLLERS:
            b = bands(h, c, rows)
            found[f"{h}/{c}"] = b
            cell = [("never at ratio 1" if b[k] is None else f"[{b[k][0]:.3f}, {b[k][1]:.3f}]") for k in ("stable",
                                                                                                            "margins")]
            lines.append(f"| {h} | {c} | {cell[0]} | {cell[1]} |")
    meta = {"machine": platform.machine(), "processor": platform.processor(), "wall_s": time.perf_counter() - start}
    out = Path(a.out)
    atomic_write_json(out / "drive_stability.json", {"meta": meta, "rows": rows, "bands": found, "agree": agree})
    text = "\n".join(lines) + "\n"
    atomic_write_text(out / "drive_stability.md", text)
    print(text)
    print(f"{meta['wall_s']:.0f} s; wrote {out}/drive_stability.{{json,md}}")


if __name__ == "__main__":
    main()
