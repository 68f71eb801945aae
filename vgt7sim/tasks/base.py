"""What a run is asked to do: the :class:`Task` interface, and the :class:`ForceModel` a task applies to the plant.

A task is a part, as a controller is: the paper's case studies (:class:`~vgt7sim.tasks.case_task.CaseTask`), a path
file followed under a case's settings (:class:`~vgt7sim.tasks.path_task.PathFileTask`), the drilling task and a
user's own (``--task FILE.py:Class``) all follow it, and nothing outside ``tasks/`` names one of them. A task gives

* its **tip path** (:attr:`Task.path`, a :class:`~vgt7sim.planning.paths.TipPath`; one whose samples carry the
  platform angles holds the tool axis too, and the run then records the plant's tool axis as ``tool_axis``);
* the **case study** whose controller settings apply (:attr:`Task.case`: the fixed gains, the GA's bounds, the SCM
  threshold);
* its **force model** on the plant (:meth:`Task.force_model`), applied when the run's ``forces`` is on, and never
  seen by a controller (architecture rule 6), with the named series it declares;
* its **metrics** (:meth:`Task.metrics`: a block of the run's summary) and the table columns that show them;
* optionally, what a render draws (:meth:`Task.overlay`) and a figure comparing the controllers
  (:meth:`Task.figure`).

A user's task subclasses :class:`Task` and overrides what it needs; the defaults are those of a plain path.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control.base import Diagnostic
from vgt7sim.errors import ParameterError
from vgt7sim.planning.paths import TipPath

EMPTY: Mapping[str, object] = {}


@runtime_checkable
class TipState(Protocol):
    """The plant's tool tip, as a force model sees it (read on access: a model pays only for what it reads)."""

    @property
    def position(self) -> np.ndarray:
        """Tip position in {0} (3,) [m]."""
        ...

    @property
    def velocity(self) -> np.ndarray:
        """Tip velocity in {0} (3,) [m/s]."""
        ...

    @property
    def rotation(self) -> np.ndarray:
        """Orientation of the tool frame {3} (3, 3); its third column is the tool axis."""
        ...


@dataclass(frozen=True)
class ToolForce:
    """What a force model returns each control period.

    Attributes:
        force: the force on the tool at the tip, in {0} (3,) [N], held over the period.
        series: values of (some of) the model's declared series this period.
    """

    force: np.ndarray
    series: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class ForceStatistics:
    """What a task's force model declares about its force on the tool, for the minimum-variance bound
    (:mod:`vgt7sim.analysis.bound`): the part no controller can predict, and the steps it cannot foresee.

    Attributes:
        white_variance: the variance of the white force redrawn every control period and held over it, per axis of
            {0} (3,) [N^2] (eq 16's uniform draw in [-eta, eta]: eta^2 / 3).
        cutting_force: ``F0`` of a cutting force ``-F0 V/|V|`` against the tip's velocity [N] (0: none). Cruising at
            ``|V| >= cruise_speed`` it damps the tip across the path (``F0 / |V|``), which the bound keeps; nearer a
            stop it is a relay, left out of the bound.
        cruise_speed: the planned tip speed from which the cutting force is taken as that damping [m/s].
        step: the largest step of the force a controller that does not model the force law cannot foresee, as it
            hedges [N] (the largest error's estimate).
        step_known: the same for a controller that knows the law [N].
        step_direction: the step's direction in {0} (3,), or None: the tip's lightest direction.
        step_name: what the step is, for the report.
    """

    white_variance: tuple[float, float, float]
    cutting_force: float = 0.0
    cruise_speed: float = 0.01
    step: float = 0.0
    step_known: float = 0.0
    step_direction: tuple[float, float, float] | None = None
    step_name: str = ""

    def __post_init__(self) -> None:
        w = tuple(float(x) for x in np.broadcast_to(np.asarray(self.white_variance, dtype=float), (3,)))
        if not all(math.isfinite(x) and x >= 0 for x in w):
            raise ParameterError(f"ForceStatistics.white_variance must be 3 finite numbers >= 0 [N^2], got "
                                 f"{self.white_variance!r}")
        object.__setattr__(self, "white_variance", w)
        for name in ("cutting_force", "cruise_speed", "step", "step_known"):
            x = getattr(self, name)
            if not (isinstance(x, int | float) and math.isfinite(x) and x >= 0):
                raise ParameterError(f"ForceStatistics.{name} must be a finite number >= 0, got {x!r}")
        if self.step_direction is not None:
            d = np.asarray(self.step_direction, dtype=float)
            if d.shape != (3,) or not np.isfinite(d).all() or not la.norm(d) > 0:
                raise ParameterError(f"ForceStatistics.step_direction must be a nonzero 3-vector or None, got "
                                     f"{self.step_direction!r}")
            object.__setattr__(self, "step_direction", tuple(float(x) for x in d / la.norm(d)))


@runtime_checkable
class ForceModel(Protocol):
    """A task's force on the tool (plant side only: no controller sees it).

    ``series`` declares the named series it reports (recorded in the run's time series whether or not the forces
    are applied, at their defaults when not). ``__call__`` is called once per control period with the time, the
    plant's tip and the run's random source (its draws are the run's, seeded). A model may also offer
    ``expected(t (N,), rd (N, 3)) -> (N, 3)`` [N], the force it expects along a planned path without its random
    part, for plans that minimise the actuator forces, and ``statistics() -> ForceStatistics``, what the
    minimum-variance bound needs (``vgt7sim analyze --bound``; without it the task has no bound).
    """

    series: Mapping[str, Diagnostic]

    def __call__(self, t: float, tip: TipState, rng: np.random.Generator) -> ToolForce:
        """The force on the tool over the period from ``t`` [s]."""
        ...


@runtime_checkable
class Supervisor(Protocol):
    """What watches a run beside its controller and may stop the plan's clock (a task's, e.g. a drill stopped at
    breakthrough). It reads what the controller reads and reports (its observation's joints, its diagnostics),
    never the plant. Once :meth:`update` returns True the loop slows the reference to a hold along the plan over
    ``stop_time`` [s], holds ``hold_time`` [s] and ends the run."""

    series: Mapping[str, Diagnostic]
    stop_time: float
    hold_time: float

    def update(self, t: float, plan_time: float, q: np.ndarray, diagnostics: Mapping[str, object]) -> bool:
        """One control period at loop time ``t``, the reference at ``plan_time`` along the plan: True to stop (and
        from then on)."""
        ...

    def record(self, series: Mapping[str, np.ndarray], k: int) -> None:
        """Write its declared series at sample ``k``."""
        ...


@dataclass(frozen=True)
class Column:
    """A column of a task's table: the metric ``key`` of its summary block, the header, and the decimals shown."""

    key: str
    header: str
    digits: int = 2


@dataclass(frozen=True)
class Overlay:
    """What a render draws for a task, beside the desired path and the tip's trace (all in {0}).

    Attributes:
        boxes: ``(centre (3,) [m], rotation (3, 3), half sizes (3,) [m], rgba)`` each.
        lines: ``(points (n, 3) [m], rgba, width [px])`` each.
        tool: ``(length [m], radius [m], rgba)`` of a tool drawn from the tip back along the recorded tool axis.
        axis: ``(origin (3,) [m], direction (3,), planned depth [m])``: the frame shows the tip's depth along the
            axis from the origin and its distance from the axis.
    """

    boxes: tuple = ()
    lines: tuple = ()
    tool: tuple | None = None
    axis: tuple | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (for the run's summary, which a render reads)."""

        def arr(x):
            return np.asarray(x, dtype=float).tolist()

        return {"boxes": [{"centre": arr(c), "rotation": arr(r), "half_sizes": arr(h), "rgba": arr(k)}
                          for c, r, h, k in self.boxes],
                "lines": [{"points": arr(p), "rgba": arr(k), "width": float(w)} for p, k, w in self.lines],
                "tool": None if self.tool is None else {"length": float(self.tool[0]), "radius": float(self.tool[1]),
                                                        "rgba": arr(self.tool[2])},
                "axis": None if self.axis is None else {"origin": arr(self.axis[0]), "direction": arr(self.axis[1]),
                                                        "planned_depth_m": float(self.axis[2])}}


class Task:
    """The base of every task (see the module docstring); a subclass sets :attr:`name` and :attr:`path`.

    Attributes:
        name: the task's name (run labels, tables).
        case: the case study whose controller settings apply (1 or 2).
        columns: the columns of its table (keys of :meth:`metrics`), none by default.
        timing: ``fixed`` or ``fit`` (see below).
    """

    name: str = "task"
    case: int = 2
    columns: ClassVar[tuple[Column, ...]] = ()
    #: ``fixed``: the path's timing is the task's; ``fit``: on limited hardware a run takes the fastest timing of
    #: the path whose forces keep their headroom (:mod:`vgt7sim.planning.time_scaling`).
    timing: ClassVar[str] = "fixed"

    @property
    def path(self) -> TipPath:
        """The tip path to follow (with the tool axis, where the task holds one)."""
        raise NotImplementedError(f"task {self.name!r} must define its path")

    def force_model(self) -> ForceModel | None:
        """A new force model for one run (None: no force on the tool)."""
        return None

    def slower(self, share: float) -> Task | None:
        """The same task with its feed slowed to ``share`` (0, 1) of its own, for a plan that asks more than the
        drives give (None: the task's timing is fixed). A task may also give ``feed_description() -> str``, what
        its slower feed is in a line, for ``run --strict``'s message."""
        return None

    def supervisor(self, model, period: float) -> Supervisor | None:
        """A new supervisor for one run that applies the task's forces (None: the plan runs as planned), given the
        controller's dynamics model and the control period."""
        return None

    def metrics(self, series: Mapping[str, np.ndarray]) -> dict | None:
        """The task's block of the run's summary, from its recorded series (None: no block)."""
        return None

    def overlay(self) -> Overlay | None:
        """What a render draws for the task (None: nothing beyond the paths)."""
        return None

    def figure(self, runs: Mapping[str, Mapping[str, np.ndarray]], metrics: Mapping[str, dict],
               color: Callable[[str, int], str]):
        """A matplotlib figure comparing runs of the task (series and metric blocks by controller name), or None.

        ``color(name, i)`` is the colour of the i-th run, named ``name``.
        """
        return None

    def label(self, controller: str, forces: bool) -> str:
        """The run's label (its directory's name), e.g. ``mytask_cfc`` (``mytask_cfc_no_forces`` without forces)."""
        return f"{self.name}_{controller}" + ("" if forces else "_no_forces")

    @property
    def key(self) -> object:
        """What the run's plan depends on of the task (hashable): runs of equal keys share one plan. The task itself
        by default (a frozen dataclass compares by value, a plain class by identity)."""
        return self
