"""What every controller shares: the result of a control step, the check of PD gains and the shipped names."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vgt7sim.errors import ParameterError, check_finite_array

#: The shipped controllers.
CONTROLLERS = ("cfc", "scm")


@dataclass(frozen=True)
class ControlStep:
    """What a controller decided at one control step.

    Attributes:
        force: actuator forces (7,) [N, N m].
        active: whether the SCM's GA chose the gains of this step.
        ga_time: wall time of the GA at this step [s] (0 if inactive).
        ga_evaluations: fitness evaluations of the GA at this step.
        predicted: predicted tip-error norm of the gains used [m] (NaN if inactive).
        tip_error_estimate: the controller's estimate |r_d - P(q)| [m] (NaN for CFC).
        kp_norm: Frobenius norm of the Kp used [1/s^2].
        kv_norm: Frobenius norm of the Kv used [1/s].
    """

    force: np.ndarray
    active: bool = False
    ga_time: float = 0.0
    ga_evaluations: int = 0
    predicted: float = float("nan")
    tip_error_estimate: float = float("nan")
    kp_norm: float = 0.0
    kv_norm: float = 0.0


def check_gains(kp, kv, *, name: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Validate PD gain matrices: finite, non-negative entries, shape (7, 7) or diagonal (7,).

    Returns:
        Kp and Kv as (7, 7) arrays.

    Raises:
        ParameterError: naming the gain and the offending entry.
    """
    out = []
    for label, k in (("Kp", kp), ("Kv", kv)):
        arr = check_finite_array(f"{name}{label}", k)
        if arr.ndim == 0:
            arr = np.full(7, float(arr))
        if arr.shape == (7,):
            arr = np.diag(arr)
        if arr.shape != (7, 7):
            raise ParameterError(f"{name}{label} must be a scalar, a diagonal (7,) or a (7, 7) matrix, got {arr.shape}")
        if np.any(arr < 0):
            i, j = np.argwhere(arr < 0)[0]
            raise ParameterError(f"{name}{label}[{i}, {j}] = {float(arr[i, j])!r} is negative; gains must be >= 0")
        out.append(arr)
    return out[0], out[1]
