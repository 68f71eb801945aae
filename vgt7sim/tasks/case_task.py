"""The paper's case studies as run tasks: the case's tip path, with eq 16's forces when they are on."""

from __future__ import annotations

from dataclasses import dataclass

from vgt7sim.planning.paths import TipPath
from vgt7sim.tasks.base import Task
from vgt7sim.tasks.cases import case_study
from vgt7sim.tasks.forces import CuttingForce


@dataclass(frozen=True)
class CaseTask(Task):
    """Case study ``number`` as a run's task: its tip path, with eq 16's cutting and disturbance forces when the
    run's forces are on (labels ``case2_scm``, ``case2_scm_forces``)."""

    number: int = 1

    def __post_init__(self) -> None:
        case_study(self.number)  # an unknown case is named here

    @property
    def name(self) -> str:  # type: ignore[override]
        return f"case{self.number}"

    @property
    def case(self) -> int:  # type: ignore[override]
        return self.number

    @property
    def path(self) -> TipPath:
        return case_study(self.number).path

    def force_model(self) -> CuttingForce:
        return CuttingForce(case_study(self.number).forces)

    def label(self, controller: str, forces: bool) -> str:
        return f"case{self.number}_{controller}" + ("_forces" if forces else "")
