"""The linear stability analysis against simulation: a grid of controllers, gains and hardware, from stable to
unstable, each predicted by ``vgt7sim.analysis`` (the seven joints coupled through the legs' friction) and then run
in MuJoCo (Case 2 with its forces, 4 s): 36 combinations and two of dob-hw's faster designs.

A run counts as unstable when it diverges (MuJoCo's own warnings, a loop violation, a runaway tip or joint) within
the 4 s; stable when it finishes. For each unstable run the frequency of the growing oscillation is measured from
the error of the analysis's worst joint up to the divergence (its spectral peak, :func:`growth_frequency`), and
compared with the predicted critical mode.

Writes ``results/stability_check/{stability_check.csv, stability_check.json, stability_check.png}`` and prints a
table. About 2 minutes on 2 cores::

    python experiments/stability_check.py [--workers 2] [--quick]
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
from scipy.optimize import least_squares

from vgt7sim import ActuatorChain, ClosedLoop, ComputationDelay, Encoders, ForceLag, Hardware, RunSpec, plan_run
from vgt7sim.analysis.stability import analyze
from vgt7sim.control.dob import critical_gains
from vgt7sim.errors import DivergenceError
from vgt7sim.files import atomic_write_text
from vgt7sim.studies.execution import run_pool, usable_workers

OUT = Path("results/stability_check")

#: The hardware of the grid: (name, delay periods, lag bandwidth [Hz] or None, velocity estimate). No force limits:
#: the analysis leaves them out (a limit caps an unstable mode's growth without removing it).
HARDWARE = [
    ("ideal", 0, None, "true"),
    ("delay1", 1, None, "true"),
    ("delay2", 2, None, "true"),
    ("lag200", 0, 200.0, "true"),
    ("diff", 0, None, "difference"),
    ("diff+delay1+lag300", 1, 300.0, "difference"),
]
#: The controllers: (label, controller, options, CFC natural frequency [Hz] for its gains or None for the case's).
CONTROLLERS = [
    ("cfc 15 Hz", "cfc", {}, 15.0),
    ("cfc 40 Hz", "cfc", {}, 40.0),
    ("cfc 90 Hz", "cfc", {}, 90.0),
    ("dob", "dob", {}, None),
    ("dob 20 Hz / 25 Hz", "dob", {"natural_frequency_hz": 20.0, "bandwidth_hz": 25.0}, None),
    ("dob-hw", "dob-hw", {}, None),
]


#: Two more: dob-hw's faster designs under two periods of delay with a true velocity, which the joints alone call
#: stable and the coupled loop (the legs' friction, compensated with a stale velocity) unstable.
EXTRA = [(("dob-hw 60 Hz", "dob-hw", {"natural_frequency_hz": 60.0}, None), HARDWARE[2]),
         (("dob-hw 50 Hz", "dob-hw", {"natural_frequency_hz": 50.0}, None), HARDWARE[2])]


def hardware(name: str, delay: int, lag: float | None, velocity: str) -> Hardware:
    parts = ([ComputationDelay(delay)] if delay else []) + ([ForceLag(lag)] if lag else [])
    sensor = Encoders(velocity=velocity)
    return Hardware(name=name.replace("+", "_"), sensor=sensor,
                    actuator=ActuatorChain(tuple(parts)) if parts else ActuatorChain(()))


def spec_of(ctl: tuple, hw: tuple, duration: float) -> RunSpec:
    _label, name, options, fn = ctl
    gains = {} if fn is None else dict(zip(("kp", "kv"), critical_gains(fn), strict=True))
    return RunSpec(case=2, controller=name, controller_options=options, forces=True, hardware=hardware(*hw),
                   duration=duration, **gains)


#: The band in which the growing oscillation is looked for [Hz] (below it: the path's own slow error).
BAND_HZ = 20.0


def growth_frequency(x: np.ndarray, period: float) -> float:
    """The frequency [Hz] of the growing oscillation in ``x``: the spectral peak above :data:`BAND_HZ` of ``x``
    less its running mean over 9 periods (which takes the path's slow error out and keeps modes above about 50 Hz),
    the last third of a long record (where the growing mode dominates), Hann-windowed and zero-padded to 16384,
    then refined by a least-squares fit of a growing sinusoid (kept if within 30 % of the peak)."""
    smooth = np.convolve(x, np.ones(9) / 9, mode="same")
    hp = (x - smooth)[4:-4]
    tail = hp[len(hp) // 3:] if len(hp) > 90 else hp
    spectrum = np.abs(np.fft.rfft(tail * np.hanning(len(tail)), 16384))
    f = np.fft.rfftfreq(16384, period)
    band = f >= BAND_HZ
    guess = float(f[band][np.argmax(spectrum[band])])
    # refined by a fit of a growing sinusoid, a r^k cos(w k + phi), to the record (a few cycles suffice)
    k = np.arange(len(tail), dtype=float)
    scale = np.abs(tail).max() or 1.0

    def resid(p: np.ndarray) -> np.ndarray:
        a, log_r, w, phi = p
        return a * np.exp(log_r * k) * np.cos(w * k + phi) - tail / scale

    best = None
    for phi in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        fit = least_squares(resid, [0.1, 0.05, 2 * math.pi * guess * period, phi])
        if best is None or fit.cost < best.cost:
            best = fit
    refined = abs(float(best.x[2])) / (2 * math.pi * period)
    return refined if abs(refined - guess) < 0.3 * guess else guess


def one(ctl: tuple, hw: tuple, duration: float) -> dict:
    spec = spec_of(ctl, hw, duration)
    report = analyze(spec)
    worst = report.worst
    rho, hz, _ = report.critical
    row = {"controller": ctl[0], "hardware": hw[0], "predicted_stable": bool(report.stable),
           "spectral_radius": rho, "predicted_hz": hz, "worst_joint": worst.joint,
           "joint_alone_spectral_radius": worst.spectral_radius,
           "gain_margin_db": report.gain_margin_db,
           "phase_margin_deg": report.phase_margin_deg}
    loop = ClosedLoop(spec, plan_run(spec))
    n = min(len(loop.plan), int(round(duration / spec.settings.control_period)) + 1)
    joint_err = np.zeros(n)
    err = 0.0
    try:
        for k in range(n - 1):
            loop.advance()
            joint_err[k] = loop.plant.q[worst.joint] - loop.plan.q[k + 1, worst.joint]
            gap = loop.plant.tip - loop.plan.r[k + 1]
            err = max(err, float(np.sqrt(gap @ gap)))
        row.update(simulated_stable=True, diverged_at_s=None, simulated_hz=None, max_error_um=err * 1e6)
    except DivergenceError as exc:
        row.update(simulated_stable=False, diverged_at_s=exc.time, max_error_um=None, divergence=str(exc)[:120])
        # the error of the worst joint up to the divergence
        x = joint_err[:k]
        row.update(simulated_hz=growth_frequency(x, spec.settings.control_period) if k > 12 else None)
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--quick", action="store_true", help="the first controller of each kind only (a smoke test)")
    args = ap.parse_args()
    ctls = CONTROLLERS[::2] if args.quick else CONTROLLERS
    payloads = [(c, h, args.duration) for c in ctls for h in HARDWARE] + [(c, h, args.duration) for c, h in EXTRA]
    rows: list[dict | None] = [None] * len(payloads)
    start = time.perf_counter()

    def done(i: int, row: dict) -> None:
        rows[i] = row
        ok = row["predicted_stable"] == row["simulated_stable"]
        print(f"[{sum(r is not None for r in rows)}/{len(rows)}] {row['controller']:>18} on {row['hardware']:<20} "
              f"predicted {'stable' if row['predicted_stable'] else 'UNSTABLE'} (rho {row['spectral_radius']:.4f}, "
              f"{row['predicted_hz']:.1f} Hz), ran {'stable' if row['simulated_stable'] else 'diverged'}"
              + (f" at {row['diverged_at_s']:.3f} s, {row['simulated_hz']:.1f} Hz" if row.get("simulated_hz") else "")
              + ("" if ok else "  <-- DISAGREES"), flush=True)

    run_pool(one, payloads, workers=usable_workers(args.workers), on_result=done)
    rows = [r for r in rows if r is not None]
    OUT.mkdir(parents=True, exist_ok=True)
    agree = sum(r["predicted_stable"] == r["simulated_stable"] for r in rows)
    unstable = [r for r in rows if not r["simulated_stable"] and r.get("simulated_hz")]
    errs = [abs(r["simulated_hz"] - r["predicted_hz"]) / r["predicted_hz"] for r in unstable
            if r["predicted_hz"] > 0 and not r["predicted_stable"]]
    summary = {"combinations": len(rows), "agree": agree, "unstable_runs": len(unstable),
               "largest_frequency_error": max(errs) if errs else None, "wall_s": time.perf_counter() - start,
               "machine": platform.processor() or platform.machine(), "python": sys.version.split()[0]}
    keys = sorted({k for r in rows for k in r})
    buf = [",".join(keys)]
    for r in rows:
        buf.append(",".join("" if r.get(k) is None else str(r[k]).replace(",", ";") for k in keys))
    atomic_write_text(OUT / "stability_check.csv", "\n".join(buf) + "\n")
    atomic_write_text(OUT / "stability_check.json", json.dumps({"summary": summary, "rows": rows}, indent=1) + "\n")
    _figure(rows, OUT / "stability_check.png")
    print(f"\n{agree} of {len(rows)} agree; {len(unstable)} unstable runs, the largest critical-frequency error "
          f"{100 * (max(errs) if errs else 0):.1f} %; {summary['wall_s']:.0f} s on {summary['machine']}")
    print(f"wrote {OUT}/stability_check.csv, .json, .png")
    return 0 if agree == len(rows) and (not errs or max(errs) <= 0.10) else 1


def _figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.8))
    for r in rows:
        agree = r["predicted_stable"] == r["simulated_stable"]
        a.scatter(r["spectral_radius"], r["diverged_at_s"] if r["diverged_at_s"] is not None else 4.2,
                  marker="o" if agree else "x", color="tab:green" if r["simulated_stable"] else "tab:red")
    a.axvline(1.0, color="k", lw=0.8)
    a.set_xlabel("predicted spectral radius (the seven joints coupled)")
    a.set_ylabel("time of divergence [s] (4.2: none within 4 s)")
    a.set_xscale("log")
    a.set_title("runs: green finished, red diverged (o: as predicted, x: not)")
    us = [r for r in rows if r.get("simulated_hz")]
    b.scatter([r["predicted_hz"] for r in us], [r["simulated_hz"] for r in us], color="tab:red")
    for r in us:
        b.annotate(f"{r['controller']}\n{r['hardware']}", (r["predicted_hz"], r["simulated_hz"]), fontsize=6)
    lim = max([r["predicted_hz"] for r in us] + [r["simulated_hz"] for r in us] + [10])
    b.plot([0, lim], [0, lim], "k", lw=0.8)
    b.plot([0, lim], [0, 1.1 * lim], "k:", lw=0.6)
    b.plot([0, lim], [0, 0.9 * lim], "k:", lw=0.6)
    b.set_xlabel("predicted critical mode [Hz]")
    b.set_ylabel("frequency of the growing oscillation in the run [Hz]")
    b.set_title("unstable runs: frequency (dotted: +-10 %)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    raise SystemExit(main())
