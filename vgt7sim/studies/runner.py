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
import re
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from vgt7sim.calibration.files import load_model_drive, load_model_params
from vgt7sim.errors import StudyFileError, Vgt7Error, interruption
from vgt7sim.files import atomic_write_json
from vgt7sim.hardware import Drive, load_hardware
from vgt7sim.params import Params
from vgt7sim.sim.metrics import summarize
from vgt7sim.sim.plans import PlanCache
from vgt7sim.sim.run import run
from vgt7sim.sim.spec import RunSpec
from vgt7sim.studies.execution import run_pool, usable_workers
from vgt7sim.studies.factors import perturb, perturb_hardware
from vgt7sim.studies.report import write_tables
from vgt7sim.studies.spec import METRICS, Study, Trial

# ----------------------------------------------------------------------------- one trial
#: The plans of this process's trials (a worker's: one at a time is enough, trials of a study share few plans).
_PLANS = PlanCache(size=1)


def trial_spec(study_dict: Mapping[str, Any], trial: Trial) -> RunSpec:
    """The run of one trial of a study (``Study.as_dict()``): the plant, the controller's model and the hardware
    each is told, perturbed by the trial's levels as the study's ``perturb`` says."""
    target = study_dict["perturb"]
    case, duration = study_dict["case"], study_dict.get("duration")
    nominal = Params.nominal()
    perturbed = perturb(nominal, trial.levels)
    calibrated = study_dict.get("model_params")
    model = nominal if calibrated is None else load_model_params(calibrated)
    base = load_hardware(study_dict.get("hardware", "ideal"))
    changed = perturb_hardware(base, trial.levels)
    plant_params, model_params = {"plant": (perturbed, model), "model": (nominal, perturb(model, trial.levels)),
                                  "both": (perturbed, perturb(model, trial.levels))}[target]
    drive = None if calibrated is None else load_model_drive(calibrated)  # the drive identified: told to it
    told = base if drive is None else base.with_part(base.find(Drive), drive)
    told_changed = changed if drive is None else perturb_hardware(told, trial.levels)
    hardware, believed = {"plant": (changed, told), "model": (base, told_changed),
                          "both": (changed, told_changed)}[target]
    if target != "plant" and any(changed.encoder_offset):  # encoder offsets the model believes: it corrects by them
        model_params = model_params.replace(encoder_offset=changed.encoder_offset)
    return RunSpec(case=case, controller=trial.controller, forces=study_dict["forces"], seed=trial.seed,
                   plant_params=plant_params, model_params=model_params, duration=duration,
                   path=study_dict.get("path"), task=study_dict.get("task"), hardware=hardware,
                   controller_hardware=None if believed is hardware else believed)


def run_trial(study_dict: dict[str, Any], trial_dict: dict[str, Any]) -> dict[str, Any]:
    """Run one trial and return its row (picklable in and out: runs in workers and on Dask)."""
    trial = Trial(**trial_dict)
    row: dict[str, Any] = {"trial": trial.id, "index": trial.index, "controller": trial.controller,
                           **{f"level_{k}": v for k, v in trial.levels.items()}}
    start = time.perf_counter()
    try:
        spec = trial_spec(study_dict, trial)
        s = summarize(run(spec, plan=_PLANS.get(spec)))
        row.update({m: s[m] for m in METRICS})
        for column in s["task_table"] if s["task_metrics"] is not None else ():
            row[column[0]] = s["task_metrics"].get(column[0])
        row.update(status="ok", failure="")
    except Vgt7Error as exc:
        row.update({m: None for m in METRICS})
        row.update(status="failed", failure=f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # noqa: BLE001 - a bug in one trial must not stop the study
        if (stop := interruption(exc)) is not None:  # Ctrl-C inside compiled code: the study stops, not this trial
            raise stop from None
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


def remove_partial_files(directory: Path) -> None:
    """The temporary files an interrupted atomic write leaves (``.NAME.*.tmp``, :mod:`vgt7sim.files`)."""
    for f in directory.glob(".*.tmp"):
        f.unlink(missing_ok=True)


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
    remove_partial_files(out / "trials")


def _eta(pending: Sequence[Trial], done_wall: dict[str, list[float]], workers: int) -> float:
    """Seconds left: each pending trial costs the mean wall time of its controller's finished trials."""
    overall = [w for ws in done_wall.values() for w in ws]
    if not overall:
        return float("nan")
    mean_all = sum(overall) / len(overall)
    cost = sum(sum(done_wall[t.controller]) / len(done_wall[t.controller]) if done_wall.get(t.controller) else mean_all
               for t in pending)
    return cost / max(workers, 1)


def run_study(study: Study, out: Path | str, *, workers: int = 1, scheduler: Any = None,
              progress: Callable[[str], None] | None = None, retry_failed: bool = False) -> StudyResult:
    """Run (or resume) a study into ``out``.

    Args:
        study: the study.
        out: results directory (resumes if it holds this study's finished trials).
        workers: local processes (1: in this process).
        scheduler: a Dask scheduler address (``tcp://host:8786``) or ``distributed.Client``;
            when given, the trials run on that cluster.
        progress: called with one line per finished trial (and a line now and then while trials run).
        retry_failed: run again the trials recorded as failed (by default a resumed study keeps them).
    """
    study.validate()
    if isinstance(scheduler, str):
        scheduler = check_scheduler_address(scheduler)
    workers = usable_workers(workers, progress)
    client, owned = _connect(scheduler) if scheduler is not None else (None, False)
    try:
        return _run_study(study, Path(out), workers, client, progress, retry_failed)
    finally:
        if owned:
            client.close()


def _run_study(study: Study, out: Path, workers: int, client: Any, progress: Callable[[str], None] | None,
               retry_failed: bool) -> StudyResult:
    say = progress or (lambda _m: None)
    _prepare(study, out)
    trials = study.trials()
    done = {p.stem: json.loads(p.read_text()) for p in (out / "trials").glob("*.json")}
    if retry_failed:
        done = {k: v for k, v in done.items() if v.get("status") == "ok"}
    pending = [t for t in trials if t.id not in done]
    failed_before = sum(1 for t in trials if done.get(t.id, {}).get("status") == "failed")
    say(f"study {study.name or study.kind}: {len(trials)} trials, {len(trials) - len(pending)} already done"
        + (f" ({failed_before} of them failed; --retry-failed runs them again)" if failed_before else "")
        + f", {len(pending)} to run")
    sd = study.as_dict()
    left = {t.id: t for t in pending}
    done_wall: dict[str, list[float]] = {}

    def record(row: dict[str, Any]) -> None:
        atomic_write_json(out / "trials" / f"{row['trial']}.json", row)
        left.pop(row["trial"], None)
        done_wall.setdefault(row["controller"], []).append(float(row["wall_s"]))
        eta = _eta(list(left.values()), done_wall, 1 if client is None and workers <= 1 else workers)
        metric = "failed: " + row["failure"][:80] if row["status"] != "ok" else f"max |e| {row['max_error_mm']:.4f} mm"
        say(f"[{len(pending) - len(left)}/{len(pending)}] {row['trial']} {row['controller']} "
            f"{ {k[6:]: round(v, 4) for k, v in row.items() if k.startswith('level_')} }: {metric}  (ETA {eta:.0f} s)")

    payloads = [(sd, asdict(t)) for t in pending]
    try:
        if client is not None:
            _run_dask(client, payloads, record)
        elif workers <= 1:
            for p in payloads:
                say(f"    running {p[1]['index']:05d} {p[1]['controller']} ...")
                record(run_trial(*p))
        else:
            _run_pool(payloads, workers, record, say)
    finally:  # a trial file a killed worker was writing is a hidden temporary one: gone, the finished ones kept
        remove_partial_files(out / "trials")
    rows = collect(study, out)
    write_tables(study, rows, out)
    return StudyResult(study=study, rows=rows, out=out, ran=len(pending), skipped=len(trials) - len(pending))


#: How long to wait for a Dask scheduler to answer [s].
SCHEDULER_TIMEOUT_S = 10.0
_ADDRESS = re.compile(r"^((tcp|tls|ucx|ws|wss)://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):[0-9]{1,5}$")


def check_scheduler_address(address: str) -> str:
    """``address`` if it looks like a Dask scheduler address (``tcp://host:8786``, ``host:8786``).

    Raises:
        StudyFileError: naming the address and the expected form.
    """
    if not isinstance(address, str) or not _ADDRESS.match(address.strip()):
        raise StudyFileError(f"--scheduler {address!r} is not a Dask scheduler address; expected tcp://HOST:PORT "
                             "(for example tcp://10.0.0.5:8786)")
    return address.strip()


def _run_pool(payloads: Sequence[tuple], workers: int, record: Callable[[dict], None],
              say: Callable[[str], None]) -> None:
    run_pool(run_trial, payloads, workers=workers, on_result=lambda _i, row: record(row), idle_s=20.0,  # type: ignore[arg-type]
             on_idle=lambda s, running, waiting: say(f"    {len(running) + waiting} trials left, {s:.0f} s in; "
                                                      f"{len(running)} running"))


def _connect(scheduler: Any):
    """``(client, owned)``: a Dask client for ``scheduler`` (an address or a Client), connected before any work."""
    try:  # optional dependency (the [dask] extra): imported only when a scheduler is given
        from distributed import Client
    except ImportError as exc:
        raise StudyFileError("--scheduler needs Dask: pip install 'vgt7sim[dask]'") from exc
    if isinstance(scheduler, Client):
        return scheduler, False
    try:
        return Client(scheduler, timeout=SCHEDULER_TIMEOUT_S), True
    except (OSError, TimeoutError, ValueError) as exc:
        raise StudyFileError(f"cannot reach the Dask scheduler at {scheduler!r} within {SCHEDULER_TIMEOUT_S:g} s "
                             f"({type(exc).__name__}: {' '.join(str(exc).split())[:160]})") from None


def _run_dask(client: Any, payloads: Sequence[tuple], record: Callable[[dict], None]) -> None:
    from distributed import as_completed  # optional dependency, present: _connect imported it

    futures = [client.submit(run_trial, *p, pure=False) for p in payloads]
    for fut in as_completed(futures):
        record(fut.result())


def collect(study: Study, out: Path) -> list[dict[str, Any]]:
    """Every finished trial row, in trial order."""
    rows = []
    for t in study.trials():
        p = out / "trials" / f"{t.id}.json"
        if p.exists():
            rows.append(json.loads(p.read_text()))
    return rows
