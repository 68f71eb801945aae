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

import json
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from vgt7sim.errors import StudyFileError, Vgt7Error
from vgt7sim.files import atomic_write_json
from vgt7sim.output.run_dir import summarize
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.loop import RunSpec, desired_path, run
from vgt7sim.studies.factors import perturb
from vgt7sim.studies.report import write_tables
from vgt7sim.studies.spec import METRICS, Study, Trial
from vgt7sim.tasks.cases import case_study

# ----------------------------------------------------------------------------- one trial
_PLANS: dict[Any, Any] = {}


def run_trial(study_dict: dict[str, Any], trial_dict: dict[str, Any]) -> dict[str, Any]:
    """Run one trial and return its row (picklable in and out: runs in workers and on Dask)."""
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
    try:  # optional dependency (the [dask] extra): imported only when a scheduler is given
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
