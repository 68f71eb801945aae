"""The controller interface: what a controller receives (:class:`Observation`), is built with (:class:`Setup`) and
returns (:class:`Action` with named :class:`Diagnostic` s), and the check of PD gains."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from vgt7sim.errors import ParameterError, check_finite_array


@dataclass(frozen=True)
class Observation:
    """What a controller receives each control period: the measurements and the desired motion.

    Attributes:
        t: time [s].
        q: measured actuated positions (7,) [m, rad].
        qd: measured actuated velocities (7,) [m/s, rad/s].
        q_des, qd_des, qdd_des: desired positions, velocities, accelerations (7,).
        r_des: desired tip position (3,) [m].
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    r_des: np.ndarray


@dataclass(frozen=True)
class Diagnostic:
    """A named quantity a controller reports every period, recorded in the run's time series.

    Attributes:
        shape: shape of one sample (``()`` for a scalar).
        dtype: numpy dtype name (``float64``, ``int64``, ``bool``).
        default: value of the samples the controller does not report (and of the last sample).
        unit: unit, for the docs and the CSV header.
        timing: a wall-clock figure: recorded with the wall-clock timing figures, not in the deterministic time series.
    """

    shape: tuple[int, ...] = ()
    dtype: str = "float64"
    default: float = 0.0
    unit: str = ""
    timing: bool = False


@dataclass(frozen=True)
class Action:
    """What a controller returns each period: the actuator forces and its named diagnostics.

    Attributes:
        force: actuator forces (7,) [N, N m], held over the period.
        diagnostics: values of (some of) the controller's declared :class:`Diagnostic` s.
    """

    force: np.ndarray
    diagnostics: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Setup:
    """What a run gives a controller besides its model and control period: the case's settings, resolved.

    Attributes:
        kp, kv: the fixed PD gains (7, 7) [1/s^2], [1/s].
        kp_bounds, kv_bounds: bounds of a gain search [1/s^2], [1/s].
        threshold: an error threshold [m] (SCM's switch).
        rng: the controller's own random source.
        options: controller-specific options (``RunSpec.controller_options``).
    """

    kp: np.ndarray
    kv: np.ndarray
    kp_bounds: tuple[float, float]
    kv_bounds: tuple[float, float]
    threshold: float
    rng: np.random.Generator
    options: Mapping[str, object] = field(default_factory=dict)


@runtime_checkable
class Controller(Protocol):
    """The interface every controller follows, the shipped ones and a user's own.

    A controller is built as ``cls(model, period, setup)`` with its own
    :class:`~vgt7sim.model.dynamics.DynamicsModel`, the control period T [s] and the run's :class:`Setup`;
    it sees nothing of MuJoCo nor of the task's force model. ``diagnostics`` declares what it reports.
    """

    name: str
    diagnostics: Mapping[str, Diagnostic]

    def reset(self) -> None:
        """Forget any internal state (a new run starts)."""

    def step(self, obs: Observation) -> Action:
        """The forces for one control period."""


#: Diagnostics every run directory records in its time series, with the value a controller
#: that does not report them gets: whether a gain search chose the gains, its evaluations, the predicted
#: error of the gains used, and the norms of the gains used.
STANDARD_DIAGNOSTICS: dict[str, Diagnostic] = {
    "scm_active": Diagnostic(dtype="bool", default=False),
    "ga_evaluations": Diagnostic(dtype="int64", default=0),
    "predicted": Diagnostic(default=float("nan"), unit="m"),
    "kp_norm": Diagnostic(unit="1/s^2"),
    "kv_norm": Diagnostic(unit="1/s"),
}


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
        out.append(np.ascontiguousarray(arr, dtype=float))
    return out[0], out[1]
