"""The paper's two case studies with the spec's constants, and what the paper reports.

``case_study(1)`` and ``case_study(2)`` return frozen :class:`CaseStudy` objects: tip path,
fixed CFC gains, GA gain bounds, SCM threshold and the external-force model. Items the paper
does not give are the spec's *(assumed)* values. A case study as a run's task is
:class:`~vgt7sim.tasks.case_task.CaseTask`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from vgt7sim.errors import UnknownNameError
from vgt7sim.planning.paths import Lissajous, TipPath, Waypoints
from vgt7sim.tasks.forces import ExternalForces


@dataclass(frozen=True)
class PaperResult:
    """Figures the paper reports for a case (max tracking error [mm]); None where it gives none."""

    cfc_max_mm: float | None = None
    scm_max_mm: float | None = None
    cfc_max_forces_mm: float | None = None
    scm_bound_mm: float | None = None
    scm_bound_forces_mm: float | None = None
    note: str = ""


@dataclass(frozen=True)
class CaseStudy:
    """One case study of the paper.

    Attributes:
        number: 1 or 2.
        name: short title.
        path: the desired tip path.
        kp: fixed diagonal position gain of CFC [1/s^2] (Kp = kp I7).
        kv: fixed diagonal velocity gain of CFC [1/s] (Kv = kv I7).
        kp_bounds: GA bounds of every element of Kp [1/s^2].
        kv_bounds: GA bounds of every element of Kv [1/s].
        threshold: SCM switching threshold on |e| [m].
        forces: the external-force model used when forces are on.
        force_variants: which force settings the main job runs (False: none, True: on).
        paper: what the paper reports.
    """

    number: int
    name: str
    path: TipPath
    kp: float
    kv: float
    kp_bounds: tuple[float, float]
    kv_bounds: tuple[float, float]
    threshold: float = 2.0e-4
    forces: ExternalForces = field(default_factory=ExternalForces)
    force_variants: tuple[bool, ...] = (False,)
    paper: PaperResult = field(default_factory=PaperResult)


CASE_1 = CaseStudy(
    number=1,
    name="closed spatial curve",
    path=Lissajous(centre=(0.0, 0.0, 0.60), amplitude=(0.05, 0.05, 0.02)),
    kp=5.0e3,
    kv=3.0e2,
    kp_bounds=(0.0, 5.0e3),
    kv_bounds=(0.0, 3.0e2),
    force_variants=(False,),
    paper=PaperResult(cfc_max_mm=0.53, scm_max_mm=0.48,
                      note="both below 0.2 mm after the first instants; no external forces"),
)

CASE_2 = CaseStudy(
    number=2,
    name="two straight segments, cubic time scaling",
    path=Waypoints(points=((-0.04, -0.04, 0.58), (0.04, 0.00, 0.63), (-0.02, 0.05, 0.60)),
                         durations=(2.0, 2.0)),
    kp=1.5e4,
    kv=6.0e2,
    kp_bounds=(0.0, 1.5e4),
    kv_bounds=(0.0, 6.0e2),
    force_variants=(False, True),
    paper=PaperResult(cfc_max_mm=0.31, cfc_max_forces_mm=0.68, scm_bound_mm=0.2, scm_bound_forces_mm=0.4,
                      note="SCM keeps |e| under 0.2 mm without forces and 0.4 mm with them, "
                           "at the price of fluctuating actuator forces"),
)

CASES = {1: CASE_1, 2: CASE_2}


def case_study(number: int | str) -> CaseStudy:
    """The case study ``number`` (1 or 2).

    Raises:
        UnknownNameError: for any other value, listing the valid ones.
    """
    try:
        key = int(number)
    except (TypeError, ValueError):
        key = None
    if key not in CASES:
        raise UnknownNameError("case", number, [str(k) for k in CASES])
    return CASES[key]
