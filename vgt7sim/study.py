"""Case-study runs as files: summaries, time series, figures, and the table next to the paper.

Every run directory holds ``summary.json`` (deterministic: the same seed gives the same bytes),
``timing.json`` (the wall-clock figures, which are not reproducible by nature),
``timeseries.npz`` and ``timeseries.csv`` (deterministic) and PNG figures. A run directory
appears complete or not at all: it is written under a temporary name and renamed into place.
"""

from __future__ import annotations

import csv
import io
import os
import platform
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path

import mujoco
import numpy as np

from vgt7sim import __version__
from vgt7sim.cases import case_study
from vgt7sim.params import ACTUATED_NAMES, Params
from vgt7sim.planner import JointTrajectory, plan
from vgt7sim.results import atomic_write_json, atomic_write_npz, atomic_write_text, make_temp_dir
from vgt7sim.simulate import TRANSIENT, Run, RunSpec, desired_path, run

SERIES_FILE = "timeseries.npz"


def summarize(r: Run) -> dict:
    """The deterministic summary of a run (no wall-clock figures)."""
    s, spec = r.series, r.spec
    t, err = s["t"], s["err"]
    after = t >= TRANSIENT
    active = s["scm_active"]
    episodes = int(np.count_nonzero(np.diff(np.concatenate(([0], active.astype(int)))) == 1))
    cs = case_study(spec.case)
    return {
        "label": spec.label,
        "case": spec.case,
        "controller": spec.controller,
        "forces": spec.forces,
        "seed": spec.seed,
        "body_set": spec.body_set,
        "duration_s": float(t[-1] - t[0]),
        "max_error_mm": float(err.max() * 1e3),
        "time_of_max_error_s": float(t[int(np.argmax(err))]),
        "rms_error_mm": float(np.sqrt(np.mean(err**2)) * 1e3),
        "max_error_after_transient_mm": float(err[after].max() * 1e3) if after.any() else None,
        "transient_s": TRANSIENT,
        "max_leg_force_N": float(np.abs(s["force"][:, :6]).max()),
        "max_twist_torque_Nm": float(np.abs(s["force"][:, 6]).max()),
        "rms_leg_force_N": float(np.sqrt(np.mean(s["force"][:, :6] ** 2))),
        "scm_active_steps": int(active.sum()),
        "scm_activations": episodes,
        "ga_evaluations": int(s["ga_evaluations"].sum()),
        "threshold_mm": float((cs.threshold if spec.threshold is None else spec.threshold) * 1e3),
        "max_loop_violation_um": float(s["violation"].max() * 1e6),
        "plant": {"timestep_s": spec.settings.timestep, "integrator": spec.settings.integrator,
                  "control_rate_hz": 1.0 / spec.settings.control_period, "settings": spec.settings.as_dict()},
        "versions": {"vgt7sim": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__,
                     "python": platform.python_version()},
    }


def timing(r: Run) -> dict:
    """The wall-clock figures of a run."""
    ga = np.asarray(r.timing["ga_time"])
    active = r.series["scm_active"]
    sim = float(r.series["t"][-1] - r.series["t"][0])
    return {
        "wall_s": float(r.timing["wall_s"]),
        "plan_s": float(r.timing["plan_s"]),
        "simulated_s": sim,
        "wall_per_simulated_s": float(r.timing["wall_s"]) / sim if sim > 0 else None,
        "ga_total_s": float(ga.sum()),
        "ga_median_ms": float(np.median(ga[active]) * 1e3) if active.any() else None,
        "machine": platform.processor() or platform.machine(),
    }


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
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c[0] for c in cols])
    data = np.column_stack([c[1] for c in cols])
    for row in data:
        w.writerow([repr(float(x)) for x in row])
    return buf.getvalue()


def load_params(run_dir: Path | str) -> tuple[Params, Params]:
    """The (plant, model) parameters a run directory was made with."""
    import json

    data = json.loads((Path(run_dir) / "params.json").read_text())
    return Params.from_dict(data["plant"]), Params.from_dict(data["model"])


def load_series(run_dir: Path | str) -> dict[str, np.ndarray]:
    """Read the time series of a run directory."""
    with np.load(Path(run_dir) / SERIES_FILE) as z:
        return {k: z[k] for k in z.files}


def write_run(r: Run, directory: Path | str, *, figures: bool = True) -> Path:
    """Write a run's files into ``directory`` (replaced as a whole, atomically)."""
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = make_temp_dir(directory.parent, directory.name)
    try:
        atomic_write_json(tmp / "summary.json", summarize(r))
        atomic_write_json(tmp / "timing.json", timing(r))
        atomic_write_npz(tmp / SERIES_FILE, **r.series)
        atomic_write_npz(tmp / "timing.npz", ga_time=np.asarray(r.timing["ga_time"]))
        atomic_write_json(tmp / "params.json", {
            "plant": (r.spec.plant_params or Params.nominal()).as_dict(),
            "model": (r.spec.model_params or Params.nominal()).as_dict(),
            "settings": r.spec.settings.as_dict()})
        atomic_write_text(tmp / "timeseries.csv", series_csv(r))
        if figures:
            from vgt7sim import figures as fig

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


def default_runs(cases: Sequence[int] = (1, 2), controllers: Sequence[str] = ("cfc", "scm"),
                 forces: bool | None = None, seed: int = 0, **kwargs) -> list[RunSpec]:
    """The main job's runs: each case with each controller; Case 2 also with forces.

    Args:
        forces: None for each case's variants (Case 2: with and without), or force on/off for all.
        kwargs: further RunSpec fields.
    """
    specs = []
    for c in cases:
        variants = case_study(c).force_variants if forces is None else (forces,)
        for f in variants:
            for ctl in controllers:
                specs.append(RunSpec(case=c, controller=ctl, forces=f, seed=seed, **kwargs))
    return specs


def run_all(specs: Sequence[RunSpec], out: Path | str, *, figures: bool = True,
            progress: Callable[[str], None] | None = None,
            on_run: Callable[[Run, Path], None] | None = None) -> list[dict]:
    """Run specs (validated all before the first one runs), writing each run and the comparison.

    Returns the list of summaries (with timing) in ``specs`` order.
    """
    say = progress or (lambda _m: None)
    for s in specs:
        s.validate()
    out = Path(out)
    plans: dict[tuple, JointTrajectory] = {}
    results = []
    for i, spec in enumerate(specs):
        key = (spec.case, spec.settings.control_period, spec.model_params, spec.duration)
        if key not in plans:
            say(f"planning case {spec.case} ...")
            plans[key] = plan(desired_path(case_study(spec.case), spec.duration), spec.model_params or Params.nominal(),
                              rate_hz=1.0 / spec.settings.control_period)
        say(f"[{i + 1}/{len(specs)}] running {spec.label}")
        r = run(spec, trajectory=plans[key], progress=lambda f, m: say(f"    {m} ({f:.0%})"))
        d = write_run(r, out / spec.label, figures=figures)
        summ = summarize(r)
        summ["timing"] = timing(r)
        results.append(summ)
        say(f"    max |e| = {summ['max_error_mm']:.4f} mm, RMS {summ['rms_error_mm']:.4f} mm, "
            f"SCM steps {summ['scm_active_steps']}, wall {summ['timing']['wall_s']:.1f} s -> {d}")
        if on_run is not None:
            on_run(r, d)
    atomic_write_json(out / "summary.json", results)
    atomic_write_text(out / "results.md", results_table(results))
    if figures:
        from vgt7sim import figures as fig

        fig.comparison_figures(out, results)
    return results


def _fmt(x, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def results_table(results: Sequence[dict]) -> str:
    """Markdown table of our figures next to the paper's."""
    lines = ["| run | max abs(e) [mm] | paper [mm] | RMS [mm] | max after 0.2 s [mm] | SCM steps (episodes) | "
             "GA time [s] | max leg force [N] | max loop violation [um] |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        p = case_study(r["case"]).paper
        if r["case"] == 1:
            paper = p.cfc_max_mm if r["controller"] == "cfc" else p.scm_max_mm
        elif r["controller"] == "cfc":
            paper = p.cfc_max_forces_mm if r["forces"] else p.cfc_max_mm
        else:
            bound = p.scm_bound_forces_mm if r["forces"] else p.scm_bound_mm
            paper = None if bound is None else bound
        paper_txt = "-" if paper is None else (f"< {paper:g}" if (r["case"] == 2 and r["controller"] == "scm")
                                               else f"{paper:g}")
        ga = r.get("timing", {}).get("ga_total_s")
        lines.append(f"| {r['label']} | {_fmt(r['max_error_mm'])} | {paper_txt} | {_fmt(r['rms_error_mm'])} | "
                     f"{_fmt(r['max_error_after_transient_mm'])} | {r['scm_active_steps']} ({r['scm_activations']}) | "
                     f"{_fmt(ga, 1)} | {_fmt(r['max_leg_force_N'], 1)} | {_fmt(r['max_loop_violation_um'], 3)} |")
    return "\n".join(lines) + "\n"

