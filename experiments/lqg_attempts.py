"""A controller near the minimum-variance bound, tried and not shipped: the bound's own LQG of the seven joints
together, as a user's controller (``--controller examples/controllers/lqg.py:CoupledLqg``).

The design is the bound's (:mod:`vgt7sim.analysis.bound`) on the controller's own model at its home configuration:
the exactly sampled plant of the seven joints coupled through the legs' friction (:mod:`vgt7sim.lti.coupled`),
its lag and delay (the queue in the state: a Smith predictor), a Kalman filter (current form) of the state and a
drifting disturbance ``d`` from the counts, with the task's white force through ``M^-1 J^T``, and the LQR gain of the
tip's error integrated over each period (Van Loan) against the force, each actuator's by its limit. It regulates
the deviation from the plan: ``u = -d_hat - K (x_hat - x_eq(d_hat))``, the feedforward ``a_r + tau j_r`` at the
time the command acts, the force ``M a + C(q, v_r)`` (the friction on the deviation left to the plant, which damps
it).

What this script measures, for Case 2 with forces (seed 0) under each profile and two noise floors of the filter:
the spectral radius of the design's closed loop on its own plant and on the plant as MuJoCo integrates it (semi-
implicit Euler in the run's sub-steps), and the run; then the run of a second attempt, ``JointLqg``: dob-hw with an
LQG design per joint, beside dob-hw::

    python experiments/lqg_attempts.py [--hardware ideal,industrial,budget]
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "examples" / "controllers"), str(ROOT / "examples" / "tasks")]

from lqg import SUBSTEPS, CoupledLqg, JointLqg  # noqa: E402  (examples/controllers/lqg.py)
from part_of_eq16 import PartOfEq16  # noqa: E402  (examples/tasks/part_of_eq16.py)

from vgt7sim import RunSpec, run, summarize  # noqa: E402
from vgt7sim.analysis.bound import bound  # noqa: E402
from vgt7sim.errors import DivergenceError  # noqa: E402
from vgt7sim.lti import sampled_plant  # noqa: E402
from vgt7sim.sim.spec import controller_model, make_controller  # noqa: E402


def _outcome(spec: RunSpec) -> str:
    try:
        s = summarize(run(spec))
    except DivergenceError as exc:
        return f"diverged at {exc.time:.3f} s"
    return f"{s['rms_error_mm'] * 1e3:.2f} / {s['max_error_mm'] * 1e3:.1f}"


def coupled_table(hardware: list[str]) -> None:
    """The coupled LQG, designed on the exact and on the sub-stepped plant, under each profile."""
    print("| hardware | designed on | noise floor [m] | radius, exact plant | radius, MuJoCo's sub-steps | run: RMS / max "
          "[um] |")
    print("|---|---|---:|---:|---:|---|")
    for hw, design_on, floor in itertools.product(hardware, ("exact", "sub-steps"), (1e-7, 1e-6)):
        substeps = SUBSTEPS if design_on == "sub-steps" else 0
        spec = RunSpec(case=2, controller=CoupledLqg, hardware=hw, forces=True, seed=0,
                       controller_options={"noise_floor": floor, "design_substeps": substeps})
        model = controller_model(spec)
        design = make_controller(spec, model, np.random.default_rng(0)).design
        mass, jac, fric = design.plant
        info = spec.resolved.hardware.info()
        lag, delay, period = np.asarray(info.lag_time_constant), info.delay_periods, spec.settings.control_period
        exact = design.radius(sampled_plant(mass, jac, fric, lag, period, delay))
        euler = design.radius(sampled_plant(mass, jac, fric, lag, period, delay, spec.settings.substeps))
        print(f"| {hw} | {design_on} | {floor:g} | {exact:.4f} | {euler:.4f} | {_outcome(spec)} |", flush=True)


def parts_table(hardware: list[str]) -> None:
    """Each part of eq 16 alone, beside its bound: the sub-stepped coupled LQG and dob-hw."""
    print("\n| hardware | eq 16's part | its bound [um] | coupled-lqg (sub-steps, 1 um): RMS / max [um] | dob-hw: RMS / "
          "max [um] |\n|---|---|---:|---|---|")
    for hw, part in itertools.product(hardware, ("cutting", "white", "both")):
        task = PartOfEq16(2, part)
        cells = [_outcome(RunSpec(controller=ctl, hardware=hw, forces=True, seed=0, task=task, controller_options=opts))
                 for ctl, opts in ((CoupledLqg, {"noise_floor": 1e-6, "design_substeps": SUBSTEPS}), ("dob-hw", {}))]
        floor = "" if part == "cutting" else f"{bound(RunSpec(hardware=hw, forces=True, task=task)).rms_um:.2f}"
        print(f"| {hw} | {part} | {floor} | {cells[0]} | {cells[1]} |", flush=True)


def joint_tables(hardware: list[str]) -> None:
    """joint-lqg over its command weight, with its least margins; then at the margin rule's weight beside dob-hw."""
    print("\n| hardware | joint-lqg's command weight [s^4] | least gain margin [dB] | least phase margin [deg] | run: "
          "RMS / max [um] |\n|---|---:|---:|---:|---|")
    for hw, weight in itertools.product(hardware, (1e-8, 1e-9, 1e-10, 1e-11, 1e-12)):
        spec = RunSpec(case=2, controller=JointLqg, hardware=hw, forces=True, seed=0,
                       controller_options={"command_weight": weight})
        ctl = make_controller(spec, controller_model(spec), np.random.default_rng(0))
        gm, pm = min(m[0] for m in ctl.margins), min(m[1] for m in ctl.margins)
        print(f"| {hw} | {weight:.0e} | {gm:.2f} | {pm:.1f} | {_outcome(spec)} |", flush=True)
    print("\n| hardware | joint-lqg: RMS / max [um] | dob-hw: RMS / max [um] |\n|---|---|---|")
    for hw in hardware:
        cells = [_outcome(RunSpec(case=2, controller=ctl, hardware=hw, forces=True, seed=0)) for ctl in (JointLqg, "dob-hw")]
        print(f"| {hw} | {cells[0]} | {cells[1]} |", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hardware", default="ideal,industrial,budget")
    ap.add_argument("--only", choices=("coupled", "parts", "joint"), default=None, help="one of the tables")
    args = ap.parse_args()
    hardware = args.hardware.split(",")
    for name, table in (("coupled", coupled_table), ("parts", parts_table), ("joint", joint_tables)):
        if args.only in (None, name):
            table(hardware)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
