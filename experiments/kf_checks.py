"""The figures issue 44 asks of dob-kf that are not in ``controller_limits.py``'s table, in one command:

1. its Kalman filter's estimate against the truth in a ``budget`` run (Case 2 with forces, 1 s, seed 0): the legs'
   position error against the 1 um count, the velocity's RMS error against the differenced counts', per joint;
2. a stretch at the limit (legs limited to 90 N, a 300 Hz lag, one period of delay, 0.6 s), clipped and with the
   7-bound QP (``saturation="task"``): the share of the first 0.1 s at the limit and the largest error after 0.3 s;
3. dob-hw under ``budget`` with 1000 N legs (the limit out of the way, seed 0): what the margin rule allows;
4. ``vgt7sim analyze``'s margins of dob-hw and dob-kf with ``margins="convention"`` under ``industrial``;
5. dob-kf against its bound on the profiles ``controller_limits.py`` leaves out (``delay``, ``industrial-drive``),
   seeds 0-4, with the command's clip fraction.

    python experiments/kf_checks.py        # about 40 s on 2 cores
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from vgt7sim import ActuatorChain, ComputationDelay, ForceLag, ForceLimit, Hardware, RunSpec, run, summarize
from vgt7sim.analysis.bound import bound
from vgt7sim.analysis.stability import analyze
from vgt7sim.hardware import load_hardware


def estimate() -> None:
    s = run(RunSpec(case=2, controller="dob-kf", forces=True, hardware="budget", duration=1.0)).series
    k = slice(5, -1)
    q, qd = s["q"][k], s["qd"][k]
    pos = np.abs(s["position_estimate"][k] - q)[:, :6].max()
    est = np.sqrt(((s["velocity_estimate"][k] - qd) ** 2).mean(axis=0))
    diff = np.sqrt(((s["qd_meas"][k] - qd) ** 2).mean(axis=0))
    print(f"1. budget, 1 s: the legs' position estimate within {pos * 1e6:.2f} um of the truth (a count: 1 um)")
    print("   velocity RMS error, estimate / differenced counts: legs [mm/s] "
          + ", ".join(f"{a * 1e3:.2f}/{b * 1e3:.2f}" for a, b in zip(est[:6], diff[:6], strict=True))
          + f"; twist [mrad/s] {est[6] * 1e3:.1f}/{diff[6] * 1e3:.1f}")


def stretch() -> None:
    tight = Hardware(name="tight", actuator=ActuatorChain((ComputationDelay(1), ForceLimit(np.array([90.0] * 6 + [20.0])),
                                                           ForceLag(300.0))))
    for ctl, opts in (("dob-kf", {}), ("dob-hw", {"saturation": "task"})):
        s = run(RunSpec(case=2, controller=ctl, forces=True, hardware=tight, duration=0.6,
                        controller_options=opts)).series
        sat = s["saturated"][:-1][s["t"][:-1] < 0.1].mean()
        late = s["err"][s["t"] > 0.3].max()
        print(f"2. 90 N legs, {ctl} {opts or ''}: at the limit in {sat * 100:.0f} % of the first 0.1 s, "
              f"{late * 1e6:.1f} um at most after 0.3 s")


def strong_legs() -> None:
    hw = load_hardware("budget")
    parts = tuple(dataclasses.replace(p, limit=np.array([1000.0] * 6 + [100.0])) if isinstance(p, ForceLimit) else p
                  for p in hw.actuator.parts)
    strong = dataclasses.replace(hw, name="budget-1000N", actuator=dataclasses.replace(hw.actuator, parts=parts))
    s = summarize(run(RunSpec(case=2, controller="dob-hw", forces=True, hardware=strong)))
    print(f"3. budget with 1000 N legs, dob-hw, seed 0: {s['rms_error_mm'] * 1e3:.2f} / {s['max_error_mm'] * 1e3:.1f} um "
          f"RMS / max, at its limit {s['hardware'].get('command_clip_fraction_any', 0.0) * 100:.1f} %")


def convention() -> None:
    for ctl in ("dob-hw", "dob-kf"):
        rep = analyze(RunSpec(case=2, controller=ctl, forces=True, hardware="industrial",
                              controller_options={"margins": "convention"}))
        print(f"4. {ctl}, margins=convention, industrial: GM {rep.gain_margin_db:.1f} dB, PM {rep.phase_margin_deg:.1f}"
              f" deg, Ms {rep.peak_sensitivity:.2f}, convention met: {rep.meets_convention}, stable: {rep.stable}")


def bounds() -> None:
    for hw in ("delay", "industrial-drive"):
        floor = bound(RunSpec(case=2, controller="dob-kf", forces=True, hardware=hw)).rms_um
        rms, clip = [], 0.0
        for seed in range(5):
            s = summarize(run(RunSpec(case=2, controller="dob-kf", forces=True, hardware=hw, seed=seed)))
            rms.append(s["rms_error_mm"] * 1e3)
            clip = max(clip, s["hardware"].get("command_clip_fraction_any", 0.0))
        print(f"5. dob-kf under {hw}, seeds 0-4: RMS {min(rms):.2f}-{max(rms):.2f} um against its bound {floor:.2f} um"
              f" ({'none' if min(rms) >= floor else 'SOME'} below), at its limit {clip * 100:.1f} % at most")


def main() -> int:
    warnings.simplefilter("ignore")
    for part in (estimate, stretch, strong_legs, convention, bounds):
        part()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
