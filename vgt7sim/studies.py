"""Model-mismatch studies: single-factor sweeps and Monte Carlo, local pool or Dask, resumable.

A :class:`Study` expands into :class:`Trial` s (one per level or sample, per controller). Each
trial perturbs the plant (``perturb = "plant"``: the controller keeps its nominal model) or the
controller's model and planner (``perturb = "model"``: MuJoCo stays nominal), runs the closed
loop and reduces it to a row of metrics. Rows are written atomically, one file per trial, as
they complete (``OUT/trials/TRIAL.json``); running the same study on the same directory again
skips what is done, so a study killed at any point loses at most the trials in flight. A trial
that fails (divergence, unreachable path) is recorded as failed with its reason; the rest go on.

Execution: in-process for one worker, a local process pool for several (``workers``), or a Dask
distributed cluster (``scheduler``: its address, or a ``distributed.Client``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vgt7sim.cases import CASES
from vgt7sim.control import CONTROLLERS
from vgt7sim.errors import StudyFileError, UnknownNameError, Vgt7Error
from vgt7sim.mismatch import FACTORS, factor, perturb
from vgt7sim.params import Params
from vgt7sim.results import atomic_write_json, atomic_write_text

KINDS = ("sweep", "montecarlo")
TARGETS = ("plant", "model")
DISTRIBUTIONS = ("normal", "uniform")
METRICS = ("max_error_mm", "rms_error_mm", "max_error_after_transient_mm", "max_leg_force_N", "scm_active_steps",
           "scm_activations", "max_loop_violation_um")


@dataclass(frozen=True)
class Distribution:
    """A Monte Carlo distribution of one factor's level.

    ``normal``: mean, std (clipped to the factor's range); ``uniform``: low, high.
    """

    kind: str
    a: float
    b: float

    def sample(self, rng: np.random.Generator, lo: float, hi: float) -> float:
        if self.kind == "normal":
            return float(np.clip(rng.normal(self.a, self.b), lo, hi))
        return float(rng.uniform(self.a, self.b))


@dataclass(frozen=True)
class Trial:
    """One closed-loop run of a study."""

    index: int
    controller: str
    levels: dict[str, float]
    seed: int

    @property
    def id(self) -> str:
        return f"{self.index:05d}_{self.controller}"


@dataclass(frozen=True)
class Study:
    """A mismatch study.

    Attributes:
        kind: ``sweep`` (one factor over given levels) or ``montecarlo`` (several factors sampled).
        case: case study (1 or 2).
        controllers: controllers to compare.
        forces: external forces on or off.
        perturb: what is perturbed: ``plant`` (controller keeps its nominal model) or ``model``.
        seed: seed of the runs and of the Monte Carlo sampling.
        factor: the swept factor (sweep).
        levels: its levels (sweep).
        distributions: factor -> distribution (Monte Carlo).
        samples: number of Monte Carlo samples.
        duration: simulate only the first T seconds (None: whole path).
        name: a label.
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

    def validate(self) -> Study:
        """Raise :class:`StudyFileError` / :class:`UnknownNameError` naming the bad entry."""
        if self.kind not in KINDS:
            raise UnknownNameError("study kind", self.kind, KINDS)
        if self.case not in CASES:
            raise UnknownNameError("case", self.case, [str(c) for c in CASES])
        if not self.controllers:
            raise StudyFileError("controllers: give at least one of " + ", ".join(CONTROLLERS))
        for c in self.controllers:
            if c not in CONTROLLERS:
                raise UnknownNameError("controller", c, CONTROLLERS)
        if self.perturb not in TARGETS:
            raise UnknownNameError("perturb target", self.perturb, TARGETS)
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise StudyFileError(f"duration must be a number > 0 [s], got {self.duration!r}")
        if self.kind == "sweep":
            if self.factor is None:
                raise StudyFileError("a sweep needs a factor; valid: " + ", ".join(FACTORS))
            f = factor(self.factor)
            if not self.levels:
                raise StudyFileError(f"a sweep of {self.factor} needs at least one level")
            for lv in self.levels:
                if not (math.isfinite(lv) and f.low <= lv <= f.high):
                    raise StudyFileError(f"level {lv!r} of {self.factor} is outside [{f.low:g}, {f.high:g}] {f.unit}")
        else:
            if not self.distributions:
                raise StudyFileError("a Monte Carlo study needs at least one factor distribution")
            for name, d in self.distributions.items():
                factor(name)
                if d.kind not in DISTRIBUTIONS:
                    raise UnknownNameError(f"distribution of {name}", d.kind, DISTRIBUTIONS)
                if d.kind == "normal" and not d.b >= 0:
                    raise StudyFileError(f"{name}: std must be >= 0, got {d.b!r}")
                if d.kind == "uniform" and not d.a <= d.b:
                    raise StudyFileError(f"{name}: uniform needs low <= high, got {d.a!r}, {d.b!r}")
            if self.samples < 1:
                raise StudyFileError(f"samples must be >= 1, got {self.samples!r}")
        return self

    def trials(self) -> list[Trial]:
        """Every trial, in a fixed order (levels or samples, then controllers)."""
        self.validate()
        points: list[dict[str, float]]
        if self.kind == "sweep":
            points = [{self.factor: float(lv)} for lv in self.levels]  # type: ignore[dict-item]
        else:
            rng = np.random.default_rng(np.random.SeedSequence([self.seed, 1]))
            points = []
            for _ in range(self.samples):
                points.append({name: d.sample(rng, factor(name).low, factor(name).high)
                               for name, d in self.distributions.items()})
        out = []
        for i, lv in enumerate(points):
            for c in self.controllers:
                out.append(Trial(index=i, controller=c, levels=lv, seed=self.seed))
        return out

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["distributions"] = {k: asdict(v) for k, v in self.distributions.items()}
        return d

    def fingerprint(self) -> str:
        """A hash of the study's content (a results directory belongs to one study)."""
        return hashlib.sha256(json.dumps(self.as_dict(), sort_keys=True).encode()).hexdigest()[:16]

    @property
    def factor_names(self) -> list[str]:
        return [self.factor] if self.kind == "sweep" else list(self.distributions)  # type: ignore[list-item]


# ----------------------------------------------------------------------------- parsing
def parse_levels(text: str) -> tuple[float, ...]:
    """``"-30:30:7"`` (start:stop:count, inclusive) or ``"0,10,20"``."""
    try:
        if ":" in text:
            a, b, n = text.split(":")
            count = int(n)
            if count < 1:
                raise ValueError
            return tuple(float(x) for x in np.linspace(float(a), float(b), count))
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise StudyFileError(f"levels must look like START:STOP:COUNT or a,b,c; got {text!r}") from None


_STUDY_KEYS = {"name", "kind", "case", "controllers", "forces", "perturb", "seed", "duration"}
_TOP_KEYS = {"study", "sweep", "montecarlo"}


def load_study(path: Path | str) -> Study:
    """Read a TOML study file (see ``experiments/studies/*.toml``).

    Raises:
        StudyFileError: a malformed file, naming the key and the valid choices.
        UnknownNameError: an unknown factor, controller, case or distribution.
    """
    import tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise StudyFileError(f"study file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise StudyFileError(f"{path}: not valid TOML: {exc}") from None

    def unknown(where: str, keys, valid) -> None:
        bad = sorted(set(keys) - set(valid))
        if bad:
            raise StudyFileError(f"{path}: unknown key {where}{bad[0]!r}; valid: {', '.join(sorted(valid))}")

    unknown("", data, _TOP_KEYS)
    s = data.get("study")
    if not isinstance(s, dict):
        raise StudyFileError(f"{path}: missing [study] table (keys: {', '.join(sorted(_STUDY_KEYS))})")
    unknown("study.", s, _STUDY_KEYS)
    kind = s.get("kind", "sweep")
    common = dict(name=str(s.get("name", path.stem)), kind=kind, case=s.get("case", 1),
                  controllers=tuple(s.get("controllers", ("cfc", "scm"))), forces=bool(s.get("forces", False)),
                  perturb=s.get("perturb", "plant"), seed=int(s.get("seed", 0)), duration=s.get("duration"))
    if kind == "sweep":
        sw = data.get("sweep")
        if not isinstance(sw, dict):
            raise StudyFileError(f"{path}: a sweep needs a [sweep] table with keys factor, levels")
        unknown("sweep.", sw, {"factor", "levels"})
        levels = sw.get("levels")
        if isinstance(levels, str):
            levels = parse_levels(levels)
        if not isinstance(levels, (list, tuple)) or not all(isinstance(x, (int, float)) for x in levels):
            raise StudyFileError(f"{path}: sweep.levels must be a list of numbers or 'START:STOP:COUNT'")
        study = Study(**common, factor=sw.get("factor"), levels=tuple(float(x) for x in levels))
    elif kind == "montecarlo":
        mc = data.get("montecarlo")
        if not isinstance(mc, dict):
            raise StudyFileError(f"{path}: a Monte Carlo study needs a [montecarlo] table with keys samples, factors")
        unknown("montecarlo.", mc, {"samples", "factors"})
        dists = {}
        for name, spec in (mc.get("factors") or {}).items():
            factor(name)
            if not isinstance(spec, dict):
                raise StudyFileError(f"{path}: montecarlo.factors.{name} must be a table")
            kind_d = spec.get("distribution", "normal")
            if kind_d == "normal":
                unknown(f"montecarlo.factors.{name}.", spec, {"distribution", "mean", "std"})
                dists[name] = Distribution("normal", float(spec.get("mean", 0.0)), float(spec.get("std", 0.0)))
            elif kind_d == "uniform":
                unknown(f"montecarlo.factors.{name}.", spec, {"distribution", "low", "high"})
                dists[name] = Distribution("uniform", float(spec["low"]), float(spec["high"]))
            else:
                raise UnknownNameError(f"distribution of {name}", kind_d, DISTRIBUTIONS)
        study = Study(**common, distributions=dists, samples=int(mc.get("samples", 0)))
    else:
        raise UnknownNameError("study kind", kind, KINDS)
    return study.validate()


# ----------------------------------------------------------------------------- one trial
_PLANS: dict[Any, Any] = {}


def run_trial(study_dict: dict[str, Any], trial_dict: dict[str, Any]) -> dict[str, Any]:
    """Run one trial and return its row (picklable in and out: runs in workers and on Dask)."""
    from vgt7sim.cases import case_study
    from vgt7sim.planner import plan
    from vgt7sim.simulate import RunSpec, desired_path, run
    from vgt7sim.study import summarize

    trial = Trial(**trial_dict)
    target = study_dict["perturb"]
    case, duration = study_dict["case"], study_dict["duration"]
    row: dict[str, Any] = {"trial": trial.id, "index": trial.index, "controller": trial.controller,
                           **{f"level_{k}": v for k, v in trial.levels.items()}}
    start = time.perf_counter()
    try:
        nominal = Params.nominal()
        perturbed = perturb(nominal, trial.levels)
        plant_params, model_params = (perturbed, nominal) if target == "plant" else (nominal, perturbed)
        key = (case, duration, model_params)
        if key not in _PLANS:
            _PLANS.clear()  # one plan per worker at a time is enough
            _PLANS[key] = plan(desired_path(case_study(case), duration), model_params)
        spec = RunSpec(case=case, controller=trial.controller, forces=study_dict["forces"], seed=trial.seed,
                       plant_params=plant_params, model_params=model_params, duration=duration)
        s = summarize(run(spec, trajectory=_PLANS[key]))
        row.update({m: s[m] for m in METRICS})
        row.update(status="ok", failure="")
    except Vgt7Error as exc:
        row.update({m: None for m in METRICS})
        row.update(status="failed", failure=f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # noqa: BLE001 - a bug in one trial must not stop the study
        row.update({m: None for m in METRICS})
        row.update(status="failed", failure=f"{type(exc).__name__}: {exc} | {traceback.format_exc(limit=3)}")
    row["wall_s"] = time.perf_counter() - start
    return row


# ----------------------------------------------------------------------------- execution
@dataclass(frozen=True)
class StudyResult:
    """The table of a finished study (rows in trial order) and where it was written."""

    study: Study
    rows: list[dict[str, Any]]
    out: Path
    ran: int
    skipped: int


def _prepare(study: Study, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    meta = out / "study.json"
    record = {"fingerprint": study.fingerprint(), "study": study.as_dict()}
    if meta.exists():
        old = json.loads(meta.read_text())
        if old.get("fingerprint") != record["fingerprint"]:
            raise StudyFileError(f"{out} holds the results of a different study (fingerprint {old.get('fingerprint')}"
                                 f", this one {record['fingerprint']}); use another --out")
    else:
        atomic_write_json(meta, record)
    (out / "trials").mkdir(exist_ok=True)


def run_study(study: Study, out: Path | str, *, workers: int = 1, scheduler: Any = None,
              progress: Callable[[str], None] | None = None) -> StudyResult:
    """Run (or resume) a study into ``out``.

    Args:
        study: the study.
        out: results directory (resumes if it holds this study's finished trials).
        workers: local processes (1: in this process).
        scheduler: a Dask scheduler address (``tcp://host:8786``) or ``distributed.Client``;
            when given, the trials run on that cluster.
        progress: called with one line per finished trial.
    """
    study.validate()
    say = progress or (lambda _m: None)
    out = Path(out)
    _prepare(study, out)
    trials = study.trials()
    done = {p.stem for p in (out / "trials").glob("*.json")}
    pending = [t for t in trials if t.id not in done]
    say(f"study {study.name or study.kind}: {len(trials)} trials, {len(trials) - len(pending)} already done, "
        f"{len(pending)} to run")
    sd = study.as_dict()
    start = time.perf_counter()
    finished = 0

    def record(row: dict[str, Any]) -> None:
        nonlocal finished
        atomic_write_json(out / "trials" / f"{row['trial']}.json", row)
        finished += 1
        rate = finished / max(time.perf_counter() - start, 1e-9)
        eta = (len(pending) - finished) / rate if rate > 0 else float("nan")
        metric = "failed: " + row["failure"][:80] if row["status"] != "ok" else f"max |e| {row['max_error_mm']:.4f} mm"
        say(f"[{finished}/{len(pending)}] {row['trial']} {row['controller']} "
            f"{ {k[6:]: round(v, 4) for k, v in row.items() if k.startswith('level_')} }: {metric}  (ETA {eta:.0f} s)")

    payloads = [(sd, asdict(t)) for t in pending]
    if scheduler is not None:
        _run_dask(scheduler, payloads, record)
    elif workers <= 1:
        for p in payloads:
            record(run_trial(*p))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(run_trial, *p) for p in payloads}
            while futures:
                finished_now, futures = wait(futures, return_when=FIRST_COMPLETED)
                for f in finished_now:
                    record(f.result())
    rows = collect(study, out)
    write_tables(study, rows, out)
    return StudyResult(study=study, rows=rows, out=out, ran=len(pending), skipped=len(trials) - len(pending))


def _run_dask(scheduler: Any, payloads: Sequence[tuple], record: Callable[[dict], None]) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise StudyFileError("--scheduler needs Dask: pip install 'vgt7sim[dask]'") from exc
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = [client.submit(run_trial, *p, pure=False) for p in payloads]
        for fut in as_completed(futures):
            record(fut.result())
    finally:
        if client is not scheduler:
            client.close()


def collect(study: Study, out: Path) -> list[dict[str, Any]]:
    """Every finished trial row, in trial order."""
    rows = []
    for t in study.trials():
        p = out / "trials" / f"{t.id}.json"
        if p.exists():
            rows.append(json.loads(p.read_text()))
    return rows


def table_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows without wall-clock columns (what must be equal between two runs of a study)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def write_tables(study: Study, rows: Sequence[dict[str, Any]], out: Path) -> None:
    """results.csv, results.json, plots and summary.md of a study."""
    cols = ["trial", "index", "controller"] + [f"level_{n}" for n in study.factor_names] + list(METRICS) + [
        "status", "failure", "wall_s"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(out / "results.csv", buf.getvalue())
    atomic_write_json(out / "results.json", {"study": study.as_dict(), "rows": list(rows)})
    atomic_write_text(out / "summary.md", summary_markdown(study, rows))
    try:
        plot(study, rows, out)
    except Exception as exc:  # noqa: BLE001 - a plot must not lose the table
        atomic_write_text(out / "plot_error.txt", f"{type(exc).__name__}: {exc}\n")


def _ok(rows, controller: str) -> list[dict[str, Any]]:
    return [r for r in rows if r["controller"] == controller and r["status"] == "ok"]


def summary_markdown(study: Study, rows: Sequence[dict[str, Any]]) -> str:
    """Which controller holds up better, and where."""
    target = "the plant (MuJoCo), controller nominal" if study.perturb == "plant" else \
        "the controller's model and planner, plant nominal"
    lines = [f"# Mismatch study: {study.name or study.kind}", "",
             f"Case {study.case}, forces {'on' if study.forces else 'off'}, perturbed: {target}; "
             f"{len(rows)} trials ({sum(r['status'] != 'ok' for r in rows)} failed).", ""]
    ctls = list(study.controllers)
    if study.kind == "sweep":
        f = factor(study.factor)  # type: ignore[arg-type]
        lines += [f"Factor **{f.name}** ({f.description}) [{f.unit}].", "",
                  "| level | " + " | ".join(f"{c.upper()} max abs(e) [mm]" for c in ctls) + " | better |",
                  "|---:|" + "---:|" * len(ctls) + "---|"]
        for lv in study.levels:
            vals = {}
            for c in ctls:
                r = [x for x in rows if x["controller"] == c and x.get(f"level_{f.name}") == lv]
                vals[c] = r[0] if r else None
            cells = []
            for c in ctls:
                r = vals[c]
                cells.append("-" if r is None else ("failed" if r["status"] != "ok" else f"{r['max_error_mm']:.4f}"))
            ok = {c: vals[c]["max_error_mm"] for c in ctls if vals[c] and vals[c]["status"] == "ok"}
            better = "-"
            if len(ok) > 1:
                best = min(ok.values())
                winners = [c for c, v in ok.items() if v - best <= 1e-12]
                better = "tie" if len(winners) > 1 else winners[0].upper()
            lines.append(f"| {lv:g} | " + " | ".join(cells) + f" | {better} |")
    else:
        lines += ["| controller | samples ok | median max abs(e) [mm] | 95th percentile [mm] | worst [mm] |",
                  "|---|---:|---:|---:|---:|"]
        for c in ctls:
            v = np.array([r["max_error_mm"] for r in _ok(rows, c)])
            if v.size:
                lines.append(f"| {c.upper()} | {v.size} | {np.median(v):.4f} | {np.percentile(v, 95):.4f} | {v.max():.4f} |")
    if len(ctls) == 2:
        a, b = ctls
        pairs = []
        for i in sorted({r["index"] for r in rows}):
            ra = [r for r in rows if r["index"] == i and r["controller"] == a and r["status"] == "ok"]
            rb = [r for r in rows if r["index"] == i and r["controller"] == b and r["status"] == "ok"]
            if ra and rb:
                pairs.append(ra[0]["max_error_mm"] - rb[0]["max_error_mm"])
        if pairs:
            p = np.array(pairs)
            wins_b = int(np.sum(p > 1e-12))
            wins_a = int(np.sum(p < -1e-12))
            lines += ["", f"{b.upper()} has the smaller max error in {wins_b} of {len(p)} paired trials, "
                          f"{a.upper()} in {wins_a} ({len(p) - wins_a - wins_b} ties); mean difference "
                          f"{a.upper()} - {b.upper()} = {p.mean():+.4f} mm."]
    return "\n".join(lines) + "\n"


def plot(study: Study, rows: Sequence[dict[str, Any]], out: Path) -> Path:
    """max |e| against the level (sweep) or its distribution (Monte Carlo), per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vgt7sim.figures import COLORS

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    if study.kind == "sweep":
        f = factor(study.factor)  # type: ignore[arg-type]
        for c in study.controllers:
            ok = sorted(_ok(rows, c), key=lambda r: r[f"level_{f.name}"])
            x = [r[f"level_{f.name}"] for r in ok]
            axes[0].plot(x, [r["max_error_mm"] for r in ok], "o-", label=c.upper(), color=COLORS.get(c))
            axes[1].plot(x, [r["rms_error_mm"] for r in ok], "o-", label=c.upper(), color=COLORS.get(c))
            failed = [r[f"level_{f.name}"] for r in rows if r["controller"] == c and r["status"] != "ok"]
            if failed:
                axes[0].plot(failed, [0] * len(failed), "x", color=COLORS.get(c), ms=10, label=f"{c.upper()} failed")
        for ax, what in zip(axes, ("max", "RMS"), strict=True):
            ax.set_xlabel(f"{f.name} [{f.unit}]")
            ax.set_ylabel(f"{what} |e| [mm]")
            ax.grid(alpha=0.3)
            ax.legend()
        fig.suptitle(f"Case {study.case}: tracking error vs {f.description} ({study.perturb} perturbed)")
    else:
        data = [[r["max_error_mm"] for r in _ok(rows, c)] for c in study.controllers]
        for c, d in zip(study.controllers, data, strict=True):
            if d:
                axes[0].hist(d, bins=max(5, len(d) // 3), alpha=0.6, label=c.upper(), color=COLORS.get(c))
        axes[0].set_xlabel("max |e| [mm]")
        axes[0].set_ylabel("trials")
        axes[0].legend()
        if all(data):
            axes[1].boxplot(data, tick_labels=[c.upper() for c in study.controllers])
        axes[1].set_ylabel("max |e| [mm]")
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.suptitle(f"Case {study.case}: Monte Carlo over {', '.join(study.distributions)} ({study.perturb} perturbed)")
    path = out / "plot.png"
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    from vgt7sim.results import atomic_write_bytes

    return atomic_write_bytes(path, buf.getvalue())
