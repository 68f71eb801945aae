"""Cost of plant-only stepping per simulated second at the chosen settings (and at the others
of the stiffness study, for scale): MuJoCo stepping one control period at a time with the
forces held, no controller.

    python benchmarks/bench_plant.py
"""

from __future__ import annotations

import time

import numpy as np
from _common import machine, table

from vgt7sim import Params, PlantSettings
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.sim.plant import Plant


def cost(settings: PlantSettings, seconds: float = 2.0) -> tuple[float, float]:
    params = Params.nominal()
    plant = Plant(params, settings)
    hold = DynamicsModel(params, "full").terms(params.q_home, np.zeros(7)).gravity  # static holding forces
    n = int(round(seconds / settings.control_period))
    start = time.perf_counter()
    for _ in range(n):
        plant.step(hold)
    wall = time.perf_counter() - start
    return wall / seconds, wall / n * 1e6


def main() -> None:
    base = PlantSettings()
    rows = []
    for label, s in (("chosen: discrete, 0.1 ms", base), ("discrete, 0.2 ms", base.replace(timestep=2e-4, eq_timeconst=4e-4)),
                     ("discrete, 0.05 ms", base.halved()),
                     ("implicitfast, 0.05 ms", base.replace(integrator="implicitfast", timestep=5e-5, eq_timeconst=1e-4))):
        per_s, per_step = cost(s)
        rows.append([label, s.substeps, f"{per_s:.3f}", f"{per_step:.0f}"])
    print(f"machine: {machine()}")
    print(table(["plant settings", "MuJoCo steps per control period", "wall per simulated second [s]",
                 "per control period [us]"], rows))


if __name__ == "__main__":
    main()
