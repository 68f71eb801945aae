"""The loop-stiffness protocol of the plant: hold ``home``, then drive the legs.

The protocol (issue "The VGT-7 manipulator as a MuJoCo plant"): hold ``home`` for 2 s, then
drive the six legs through a 1 Hz sinusoid of +-2 cm, both under a joint-space PD law at the
control rate; record the largest loop-closure violation, MuJoCo's warning counters and the
wall time per simulated second. ``experiments/stiffness_study.py`` runs it across plant
settings; a test runs it at the chosen setting.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from vgt7sim.errors import DivergenceError
from vgt7sim.params import Params
from vgt7sim.sim.plant import Plant
from vgt7sim.sim.settings import PlantSettings

#: Sign pattern of the leg excitation (s1, v1, p1, s2, v2, p2): not all legs in phase.
DRIVE_PATTERN = np.array([1.0, -1.0, 1.0, -1.0, 1.0, 1.0])


@dataclass(frozen=True)
class StiffnessResult:
    """Outcome of :func:`hold_and_drive`.

    Attributes:
        max_violation_hold: largest loop violation while holding home [m].
        max_violation_drive: largest loop violation while driving [m].
        warnings: total MuJoCo warning count.
        wall_per_sim_second: wall-clock time per simulated second [s/s].
        max_tracking_error: largest |q_d - q| of the legs during the drive [m].
        diverged_at: time at which the plant diverged [s], or None.
    """

    max_violation_hold: float
    max_violation_drive: float
    warnings: int
    wall_per_sim_second: float
    max_tracking_error: float
    diverged_at: float | None = None


def hold_and_drive(settings: PlantSettings, params: Params | None = None, *, hold: float = 2.0,
                   drive: float = 2.0, amplitude: float = 0.02, frequency: float = 1.0,
                   kp: float = 2.0e4, kv: float = 4.0e2) -> StiffnessResult:
    """Run the stiffness protocol on a fresh plant.

    Args:
        settings: plant settings under test.
        params: plant parameters (nominal if None).
        hold: time holding ``home`` [s].
        drive: time of the sinusoidal drive [s].
        amplitude: leg amplitude [m].
        frequency: drive frequency [Hz].
        kp: PD stiffness on the legs [N/m].
        kv: PD damping on the legs [N s/m].
    """
    params = params or Params.nominal()
    plant = Plant(params, settings, diverged_violation=None)
    home = params.q_home
    w = 2.0 * np.pi * frequency
    # Static gravity share of each leg, a rough feed-forward so the PD error stays small.
    feedforward = np.zeros(7)
    feedforward[:6] = 9.81 * (params.platform1.mass + params.platform2.mass + params.end_effector.mass) / 4.0
    steps_hold = int(round(hold / settings.control_period))
    steps_drive = int(round(drive / settings.control_period))
    viol_hold = viol_drive = err = 0.0
    diverged = None
    start = time.perf_counter()
    for k in range(steps_hold + steps_drive):
        t = k * settings.control_period
        q_d, v_d = home.copy(), np.zeros(7)
        if k >= steps_hold:
            tau = t - hold
            q_d[:6] += amplitude * np.sin(w * tau) * DRIVE_PATTERN
            v_d[:6] = amplitude * w * np.cos(w * tau) * DRIVE_PATTERN
        q, qd = plant.q, plant.qd
        force = feedforward + kp * (q_d - q) + kv * (v_d - qd)
        force[6] = 0.05 * (q_d[6] - q[6]) - 0.01 * qd[6]  # the twist has ~1e-3 kg m^2 of inertia
        try:
            plant.step(force)
        except DivergenceError as exc:
            diverged = exc.time
            break
        viol = plant.loop_violation()
        if k < steps_hold:
            viol_hold = max(viol_hold, viol)
        else:
            viol_drive = max(viol_drive, viol)
            err = max(err, float(np.abs(q_d[:6] - plant.q[:6]).max()))
    wall = time.perf_counter() - start
    simulated = plant.time if diverged is None else max(diverged, 1e-9)
    return StiffnessResult(
        max_violation_hold=viol_hold,
        max_violation_drive=viol_drive,
        warnings=int(sum(plant.warning_counts().values())),
        wall_per_sim_second=wall / simulated,
        max_tracking_error=err,
        diverged_at=diverged,
    )
