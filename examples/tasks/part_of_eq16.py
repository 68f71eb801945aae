"""Case 2 with one part of eq 16's force: a user's task in one file (``--task examples/tasks/part_of_eq16.py:
PartOfEq16``), used by ``experiments/lqg_attempts.py`` and ``experiments/bound_pareto.py``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from vgt7sim.tasks.case_task import CaseTask
from vgt7sim.tasks.cases import case_study
from vgt7sim.tasks.forces import CuttingForce


@dataclass(frozen=True)
class PartOfEq16(CaseTask):
    """A case with one part of eq 16's force: ``cutting`` (``-F0 V/|V|`` alone), ``white`` (the uniform draw alone)
    or ``both`` (the case's own)."""

    part: str = "both"

    def force_model(self) -> CuttingForce:
        f = case_study(self.number).forces
        return CuttingForce({"cutting": dataclasses.replace(f, eta=0.0), "white": dataclasses.replace(f, f0=0.0),
                             "both": f}[self.part])


