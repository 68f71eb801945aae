"""Study specifications: what a mismatch study runs (kind, case, controllers, factors, levels or distributions),
read from a TOML file or built on the command line, and validated as a whole before any trial runs."""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vgt7sim.calibration.files import load_model_drive, load_model_params
from vgt7sim.control import registry
from vgt7sim.control.registry import CONTROLLERS
from vgt7sim.errors import ParameterError, StudyFileError, UnknownNameError, Vgt7Error, check_seed
from vgt7sim.files import TomlTable, check_name, read_toml
from vgt7sim.plugins import is_reference
from vgt7sim.sim.spec import RunSpec
from vgt7sim.studies.factors import FACTORS, factor
from vgt7sim.tasks.cases import CASES

KINDS = ("sweep", "montecarlo")
#: The most levels of a sweep, samples of a Monte Carlo and trials of one study (a trial takes seconds to a minute).
MAX_LEVELS = 10_000
MAX_SAMPLES = 100_000
MAX_TRIALS = 100_000
TARGETS = ("plant", "model", "both")
DISTRIBUTIONS = ("normal", "uniform")
METRICS = ("max_error_mm", "rms_error_mm", "max_error_after_transient_mm", "max_leg_force_N", "scm_active_steps",
           "scm_activations", "max_loop_violation_um")


@dataclass(frozen=True)
class Distribution:
    """A Monte Carlo distribution of one factor's level, in the factor's unit.

    ``normal``: ``mean``, ``std`` (clipped to the factor's range); ``uniform``: ``low``, ``high``.
    """

    kind: str
    mean: float = 0.0
    std: float = 0.0
    low: float = 0.0
    high: float = 0.0

    @classmethod
    def normal(cls, mean: float, std: float) -> Distribution:
        return cls("normal", mean=mean, std=std)

    @classmethod
    def uniform(cls, low: float, high: float) -> Distribution:
        return cls("uniform", low=low, high=high)

    def sample(self, rng: np.random.Generator, lo: float, hi: float) -> float:
        if self.kind == "normal":
            return float(np.clip(rng.normal(self.mean, self.std), lo, hi))
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class Trial:
    """One closed-loop run of a study."""

    index: int
    controller: str
    levels: dict[str, float]
    seed: int

    @property
    def id(self) -> str:
        return f"{self.index:05d}_{re.sub(r'[^A-Za-z0-9_.-]+', '_', self.controller)}"


@dataclass(frozen=True)
class Study:
    """A mismatch study.

    Attributes:
        kind: ``sweep`` (one factor over given levels) or ``montecarlo`` (several factors sampled).
        case: case study (1 or 2).
        controllers: controllers to compare.
        forces: external forces on or off.
        perturb: what is perturbed: ``plant`` (controller keeps its nominal model, or is told the study's hardware),
            ``model`` (the controller's model, or what it is told of its hardware), or ``both`` (a changed robot
            that the controller knows).
        seed: seed of the runs and of the Monte Carlo sampling.
        factor: the swept factor (sweep).
        levels: its levels (sweep).
        distributions: factor -> distribution (Monte Carlo).
        samples: number of Monte Carlo samples.
        duration: simulate only the first T seconds (None: whole path).
        name: a label.
        path: a ``.csv`` or ``.toml`` tip-path file to follow instead of the case's (:mod:`vgt7sim.planning.path_files`;
            in a study file, relative to the file).
        task: a task to run instead of the case (a name, a task file or ``FILE.py:Class``,
            :mod:`vgt7sim.tasks.registry`; in a study file, a file relative to the study file); its metrics join the
            table.
        hardware: the hardware profile of every trial (a name or a hardware file, :mod:`vgt7sim.hardware`).
        model_params: a calibrated parameter file (:func:`vgt7sim.calibration.load_model_params`): the controller's
            model every trial starts from instead of the nominal one; with a ``[drive]`` table (``vgt7sim
            identify``), the drive every trial's controller is told, in the study's profile.
    """

    kind: str = "sweep"
    case: int = 1
    controllers: tuple[str, ...] = ("cfc", "scm")
    forces: bool = False
    perturb: str = "plant"
    seed: int = 0
    factor: str | None = None
    levels: tuple[float, ...] = ()
    distributions: dict[str, Distribution] = field(default_factory=dict)
    samples: int = 0
    duration: float | None = None
    name: str = ""
    path: str | None = None
    task: str | None = None
    hardware: str = "ideal"
    model_params: str | None = None

    @property
    def metrics(self) -> tuple[str, ...]:
        """The columns of a trial's result: :data:`METRICS`, and those of the task's table on a task."""
        if self.task is None:
            return METRICS
        task = RunSpec(case=self.case, task=self.task).resolved.task
        return METRICS + tuple(c.key for c in getattr(task, "columns", ()))

    def validate(self) -> Study:
        """Raise :class:`StudyFileError` / :class:`UnknownNameError` naming the bad entry."""
        if self.kind not in KINDS:
            raise UnknownNameError("study kind", self.kind, KINDS)
        if self.case not in CASES:
            raise UnknownNameError("case", self.case, [str(c) for c in CASES])
        if isinstance(self.controllers, str) or not isinstance(self.controllers, tuple | list) or not all(
                isinstance(c, str) for c in self.controllers):
            raise StudyFileError(f"controllers must be a list of names (e.g. ['cfc', 'scm']), got {self.controllers!r}")
        if not self.controllers:
            raise StudyFileError("controllers: give at least one of " + ", ".join(CONTROLLERS))
        for c in self.controllers:
            registry.controller_class(c)  # a shipped name, or a FILE.py:Class / module:Class that loads and follows the interface
        if self.perturb not in TARGETS:
            raise UnknownNameError("perturb target", self.perturb, TARGETS)
        try:
            check_seed(self.seed)
        except ParameterError as exc:
            raise StudyFileError(str(exc)) from None
        self._validate_pairs()
        if self.duration is not None and (isinstance(self.duration, bool) or not isinstance(self.duration, int | float)
                                          or not (math.isfinite(self.duration) and self.duration > 0)):
            raise StudyFileError(f"duration must be a number > 0 [s], got {self.duration!r}")
        try:  # the path, task or hardware file read, and the duration checked against the path, before any trial
            RunSpec(case=self.case, path=self.path, task=self.task, duration=self.duration,
                    hardware=self.hardware).validate()
        except Vgt7Error as exc:
            raise StudyFileError(str(exc)) from None
        if self.model_params is not None:
            try:
                load_model_params(self.model_params)
                load_model_drive(self.model_params)
            except Vgt7Error as exc:
                raise StudyFileError(str(exc)) from None
        if len(set(self.controllers)) != len(self.controllers):
            twice = next(c for c in self.controllers if self.controllers.count(c) > 1)
            raise StudyFileError(f"controllers: {twice!r} is given twice (each trial file is named by its controller)")
        if self.kind == "sweep":
            if self.factor is None:
                raise StudyFileError("a sweep needs a factor; valid: " + ", ".join(FACTORS))
            f = factor(self.factor)
            if not self.levels:
                raise StudyFileError(f"a sweep of {self.factor} needs at least one level")
            if len(self.levels) > MAX_LEVELS:
                raise StudyFileError(f"a sweep takes at most {MAX_LEVELS} levels, got {len(self.levels)}")
            for lv in self.levels:
                if isinstance(lv, bool) or not isinstance(lv, int | float) or not (math.isfinite(lv)
                                                                                 and f.low <= lv <= f.high):
                    raise StudyFileError(f"level {lv!r} of {self.factor} is outside [{f.low:g}, {f.high:g}] {f.unit}")
                if f.integer and lv != round(lv):
                    raise StudyFileError(f"level {lv!r} of factor {self.factor} must be a whole number [{f.unit}]")
            twice = sorted({lv for lv in self.levels if self.levels.count(lv) > 1})
            if twice:
                raise StudyFileError(f"level {twice[0]:g} of {self.factor} is given twice (each trial file is named by "
                                     "its level's index; a repeated level repeats a run)")
        else:
            if not self.distributions:
                raise StudyFileError("a Monte Carlo study needs at least one factor distribution")
            for name, d in self.distributions.items():
                factor(name)
                if d.kind not in DISTRIBUTIONS:
                    raise UnknownNameError(f"distribution of {name}", d.kind, DISTRIBUTIONS)
                if d.kind == "normal" and not d.std >= 0:
                    raise StudyFileError(f"{name}: std must be >= 0, got {d.std!r}")
                if d.kind == "uniform" and not d.low <= d.high:
                    raise StudyFileError(f"{name}: uniform needs low <= high, got {d.low!r}, {d.high!r}")
                _check_within(name, d)
            if isinstance(self.samples, bool) or not isinstance(self.samples, int) or not 1 <= self.samples <= MAX_SAMPLES:
                raise StudyFileError(f"samples must be an integer in [1, {MAX_SAMPLES}], got {self.samples!r}")
        trials = (len(self.levels) if self.kind == "sweep" else self.samples) * len(self.controllers)
        if trials > MAX_TRIALS:
            raise StudyFileError(f"the study has {trials} trials; at most {MAX_TRIALS} are run (split it)")
        return self

    def _validate_pairs(self) -> None:
        """Factors that act only together with another: a study of one without the other changes nothing."""
        names = set(self.factor_names) - {None}
        if "payload_offset" in names and "payload_mass" not in names:
            raise StudyFileError("payload_offset moves the tip payload, whose mass is 0 kg in the nominal parameters: "
                                 "vary payload_mass too (a Monte Carlo over both), or the trials are all the same")

    def trials(self) -> list[Trial]:
        """Every trial, in a fixed order (levels or samples, then controllers)."""
        self.validate()
        points: list[dict[str, float]]
        if self.kind == "sweep":
            points = [{self.factor: float(lv)} for lv in self.levels]  # type: ignore[dict-item]
        else:
            rng = sampler(self.seed)
            points = [draw_levels(self.distributions, rng) for _ in range(self.samples)]
        out = []
        for i, lv in enumerate(points):
            for c in self.controllers:
                out.append(Trial(index=i, controller=c, levels=lv, seed=self.seed))
        return out

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["distributions"] = {k: asdict(v) for k, v in self.distributions.items()}
        if d["task"] is None:  # a study without a task keeps the fingerprint it had before tasks existed
            del d["task"]
        if d["hardware"] == "ideal":  # likewise without hardware
            del d["hardware"]
        if d["model_params"] is None:  # and without a calibrated model
            del d["model_params"]
        return d

    def fingerprint(self) -> str:
        """A hash of the study's content (a results directory belongs to one study)."""
        return hashlib.sha256(json.dumps(self.as_dict(), sort_keys=True).encode()).hexdigest()[:16]

    @property
    def factor_names(self) -> list[str]:
        return [self.factor] if self.kind == "sweep" else list(self.distributions)  # type: ignore[list-item]


# ----------------------------------------------------------------------------- parsing
def _check_within(name: str, d: Distribution) -> None:
    """A distribution whose draws stay inside its factor's range (a normal's to four standard deviations): a draw
    outside would be clipped to the range, and the study would not be the one its file says."""
    f = factor(name)
    lo, hi = (d.low, d.high) if d.kind == "uniform" else (d.mean - 4.0 * d.std, d.mean + 4.0 * d.std)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < f.low or hi > f.high:
        what = f"uniform [{d.low:g}, {d.high:g}]" if d.kind == "uniform" else \
            f"normal (mean {d.mean:g}, std {d.std:g}: its draws reach [{lo:g}, {hi:g}] to 4 std)"
        raise StudyFileError(f"{name}: the {what} reaches outside the factor's range [{f.low:g}, {f.high:g}] {f.unit}, "
                             "where its draws would be clipped; narrow it")


def sampler(seed: int) -> np.random.Generator:
    """The random stream of a Monte Carlo study with ``seed``: sample i is the i-th :func:`draw_levels` from it."""
    return np.random.default_rng(np.random.SeedSequence([seed, 1]))


def draw_levels(distributions: Mapping[str, Distribution], rng: np.random.Generator) -> dict[str, float]:
    """One Monte Carlo sample: each factor's level drawn from its distribution, in the order given, within the
    factor's range (a whole number for an integer factor)."""
    return {name: _whole(factor(name), d.sample(rng, factor(name).low, factor(name).high))
            for name, d in distributions.items()}


def _whole(f, level: float) -> float:
    """A sampled level, rounded to a whole number for a factor whose levels are (a computation delay)."""
    return float(round(level)) if f.integer else level


def parse_levels(text: str) -> tuple[float, ...]:
    """``"-30:30:7"`` (start:stop:count, inclusive) or ``"0,10,20"``."""
    try:
        if ":" in text:
            a, b, n = text.split(":")
            start, stop, count = float(a), float(b), int(n)
            if count < 1:
                raise ValueError
        else:
            return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise StudyFileError(f"levels must look like START:STOP:COUNT or a,b,c; got {text!r}") from None
    if count > MAX_LEVELS:
        raise StudyFileError(f"levels {text!r} asks for {count} levels; a sweep takes at most {MAX_LEVELS}")
    return tuple(float(x) for x in np.linspace(start, stop, count))


_STUDY_KEYS = {"name", "kind", "case", "controllers", "forces", "perturb", "seed", "duration", "path", "task", "hardware",
               "model_params"}
_TOP_KEYS = {"study", "sweep", "montecarlo"}


def _distribution(name: str, spec: TomlTable) -> Distribution:
    """The distribution of factor ``name`` from its ``[montecarlo.factors.NAME]`` table."""
    factor(name)
    kind = spec.string("distribution", "normal", choices=DISTRIBUTIONS)
    if kind == "normal":
        spec.check_keys({"distribution", "mean", "std"})
        return Distribution.normal(spec.number("mean", 0.0), spec.number("std", 0.0, lower=0.0))
    spec.check_keys({"distribution", "low", "high"})
    return Distribution.uniform(spec.number("low"), spec.number("high"))


def _relative(path: Path, value: str | None) -> str | None:
    """A file named in a study file, relative to it (a shipped name or a module reference as it is)."""
    if value is None:
        return None
    if is_reference(value):
        where, _, cls = value.rpartition(":")
        return f"{path.parent / where}:{cls}" if where.endswith(".py") and not Path(where).is_absolute() else value
    if value.lower().endswith((".toml", ".csv")) and not Path(value).is_absolute():
        return str(path.parent / value)
    return value


def load_study(path: Path | str) -> Study:
    """Read a TOML study file (see ``experiments/studies/*.toml``).

    Raises:
        StudyFileError: a malformed file, naming the key and the valid choices (or the type expected).
        UnknownNameError: an unknown factor, controller, case or distribution.
    """
    path = Path(path)
    doc = read_toml(path, what="study file", error=StudyFileError)
    doc.check_keys(_TOP_KEYS)
    s = doc.table("study")
    s.check_keys(_STUDY_KEYS)
    kind = s.string("kind", "sweep", choices=KINDS)
    name = s.string("name", path.stem)
    check_name(f"study file {path}: [study]", name, error=StudyFileError, spaces=True)
    duration = s.number("duration", None, positive=True)
    controllers = tuple(_relative(path, c) for c in s.strings("controllers", ("cfc", "scm")))
    common = dict(name=name, kind=kind, case=s.integer("case", 1), controllers=controllers,
                  forces=s.boolean("forces", False), perturb=s.string("perturb", "plant", choices=TARGETS),
                  seed=s.integer("seed", 0, lower=0), duration=duration,
                  path=_relative(path, s.string("path", None)), task=_relative(path, s.string("task", None)),
                  hardware=_relative(path, s.string("hardware", "ideal")),
                  model_params=_relative(path, s.string("model_params", None)))
    other = {"sweep": "montecarlo", "montecarlo": "sweep"}[kind]
    if other in doc:
        raise StudyFileError(f"study file {path}: a {kind} study has no [{other}] table (kind = \"{other}\" would use "
                             "it); remove one of them")
    if kind == "sweep":
        if "sweep" not in doc:
            raise StudyFileError(f"study file {path}: a sweep needs a [sweep] table with keys factor, levels")
        sw = doc.table("sweep")
        sw.check_keys({"factor", "levels"})
        levels = sw.get("levels")
        levels = parse_levels(levels) if isinstance(levels, str) else sw.vector("levels")
        study = Study(**common, factor=sw.string("factor"), levels=levels)
    else:
        if "montecarlo" not in doc:
            raise StudyFileError(f"study file {path}: a Monte Carlo study needs a [montecarlo] table with keys "
                                 "samples, factors")
        mc = doc.table("montecarlo")
        mc.check_keys({"samples", "factors"})
        factors = mc.table("factors", None)
        dists = {} if factors is None else {k: _distribution(k, factors.table(k)) for k in factors.keys()}
        study = Study(**common, distributions=dists, samples=mc.integer("samples", 0, lower=1))
    try:
        return study.validate()
    except StudyFileError as exc:
        raise StudyFileError(f"study file {path}: {exc}") from None
