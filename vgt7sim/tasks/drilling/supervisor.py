"""A drilling supervisor that stops the feed where the far cortex gives way, as a surgeon does.

It reads what the hardware lets a controller read, never the plant: the controller's disturbance estimate (the
``disturbance`` diagnostic of ``dob`` and ``dob-hw``, the acceleration no commanded force explains, (7,)
[m/s^2, rad/s^2]). The joint force that explains it is ``M(q) d``; the tool force that explains that is the least
squares solution of ``J^T f = M d``, and the thrust estimate is ``-a . f`` along the drill axis ``a``, low-passed
at :data:`CUTOFF_HZ` (a filtered force signal: Ong and Bouazza-Marouf, Mechatronics 1999).

Armed once the planned depth enters the breakthrough window (the far cortex may end there; the thrust also drops
where the point leaves the near cortex, which must not stop the drill), it takes the filtered thrust's level at
arming and its peak since, and calls breakthrough when the estimate falls below ``(1 - detection_drop)`` of that
peak. The loop then stops the feed: the plan's clock slows from 1 to 0 over the task's ``ramp_time`` (a smooth
stop along the planned path), the tool holds for the task's ``dwell``, and the run ends there, the retract left to
the surgeon.

A controller without a disturbance estimate gives the supervisor nothing to read: the run warns once and follows
its plan to the end.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control.base import Diagnostic

#: The low pass of the thrust estimate [Hz].
CUTOFF_HZ = 50.0
#: The least peak of the thrust estimate [N] at which a drop is taken for breakthrough (below it: noise).
MIN_PEAK = 3.0


class BreakthroughStop:
    """The supervisor of a :class:`~vgt7sim.tasks.drilling.task.DrillingTask` with ``stop_on_breakthrough``.

    Args:
        task: the task.
        model: the controller's dynamics model (for ``M`` and ``J``; the supervisor sits beside the controller).
        period: the control period [s].
    """

    #: the controller's diagnostic it reads
    reads: ClassVar[str] = "disturbance"
    series: ClassVar[dict[str, Diagnostic]] = {"thrust_estimate": Diagnostic(unit="N"),
                                               "breakthrough_detected": Diagnostic(dtype="bool", default=False),
                                               "plan_time": Diagnostic(unit="s")}

    def __init__(self, task, model, period: float) -> None:
        self.task, self.model, self.period = task, model, period
        self._a = task.axis_vector
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * CUTOFF_HZ * period)
        window = task.breakthrough_window
        self._arm_depth = window[0] if window is not None else task.breakthrough_depth - task.point_length
        self.reset()

    def reset(self) -> None:
        self.estimate = 0.0
        self.peak = 0.0
        self.armed = False
        self.detected_at: float | None = None
        self.blind = False

    @property
    def stop_time(self) -> float:
        """How long the feed takes to stop [s] (the task's ramp)."""
        return self.task.ramp_time

    @property
    def hold_time(self) -> float:
        """How long the tool holds once stopped before the run ends [s] (the task's dwell)."""
        return self.task.dwell

    def record(self, series, k: int) -> None:
        """Write this period's values into the run's series at sample ``k``."""
        series["thrust_estimate"][k] = self.estimate
        series["breakthrough_detected"][k] = self.detected_at is not None

    def update(self, t: float, plan_time: float, q: np.ndarray, diagnostics) -> bool:
        """One control period: the estimate from the controller's ``diagnostics`` at the measured joints ``q``, the
        reference at ``plan_time`` [s]; True once breakthrough is called (and from then on)."""
        if self.detected_at is not None:
            return True
        d = diagnostics.get(self.reads)
        if d is None:
            self.blind = True
            return False
        terms = self.model.terms(np.asarray(q, dtype=float), np.zeros(7), check=False)
        tau = la.matmul(terms.mass_matrix, np.asarray(d, dtype=float))
        jac = terms.tip_jacobian  # (3, 7)
        f = la.solve(la.matmul(jac, jac.T), la.matmul(jac, tau))
        thrust = -la.dot(self._a, f)
        self.estimate += self._alpha * (thrust - self.estimate)
        if not self.armed and self.task.planned_depth(plan_time) >= self._arm_depth:
            self.armed, self.peak = True, self.estimate
        if self.armed:
            self.peak = max(self.peak, self.estimate)
            if self.peak >= MIN_PEAK and self.estimate < (1.0 - self.task.detection_drop) * self.peak:
                self.detected_at = t
                return True
        return False
