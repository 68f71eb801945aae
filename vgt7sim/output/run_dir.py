"""The run-directory format: the only code that knows its file names and their schema.

A run directory holds ``summary.json`` (:func:`vgt7sim.sim.metrics.summarize`; deterministic: the same seed
gives the same bytes; it carries the format version), ``timing.json`` and ``timing.npz`` (the wall-clock figures,
which are not reproducible by nature), ``timeseries.npz`` and ``timeseries.csv`` (deterministic), ``params.json``
(plant and model parameters and plant settings, so that a replay shows the right mechanism) and PNG figures. A run
directory appears complete or not at all: it is written under a temporary name and renamed into place.
:func:`load_run` reads one back and refuses a directory of another format version, naming the file.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vgt7sim.errors import ParameterError, RunDirectoryError
from vgt7sim.files import atomic_write_json, atomic_write_npz, atomic_write_text, make_temp_dir
from vgt7sim.output import figures as fig
from vgt7sim.params import ACTUATED_NAMES, Params
from vgt7sim.sim.metrics import FORMAT_VERSION, summarize, timing
from vgt7sim.sim.run import Run

SUMMARY_FILE = "summary.json"
TIMING_FILE = "timing.json"
TIMING_SERIES_FILE = "timing.npz"
SERIES_FILE = "timeseries.npz"
CSV_FILE = "timeseries.csv"
PARAMS_FILE = "params.json"
#: Arrays every ``timeseries.npz`` holds (see :class:`vgt7sim.sim.loop.Run`).
SERIES_KEYS = ("t", "r_des", "r_tip", "err", "q", "qd", "q_des", "qd_des", "force", "f_ext", "scm_active",
               "ga_evaluations", "predicted", "kp_norm", "kv_norm", "violation", "qpos")


def series_csv(r: Run) -> str:
    """The time series as CSV text (one row per control step)."""
    s = r.series
    cols: list[tuple[str, np.ndarray]] = [("t_s", s["t"])]
    for name, key in (("r_des", "r_des"), ("r_tip", "r_tip")):
        cols += [(f"{name}_{a}_m", s[key][:, i]) for i, a in enumerate("xyz")]
    cols.append(("err_mm", s["err"] * 1e3))
    for key, unit in (("q", ""), ("qd", "_rate"), ("q_des", "_des")):
        cols += [(f"{n}{unit}", s[key][:, i]) for i, n in enumerate(ACTUATED_NAMES)]
    cols += [(f"F_{n}", s["force"][:, i]) for i, n in enumerate(ACTUATED_NAMES)]
    cols += [(f"f_ext_{a}_N", s["f_ext"][:, i]) for i, a in enumerate("xyz")]
    cols += [("scm_active", s["scm_active"].astype(int)), ("loop_violation_m", s["violation"])]
    for key in s:  # a controller's own diagnostics (after the standard columns), one column per component
        if key in SERIES_KEYS:
            continue
        values = np.asarray(s[key], dtype=float).reshape(len(s["t"]), -1)
        cols += [(key if values.shape[1] == 1 else f"{key}_{i}", values[:, i]) for i in range(values.shape[1])]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c[0] for c in cols])
    data = np.column_stack([c[1] for c in cols]).astype(float, copy=False)
    # a float's repr needs no quoting: the rows as the csv module would write them, without its per-field cost
    buf.write("".join(",".join(map(repr, row)) + "\n" for row in data.tolist()))
    return buf.getvalue()


def write_run(r: Run, directory: Path | str, *, figures: bool = True, summary: dict | None = None) -> Path:
    """Write a run's files into ``directory`` (replaced as a whole, atomically); ``summary``: the run's
    :func:`~vgt7sim.sim.metrics.summarize`, when the caller has it already."""
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = make_temp_dir(directory.parent, directory.name)
    try:
        atomic_write_json(tmp / SUMMARY_FILE, summarize(r) if summary is None else summary)
        atomic_write_json(tmp / TIMING_FILE, timing(r))
        atomic_write_npz(tmp / SERIES_FILE, **r.series)
        atomic_write_npz(tmp / TIMING_SERIES_FILE, **{k: np.asarray(v) for k, v in r.timing.items() if np.ndim(v)})
        atomic_write_json(tmp / PARAMS_FILE, {
            "plant": (r.spec.plant_params or Params.nominal()).as_dict(),
            "model": (r.spec.model_params or Params.nominal()).as_dict(),
            "settings": r.spec.settings.as_dict()})
        atomic_write_text(tmp / CSV_FILE, series_csv(r))
        if figures:
            fig.run_figures(r.series, tmp, title=r.spec.label)
        old = None
        if directory.exists():
            old = directory.with_name(f".{directory.name}.old-{os.getpid()}")
            os.replace(directory, old)
        os.replace(tmp, directory)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return directory


def remove_partial_runs(out: Path | str, labels) -> None:
    """What an interrupted :func:`write_run` of these runs leaves in ``out`` (a killed worker cannot clean up): the
    temporary directories go; a previous run moved aside (``.LABEL.old-PID``) goes back if no new one replaced it."""
    out = Path(out)
    for label in labels:
        for d in sorted(out.glob(f".{label}.*")):
            if ".old-" in d.name and not (out / label).exists():
                os.replace(d, out / label)
            else:
                shutil.rmtree(d, ignore_errors=True)


@dataclass(frozen=True)
class RunRecord:
    """A run directory read back.

    Attributes:
        dir: the directory.
        summary: ``summary.json``.
        series: ``timeseries.npz``, every array of :data:`SERIES_KEYS`.
        plant_params, model_params: the parameters the run was made with.
    """

    dir: Path
    summary: dict
    series: dict[str, np.ndarray]
    plant_params: Params
    model_params: Params


def _read_json(path: Path) -> object:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise RunDirectoryError(f"{path.parent} is not a run directory: {path.name} is missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunDirectoryError(f"{path} is damaged: not readable JSON ({exc})") from None


def load_series(run_dir: Path | str) -> dict[str, np.ndarray]:
    """Read the time series of a run directory.

    Raises:
        RunDirectoryError: the file is missing, not an ``.npz`` archive, or lacks one of :data:`SERIES_KEYS`.
    """
    path = Path(run_dir) / SERIES_FILE
    try:
        with np.load(path, allow_pickle=False) as z:
            series = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise RunDirectoryError(f"{path.parent} is not a run directory: {SERIES_FILE} is missing") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:  # what numpy raises for truncated or foreign files
        raise RunDirectoryError(f"{path} is damaged: not a readable .npz archive ({exc})") from None
    missing = [k for k in SERIES_KEYS if k not in series]
    if missing:
        raise RunDirectoryError(f"{path} is not a vgt7sim time series: missing {', '.join(missing)}")
    n = len(series["t"])
    short = [k for k in SERIES_KEYS if len(series[k]) != n]
    if short:
        raise RunDirectoryError(f"{path} is damaged: {', '.join(short)} do not have the {n} samples of t")
    return series


def load_params(run_dir: Path | str) -> tuple[Params, Params]:
    """The (plant, model) parameters a run directory was made with."""
    path = Path(run_dir) / PARAMS_FILE
    data = _read_json(path)
    try:
        return Params.from_dict(data["plant"]), Params.from_dict(data["model"])
    except (KeyError, TypeError, ParameterError) as exc:
        raise RunDirectoryError(f"{path} is damaged: {exc}") from None


def load_summary(run_dir: Path | str) -> dict:
    """``summary.json`` of a run directory, checked for the format version.

    Raises:
        RunDirectoryError: missing, damaged, or written in another format version.
    """
    path = Path(run_dir) / SUMMARY_FILE
    summary = _read_json(path)
    if not isinstance(summary, dict):
        raise RunDirectoryError(f"{path} is damaged: expected a JSON object, got {type(summary).__name__}")
    version = summary.get("format_version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise RunDirectoryError(f"{path} is damaged: format_version must be an integer, got {version!r} "
                                f"({type(version).__name__}); this vgt7sim writes and reads version {FORMAT_VERSION}")
    if version != FORMAT_VERSION:
        raise RunDirectoryError(f"{path}: run-directory format version {version!r}, this vgt7sim reads version "
                                f"{FORMAT_VERSION} (re-run the case with this version)")
    return summary


def load_timing(run_dir: Path | str) -> dict:
    """``timing.json`` of a run directory (the wall-clock figures); an empty dict if it has none."""
    path = Path(run_dir) / TIMING_FILE
    if not path.exists():
        return {}
    data = _read_json(path)
    return data if isinstance(data, dict) else {}


def run_directories(out: Path | str) -> list[Path]:
    """The run directories directly inside ``out`` (those holding a ``summary.json``), sorted by name."""
    out = Path(out)
    return sorted(d for d in out.iterdir() if d.is_dir() and not d.name.startswith(".") and (d / SUMMARY_FILE).exists())


#: The columns of each recorded series a replay reads (None: a scalar per sample).
SERIES_WIDTHS = {"r_des": 3, "r_tip": 3, "err": None, "q": 7, "qd": 7, "q_des": 7, "qd_des": 7, "force": 7,
                 "f_ext": 3, "violation": None, "qpos": 15}
#: What an overlay (a task's drawing in the summary) may hold: kind -> field -> shape of its numbers (() a number).
OVERLAY_FIELDS = {"boxes": {"centre": (3,), "rotation": (3, 3), "half_sizes": (3,), "rgba": (4,)},
                  "lines": {"points": (-1, 3), "rgba": (4,), "width": ()},
                  "tool": {"length": (), "radius": (), "rgba": (4,)},
                  "axis": {"origin": (3,), "direction": (3,), "planned_depth_m": ()}}


def _check_numbers(where: str, value: object, shape: tuple[int, ...]) -> None:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RunDirectoryError(f"{where} must be numbers of shape {shape}, got {value!r:.80}") from None
    if arr.ndim != len(shape) or not all(s in (-1, n) for s, n in zip(shape, arr.shape, strict=True)):
        shown = tuple("n" if s < 0 else s for s in shape)
        raise RunDirectoryError(f"{where} must be numbers of shape {shown}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise RunDirectoryError(f"{where} holds non-finite numbers")


def check_overlay(where: str, overlay: object) -> None:
    """A summary's ``overlay`` checked against :data:`OVERLAY_FIELDS` (None: nothing drawn)."""
    if overlay is None:
        return
    if not isinstance(overlay, dict):
        raise RunDirectoryError(f"{where}: overlay must be a JSON object, got {type(overlay).__name__}")
    unknown = sorted(set(overlay) - set(OVERLAY_FIELDS))
    if unknown:
        raise RunDirectoryError(f"{where}: overlay has an unknown kind {unknown[0]!r}; known: "
                                + ", ".join(OVERLAY_FIELDS))
    for kind, fields in OVERLAY_FIELDS.items():
        items = overlay.get(kind)
        if items is None:
            continue
        items = items if kind in ("boxes", "lines") else [items]
        if not isinstance(items, list):
            raise RunDirectoryError(f"{where}: overlay {kind} must be a list, got {type(items).__name__}")
        for i, item in enumerate(items):
            if not isinstance(item, dict) or set(item) != set(fields):
                raise RunDirectoryError(f"{where}: overlay {kind}[{i}] must hold exactly {', '.join(fields)}, got "
                                        f"{sorted(item) if isinstance(item, dict) else item!r}")
            for name, shape in fields.items():
                _check_numbers(f"{where}: overlay {kind}[{i}].{name}", item[name], shape)


def check_series(path: Path, series: dict[str, np.ndarray]) -> None:
    """The series a replay reads: finite times in increasing order, and each series of its width, finite."""
    t = series["t"]
    if t.ndim != 1 or len(t) < 1 or not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        raise RunDirectoryError(f"{path} is damaged: t must be finite times in increasing order")
    for key, width in SERIES_WIDTHS.items():
        arr = series[key]
        shape = (len(t),) if width is None else (len(t), width)
        if arr.shape != shape:
            raise RunDirectoryError(f"{path} is damaged: {key} has shape {arr.shape}, expected {shape}")
        if not np.issubdtype(arr.dtype, np.number) or not np.isfinite(arr).all():
            raise RunDirectoryError(f"{path} is damaged: {key} holds non-finite or non-numeric values")


def load_run(run_dir: Path | str) -> RunRecord:
    """Read a whole run directory (summary first, so that a directory of another version is refused early)."""
    if not isinstance(run_dir, str | os.PathLike):
        raise RunDirectoryError(f"load_run() needs the path of a run directory, got {run_dir!r}")
    d = Path(run_dir)
    if d.is_file():
        raise RunDirectoryError(f"{d} is a file, not a run directory (give the directory `vgt7sim run` wrote)")
    if not d.is_dir():
        raise RunDirectoryError(f"{d} is not a run directory (no such directory)")
    summary = load_summary(d)
    check_overlay(str(d / SUMMARY_FILE), summary.get("overlay"))
    plant, model = load_params(d)
    series = load_series(d)
    check_series(d / SERIES_FILE, series)
    return RunRecord(dir=d, summary=summary, series=series, plant_params=plant, model_params=model)
