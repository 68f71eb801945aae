"""A tip path from a user's file (:mod:`vgt7sim.planning.path_files`) followed under a case study's settings: the
case's gains, GA bounds and threshold, and its eq 16 forces when they are on."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from vgt7sim.planning.path_files import load_path, path_timing
from vgt7sim.planning.paths import TipPath
from vgt7sim.tasks.base import Task
from vgt7sim.tasks.cases import case_study
from vgt7sim.tasks.forces import CuttingForce


@dataclass(frozen=True)
class PathFileTask(Task):
    """The path of ``file`` (``.csv`` or ``.toml``) under case ``number`` (labels ``case2_cfc_forces_mypath``).

    The file is read when the task is made, so that a malformed one is named before anything runs.
    """

    file: str
    number: int = 1
    _path: TipPath = field(init=False, repr=False, compare=False)
    _timing: str = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        case_study(self.number)
        object.__setattr__(self, "_path", load_path(self.file))
        object.__setattr__(self, "_timing", path_timing(self.file))

    @property
    def timing(self) -> str:  # type: ignore[override]
        """The path file's ``timing``: ``fixed``, or ``fit`` (the fastest its drives allow, on limited hardware)."""
        return self._timing

    @property
    def name(self) -> str:  # type: ignore[override]
        return f"case{self.number}_{Path(self.file).stem}"

    @property
    def case(self) -> int:  # type: ignore[override]
        return self.number

    @property
    def path(self) -> TipPath:
        return self._path

    def force_model(self) -> CuttingForce:
        return CuttingForce(case_study(self.number).forces)

    def label(self, controller: str, forces: bool) -> str:
        return f"case{self.number}_{controller}" + ("_forces" if forces else "") + f"_{Path(self.file).stem}"
