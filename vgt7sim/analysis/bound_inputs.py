"""What the minimum-variance bound (:mod:`vgt7sim.analysis.bound`) refuses before it computes, and the force budget
it is given: hardware it cannot model, a delay past its size, a plan beyond the force limits, a budget that is not
seven positive numbers. Each is a :class:`~vgt7sim.errors.ParameterError` naming the value; no bound holds then."""

from __future__ import annotations

import warnings

import numpy as np

from vgt7sim.errors import ParameterError, Vgt7Warning
from vgt7sim.lti import hardware_model

#: The most periods of delay the bound takes. Its state grows by 7 per period, and its cost, a few hundred Riccati
#: solves, with the cube of the state: on 2 cores `analyze --bound` takes 15-30 s at one period of delay, 45 s at 4,
#: and 5-15 minutes at 10.
MAX_DELAY = 4


def check_hardware(name: str, info, period: float, substeps: int) -> None:
    """Refuse hardware whose parts have no linear model (as ``vgt7sim analyze`` says) or a delay past
    :data:`MAX_DELAY`."""
    model = hardware_model(info, period, substeps)
    missing = model.missing
    if missing:
        raise ParameterError(f"hardware {name}: its {', '.join(missing)} has no linear model (as vgt7sim analyze "
                             "says), so the bound cannot account for it: no bound holds for this hardware")
    reads = [] if model.sensor is None else [s for s in model.sensor
                                             if (s.states and np.any(s.C[0])) or not np.array_equal(s.D[0], [1.0, 0.0])]
    if reads:
        raise ParameterError(f"hardware {name}: its sensor {info.sensor.kind} does not read the joints' positions as "
                             "they are (its linear model's position has dynamics or a gain): the bound takes the "
                             "encoders' position with white noise only, so no bound holds for this sensor")
    if info.delay_periods > MAX_DELAY:
        raise ParameterError(f"hardware {name}: delay_periods = {info.delay_periods} is beyond the bound's "
                             f"{MAX_DELAY}: its state grows by 7 per period of delay ({14 + 7 * info.delay_periods} "
                             "states) and its Riccati solves with the cube of it (5-15 minutes at 10 periods); "
                             "vgt7sim analyze (the loop's stability) takes any delay")


def check_plan_within_limits(hardware: str, task: str, nominal: np.ndarray, limit: np.ndarray) -> None:
    """Refuse a plan whose nominal force (7,) exceeds a force limit: no controller can follow it."""
    over = np.flatnonzero(nominal > limit)
    if over.size:
        j = int(over[0])
        unit = "N m" if j == 6 else "N"
        raise ParameterError(f"hardware {hardware}: the plan of task {task} needs up to {nominal[j]:.4g} {unit} on "
                             f"joint {j}, beyond its force limit {limit[j]:.4g} {unit}: no controller can follow it, "
                             "and no bound holds")


def budget_squared(force_budget, limit: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """The squared RMS force variation each actuator may spend (7,): ``force_budget`` (one number or 7, > 0), or
    ``(L + F_n)^2`` from the limits, inf where there is none."""
    if force_budget is None:
        return np.where(np.isfinite(limit), (limit + nominal) ** 2, np.inf)
    try:
        given = np.broadcast_to(np.asarray(force_budget, dtype=float), (7,))
    except (TypeError, ValueError):
        given = np.zeros(7)
    if not (given > 0).all():  # NaN too
        raise ParameterError(f"bound force_budget must be 7 numbers > 0 [N, N m] (or one), got {force_budget!r}")
    return given**2


#: The most instants the bound averages over (each adds a few hundred Riccati solves: about 2 s on 2 cores).
MAX_POINTS = 101

#: The tip error [um] beyond which the bound's linear model, taken along the plan, no longer describes the robot.
LINEAR_RANGE_UM = 1000.0


def warn_beyond_linear_range(rms_um: float, hardware: str, budget: np.ndarray) -> None:
    """A :class:`~vgt7sim.errors.Vgt7Warning` when the bound comes out beyond :data:`LINEAR_RANGE_UM`: a force
    budget too small to follow the plan gives a bound of metres, which is the linear model's answer, not the
    robot's."""
    if rms_um > LINEAR_RANGE_UM:
        warnings.warn(f"hardware {hardware}: the bound is {rms_um:.4g} um RMS, beyond the {LINEAR_RANGE_UM:.0f} um in "
                      "which its model, linear about the plan, holds (force budget "
                      f"{np.array2string(np.sqrt(budget), precision=3)} N): read it as 'not followable', not as a "
                      "figure", Vgt7Warning, stacklevel=3)
