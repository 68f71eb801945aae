"""Calibration cost: the whole procedure for 50 poses (choosing them among 2000 candidates, measuring them on the
plant, identifying, validating on 30 more), by part, and the identification with the analytic parameter Jacobian
against the same fit with scipy's finite-difference Jacobian (the reference a MATLAB script would use).

    python benchmarks/bench_calibration.py [--quick]

Goal (issue 24): under 1 minute on 2 cores for 50 poses, identification included.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import machine, median_time, table
from scipy.optimize import least_squares

from vgt7sim.calibration import calibrate, predict, random_robot
from vgt7sim.calibration.identify import identify, kabsch
from vgt7sim.calibration.model import pack
from vgt7sim.params import Params


def _finite_difference_fit(readings, meas, base):
    """The same least squares, all 18 parameters but the twist's offset, with scipy's 2-point Jacobian."""
    x0 = pack(base, np.eye(3), np.zeros(3))
    rot, trans = kabsch(predict(x0, readings, base), meas)
    x0 = pack(base, rot, trans)
    free = np.array([i for i in range(18) if i != 11])

    def res(z):
        x = x0.copy()
        x[free] = z
        return ((predict(x, readings, base) - meas) / 1e-5).ravel()

    return least_squares(res, x0[free], method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="3 repeats instead of 7")
    args = ap.parse_args()
    repeat = 3 if args.quick else 7
    print(machine())
    plant, hw, _ = random_robot(np.random.default_rng(0))
    rows = []
    for selection in ("d-optimal", "random"):
        parts = [calibrate(plant, hw, poses=50, selection=selection, seed=s).seconds for s in range(repeat)]
        med = {k: float(np.median([p[k] for p in parts])) for k in parts[0]}
        rows.append([f"calibrate, 50 poses ({selection})", f"{med['select']:.2f}", f"{med['measure']:.2f}",
                     f"{med['identify']:.3f}", f"{med['total']:.2f}", "60"])
    print(table(["what", "select [s]", "measure (80 poses) [s]", "identify [s]", "total [s]", "goal [s]"], rows))
    base = Params.nominal()
    cal = calibrate(plant, hw, poses=50, seed=0)
    readings, meas = cal.fit.readings, cal.fit.tracker
    t_an = median_time(lambda: identify(readings, meas, base, noise=10e-6), repeat=repeat)
    t_fd = median_time(lambda: _finite_difference_fit(readings, meas, base), repeat=repeat)
    fd = _finite_difference_fit(readings, meas, base)
    an = identify(readings, meas, base, noise=10e-6)
    print()
    print(table(["identification of 50 poses", "median [s]", "evaluations", "ratio"],
                [["analytic Jacobian (ours)", f"{t_an:.3f}", an.evaluations, "1"],
                 ["finite-difference Jacobian (scipy 2-point)", f"{t_fd:.3f}", fd.nfev, f"{t_fd / t_an:.1f}"]]))
    print(f"\nthe two fits agree to {np.abs(np.delete(an.x, 11) - fd.x).max():.2e} (largest parameter difference)")


if __name__ == "__main__":
    main()
