"""Named settings of the MuJoCo plant: time step, integrator and constraint softness.

These are not properties of the machine (those live in :class:`vgt7sim.Params`) but of the
simulation that stands in for it. They are written into the generated MJCF, applied at load
time, and recorded in every run summary (architecture rule 5). The defaults were chosen by
``experiments/stiffness_study.py``; see ``docs/stiffness.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from vgt7sim.errors import ParameterError, UnknownNameError, check_fields

INTEGRATORS = ("euler", "implicitfast", "implicit", "rk4", "discrete")
SOLVERS = ("newton", "cg", "pgs")


#: The finest plant time step [s], the slowest control period [s], and the most plant steps a control period.
MIN_TIMESTEP = 1.0e-6
MAX_CONTROL_PERIOD = 0.1
MAX_SUBSTEPS = 1000


@dataclass(frozen=True)
class PlantSettings:
    """Simulation settings of the plant.

    Attributes:
        timestep: plant time step [s]; must divide ``control_period``.
        control_period: controller period, zero-order hold [s] (spec: 1 kHz).
        integrator: MuJoCo integrator name (one of :data:`INTEGRATORS`).
        solver: MuJoCo constraint solver (one of :data:`SOLVERS`).
        tolerance: solver tolerance [-].
        iterations: maximum solver iterations.
        eq_timeconst: equality-constraint time constant (solref[0]) [s].
        eq_dampratio: equality-constraint damping ratio (solref[1]) [-].
        eq_solimp: equality-constraint impedance (solimp: dmin, dmax, width [m], mid, power).
        runaway_tip_error: a tip error beyond this is a runaway, a :class:`~vgt7sim.DivergenceError` naming the time
            [m] (an honest run stays under about 6 mm: an uncalibrated robot in the geometric Monte Carlo).
        runaway_joint_margin: a joint beyond its limits by more than this fraction of its range is a runaway [-].
    """

    timestep: float = 1.0e-4
    control_period: float = 1.0e-3
    integrator: str = "discrete"
    solver: str = "newton"
    tolerance: float = 1.0e-10
    iterations: int = 100
    eq_timeconst: float = 2.0e-4
    eq_dampratio: float = 1.0
    eq_solimp: tuple[float, float, float, float, float] = (0.9999, 0.9999, 0.001, 0.5, 2.0)
    runaway_tip_error: float = 0.05
    runaway_joint_margin: float = 0.1

    def __post_init__(self) -> None:
        for name in ("timestep", "control_period", "tolerance", "eq_timeconst", "eq_dampratio", "runaway_tip_error",
                     "runaway_joint_margin"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"PlantSettings.{name} must be a finite number > 0, got {value!r}")
        if self.integrator not in INTEGRATORS:
            raise UnknownNameError("integrator", self.integrator, INTEGRATORS)
        if self.solver not in SOLVERS:
            raise UnknownNameError("solver", self.solver, SOLVERS)
        if self.timestep < MIN_TIMESTEP:
            raise ParameterError(f"PlantSettings.timestep = {self.timestep!r} s must be >= {MIN_TIMESTEP:g} s (a finer "
                                 "step would take hours a run)")
        if self.control_period > MAX_CONTROL_PERIOD:
            raise ParameterError(f"PlantSettings.control_period = {self.control_period!r} s must be <= "
                                 f"{MAX_CONTROL_PERIOD:g} s (a slower control rate holds no tool)")
        ratio = self.control_period / self.timestep
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ParameterError(
                f"PlantSettings.timestep = {self.timestep!r} s must divide control_period = "
                f"{self.control_period!r} s into a whole number of steps"
            )
        if round(ratio) > MAX_SUBSTEPS:
            raise ParameterError(f"PlantSettings.timestep = {self.timestep!r} s makes {round(ratio)} plant steps a "
                                 f"control period; at most {MAX_SUBSTEPS} (a timestep >= "
                                 f"{self.control_period / MAX_SUBSTEPS:g} s)")
        if len(self.eq_solimp) != 5 or not all(0 < x < 1 for x in self.eq_solimp[:2]):
            raise ParameterError(f"PlantSettings.eq_solimp must be 5 numbers with 0 < dmin, dmax < 1, "
                                 f"got {self.eq_solimp!r}")
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, int) or not 1 <= self.iterations <= 10000:
            raise ParameterError(f"PlantSettings.iterations must be an integer in [1, 10000], got {self.iterations!r}")

    @property
    def substeps(self) -> int:
        """Plant steps per control period."""
        return int(round(self.control_period / self.timestep))

    def replace(self, **changes: Any) -> PlantSettings:
        """A copy with some fields replaced (validated; an unknown field is an error listing them)."""
        check_fields("PlantSettings", changes, (f.name for f in dataclasses.fields(self)))
        return dataclasses.replace(self, **changes)

    def halved(self) -> PlantSettings:
        """The same settings at half the time step (solref scaled with it), for convergence checks."""
        return self.replace(timestep=self.timestep / 2, eq_timeconst=self.eq_timeconst / 2)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every setting."""
        return dataclasses.asdict(self)
