"""Why the paper's SCM runs away on real hardware: the gains its GA chooses against the margin of the fixed gains.

Case 2 with forces under ``industrial`` (seed 0), SCM and scm-smooth until just before their divergence: how often
the GA is active, the Frobenius norm of the Kp it applies against the fixed gains', and the tip error by stretch;
beside them ``vgt7sim analyze``'s margins of the fixed gains on that hardware. The GA predicts a candidate's error
without the delay, the lag and the differenced velocity (``vgt7sim/control/scm.py``), so it picks gains for a plant
that is not there::

    python experiments/scm_hardware.py [--hardware industrial] [--duration 0.45]    # about 1 min on 2 cores
"""

from __future__ import annotations

import argparse
import math
import warnings

import numpy as np

from vgt7sim import RunSpec, run
from vgt7sim.analysis.stability import analyze
from vgt7sim.errors import DivergenceError

STRETCHES = ((0.0, 0.1), (0.1, 0.2), (0.2, 0.3), (0.3, 0.45))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hardware", default="industrial")
    ap.add_argument("--duration", type=float, default=0.45, help="seconds run (scm-smooth diverges at 0.49 s)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    rep = analyze(RunSpec(case=2, forces=True, controller="scm", hardware=args.hardware))
    gm = rep.gain_margin_db
    print(f"the fixed gains under {args.hardware}: gain margin {gm:.1f} dB, phase margin "
          f"{rep.phase_margin_deg:.1f} deg, Ms {rep.peak_sensitivity:.2f} (analyze)\n")
    # the Frobenius norm is a proxy: a full Kp's off-diagonal terms move the loop's modes whatever its norm
    print("| controller | GA active | Kp norm fixed / applied median / max | Kp's median over the fixed [dB] | "
          "max tip error by stretch [um] |\n|---|---:|---|---:|---|")
    for ctl in ("scm", "scm-smooth"):
        spec = RunSpec(case=2, forces=True, controller=ctl, hardware=args.hardware, duration=args.duration)
        try:
            s = run(spec).series
        except DivergenceError as exc:
            print(f"| {ctl} | diverged at {exc.time:.3f} s (shorten --duration) | | | |")
            continue
        kp, act = np.asarray(s["kp_norm"]), np.asarray(s["scm_active"], dtype=bool)
        t, e = np.asarray(s["t"]), np.asarray(s["err"])
        fixed, chosen = float(kp[~act].max()), kp[act]
        cells = [f"{a:g}-{b:g} s: {e[(t >= a) & (t < b)].max() * 1e6:.0f}" for a, b in STRETCHES
                 if ((t >= a) & (t < b)).any()]
        print(f"| {ctl} | {act.mean() * 100:.0f} % | {fixed:.0f} / {np.median(chosen):.0f} / {chosen.max():.0f} | "
              f"{20 * math.log10(np.median(chosen) / fixed):.1f} | {', '.join(cells)} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
