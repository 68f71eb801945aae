"""The controller interface: what a controller receives (:class:`Observation`), is built with (:class:`Setup`, with
the :class:`Option` s it declares), and returns (:class:`Action` with named :class:`Diagnostic` s); the check of PD
gains."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from vgt7sim.errors import ParameterError, check_finite_array
from vgt7sim.hardware.contract import HardwareInfo, PartInfo
from vgt7sim.options import Option, resolve_options

__all__ = ["Action", "Controller", "Diagnostic", "HardwareInfo", "Observation", "Option", "PartInfo", "Setup",
           "TaskForces", "check_gains", "check_period", "resolve_options"]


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
class TaskForces:
    """What a run's task declares of its force on the tool, as its controller is told it (the numbers of the task's
    ``ForceStatistics``; a controller may model them, never the force model itself).

    Attributes:
        white_variance: the variance of the white force redrawn every control period, per axis of {0} (3,) [N^2].
        cutting_force: ``F0`` of a cutting force ``-F0 V/|V|`` against the tip's velocity [N] (0: none).
    """

    white_variance: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cutting_force: float = 0.0

    def __post_init__(self) -> None:
        w = tuple(float(x) for x in np.broadcast_to(np.asarray(self.white_variance, dtype=float), (3,)))
        if not all(math.isfinite(x) and x >= 0 for x in w):
            raise ParameterError(f"TaskForces.white_variance must be 3 finite numbers >= 0 [N^2], got "
                                 f"{self.white_variance!r}")
        object.__setattr__(self, "white_variance", w)
        f0 = self.cutting_force
        if isinstance(f0, bool) or not isinstance(f0, int | float) or not (math.isfinite(f0) and f0 >= 0):
            raise ParameterError(f"TaskForces.cutting_force must be a finite number >= 0 [N], got {f0!r}")


@dataclass(frozen=True)
class Setup:
    """What a run gives a controller besides its model and control period: the case's settings, resolved.

    Attributes:
        kp, kv: the fixed PD gains (7, 7) (or a scalar or diagonal (7,)) [1/s^2], [1/s].
        kp_bounds, kv_bounds: bounds of a gain search [1/s^2], [1/s] (default: from 0 to the largest fixed gain,
            the paper's convention).
        threshold: an error threshold [m] (SCM's switch), or None.
        rng: the controller's own random source (None for a controller that draws nothing).
        options: the controller's options (``RunSpec.controller_options``), checked against its declared
            :class:`Option` s (:func:`resolve_options`).
        hardware: what the controller knows of its hardware.
        task_forces: what the task declares of its force on the tool (None: no force, or none declared).
    """

    kp: np.ndarray
    kv: np.ndarray
    kp_bounds: tuple[float, float] | None = None
    kv_bounds: tuple[float, float] | None = None
    threshold: float | None = None
    rng: np.random.Generator | None = None
    options: Mapping[str, object] = field(default_factory=dict)
    hardware: HardwareInfo = field(default_factory=HardwareInfo)
    task_forces: TaskForces | None = None

    def __post_init__(self) -> None:
        kp, kv = check_gains(self.kp, self.kv)
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kv", kv)
        if self.kp_bounds is None:
            object.__setattr__(self, "kp_bounds", (0.0, float(kp.max())))
        if self.kv_bounds is None:
            object.__setattr__(self, "kv_bounds", (0.0, float(kv.max())))


def check_period(period: object) -> float:
    """The control period as a float, or :class:`ParameterError` unless it is a finite number > 0 [s]."""
    if isinstance(period, bool) or not isinstance(period, int | float) or not (math.isfinite(period) and period > 0):
        raise ParameterError(f"control period must be a finite number > 0 [s], got {period!r}")
    return float(period)


@runtime_checkable
class Controller(Protocol):
    """The interface every controller follows, the shipped ones and a user's own.

    A controller is built as ``cls(model, period, setup)`` with its own
    :class:`~vgt7sim.model.dynamics.DynamicsModel`, the control period T [s] and the run's :class:`Setup`;
    it sees nothing of MuJoCo nor of the task's force model. ``diagnostics`` declares what it reports,
    ``options`` what ``Setup.options`` may set (:func:`resolve_options`). The shipped controllers are built the
    same way.
    """

    name: str
    diagnostics: Mapping[str, Diagnostic]
    options: Mapping[str, Option]

    def reset(self) -> None:
        """Forget any internal state (a new run starts)."""

    def step(self, obs: Observation) -> Action:
        """The forces for one control period."""


@runtime_checkable
class LinearModel(Protocol):
    """What ``vgt7sim analyze`` (:func:`vgt7sim.analysis.stability.analyze`) reads of a controller that declares its
    own linear model: an optional protocol beside :class:`Controller` (a controller without it gets "no linear
    model"). Each shipped controller has it; ``docs/extending/controller.md`` shows a user's.

    - ``linear_variants()`` (required): the linear models to check, by name (``""`` for one), each a function
      ``joint -> LinearJoint`` (:class:`vgt7sim.lti.LinearJoint`: input the measured ``[q, q-dot]`` of that joint,
      output its commanded acceleration, the desired motion zero);
    - ``linear_velocity_used(joint) -> (Cv, Dv)`` (optional): the velocity the controller's friction compensation is
      evaluated at, ``Cv x + Dv y`` in that model's state ``x`` and input ``y`` (default: the measured velocity);
    - ``kp`` (optional, 7 x 7): the position gains; their off-diagonal terms, which a per-joint model leaves out,
      are named in the report;
    - ``linear_note`` (optional, text): what the linear models do not cover, printed with the report.
    """

    def linear_variants(self) -> Mapping[str, Callable[[int], object]]:
        """The linear models by name, each ``joint -> LinearJoint``."""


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
