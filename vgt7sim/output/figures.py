"""Figures of runs, in the manner of the paper's Figs 4-9 (matplotlib, no display needed).

Figures read recorded runs only (time series dicts or run directories); they never simulate.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vgt7sim.files import atomic_write_bytes
from vgt7sim.params import ACTUATED_NAMES

COLORS = {"cfc": "#1f77b4", "scm": "#d62728", "dob": "#2ca02c", "scm-smooth": "#9467bd", "dob-hw": "#ff7f0e",
          "desired": "#222222"}
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22",
           "#000000", "#aec7e8", "#ff9896", "#98df8a", "#c5b0d5", "#ffbb78", "#c49c94", "#f7b6d2", "#9edae5", "#dbdb8d")


def run_color(name: str, i: int) -> str:
    """The colour of the i-th run of a figure, named ``name`` (a shipped controller's own colour, by its name)."""
    return COLORS.get(name.lower(), PALETTE[i % len(PALETTE)])


def save_figure(fig, path: Path) -> Path:
    """Write a matplotlib figure as a PNG (atomically, without a timestamp: the same figure gives the same bytes)."""
    return _save(fig, path)


#: zlib's level for the PNGs: the pixels are the same at any level; 3 encodes in about half the time of the default
#: 6, the files about 4 % larger (a run's figures 0.74 -> 0.50 s to save, measured)
PNG_COMPRESSION = 3


def _save(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight", metadata={"Software": None},
                pil_kwargs={"compress_level": PNG_COMPRESSION})
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def path_figure(runs: dict[str, dict[str, np.ndarray]], title: str, *, magnify: float = 100.0):
    """3-D desired vs actual tip path (left) and the deviation magnified (right)."""
    fig = plt.figure(figsize=(11, 4.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    first = next(iter(runs.values()))
    r = first["r_des"] * 1e3
    ax.plot(r[:, 0], r[:, 1], r[:, 2], color=COLORS["desired"], lw=2.5, label="desired")
    for i, (label, s) in enumerate(runs.items()):
        a = s["r_tip"] * 1e3
        ax.plot(a[:, 0], a[:, 1], a[:, 2], lw=1.0, ls="--", label=f"actual, {label}", color=PALETTE[i % len(PALETTE)])
    ax.set_xlabel("X [mm]")
    ax.set_ylabel("Y [mm]")
    ax.set_zlabel("Z [mm]")
    ax.set_title("tip path")
    ax.legend(loc="upper left", fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    ax2.plot(r[:, 0], r[:, 1], r[:, 2], color=COLORS["desired"], lw=1.5, label="desired")
    for i, (label, s) in enumerate(runs.items()):
        dev = (s["r_tip"] - s["r_des"]) * 1e3 * magnify
        a = r + dev
        ax2.plot(a[:, 0], a[:, 1], a[:, 2], lw=0.8, label=f"{label}", color=PALETTE[i % len(PALETTE)])
    ax2.set_title(f"deviation magnified x{magnify:g}")
    ax2.set_xlabel("X [mm]")
    ax2.set_ylabel("Y [mm]")
    ax2.set_zlabel("Z [mm]")
    ax2.legend(loc="upper left", fontsize=8)
    fig.suptitle(title)
    return fig


def error_figure(runs: dict[str, dict[str, np.ndarray]], title: str, *, threshold_mm: float | None = None):
    """|e(t)| of each run [mm] on a log axis (micrometre and millimetre errors side by side), with the SCM
    threshold and, along the bottom, the steps where a gain search was active. A run identical to one drawn
    before it is drawn dashed and says so in the legend."""
    fig, ax = plt.subplots(figsize=(9, 4.2))
    drawn: list[tuple[str, np.ndarray]] = []
    floor = 1e-5  # [mm]: 10 nm, below anything the plant resolves
    band = 0
    for i, (label, s) in enumerate(runs.items()):
        color = PALETTE[i % len(PALETTE)]
        err = np.maximum(s["err"] * 1e3, floor)
        twin = next((name for name, e in drawn if e.shape == err.shape and np.array_equal(e, err)), None)
        ax.plot(s["t"], err, lw=1.0, color=color, ls="--" if twin else "-",
                label=f"{label} (same run as {twin})" if twin else label)
        drawn.append((label, err))
        if s["scm_active"].any():
            t_on = s["t"][s["scm_active"]]
            ax.plot(t_on, np.full(t_on.shape, 0.02 + 0.03 * band), "|", ms=4, color=color, alpha=0.5,
                    transform=ax.get_xaxis_transform(), label=f"{label}: SCM active")
            band += 1
    if threshold_mm is not None:
        ax.axhline(threshold_mm, color="k", ls=":", lw=1, label=f"SCM threshold {threshold_mm:g} mm")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|e| [mm] (log)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title)
    return fig


def tool_force_figure(runs: dict[str, dict[str, np.ndarray]], title: str):
    """The force on the tool [N], true (``f_ext``) and as estimated by an observer (``f_tip_est``), per axis."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    for i, (label, s) in enumerate(runs.items()):
        t = s["t"][:-1]
        for k, ax in enumerate(axes):
            if i == 0:
                ax.plot(t, s["f_ext"][:-1, k], lw=0.6, color="#888888", label="true force on the tool")
            ax.plot(t, s["f_tip_est"][:-1, k], lw=0.9, color=PALETTE[(i + 2) % len(PALETTE)], label=f"{label}: estimate")
            ax.set_ylabel(f"f_{'xyz'[k]} [N]")
            ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def forces_figure(runs: dict[str, dict[str, np.ndarray]], title: str):
    """Leg forces of each run (one panel per run) [N]."""
    n = len(runs)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n + 0.6), sharex=True, squeeze=False, layout="constrained")
    for ax, (label, s) in zip(axes[:, 0], runs.items(), strict=True):
        for i in range(6):
            ax.plot(s["t"], s["force"][:, i], lw=0.8, label=ACTUATED_NAMES[i])
        ax.set_ylabel("F [N]")
        if n > 1:  # one run: the figure's title says it already
            ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(ncol=6, fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def run_figures(series: dict[str, np.ndarray], directory: Path | str, *, title: str) -> list[Path]:
    """The figures of one run: path, error, forces, and the tool force when an observer estimated it."""
    directory = Path(directory)
    runs = {title: series}
    out = [_save(path_figure(runs, title), directory / "tracking_3d.png"),
           _save(error_figure(runs, title), directory / "error.png"),
           _save(forces_figure(runs, title), directory / "forces.png")]
    if "f_tip_est" in series:
        out.append(_save(tool_force_figure(runs, f"{title}: force on the tool, true and estimated"),
                         directory / "tool_force.png"))
    return out


def hardware_suffix(summary: dict) -> str:
    """`` [industrial]`` for a run on hardware other than ideal ('' for ideal): legends name the hardware."""
    name = (summary.get("hardware") or {}).get("name", "ideal")
    return "" if name == "ideal" else f" [{name}]"


def comparison_figures(out: Path | str, results: Sequence[dict], series_by_label: dict[str, dict]) -> list[Path]:
    """Per case: path (Figs 4 / 7), |e(t)| of every controller with and without forces (5 / 8), leg forces
    (6 / 9), and the tool force against an observer's estimate where a run with forces has one. (A task's own
    figure is the task's: :meth:`vgt7sim.tasks.base.Task.figure`.)

    Args:
        out: directory of the figures.
        results: the runs' summaries.
        series_by_label: each run's time series, by its label.

    (The main job draws the same list, :func:`comparison_list`, in parts, :func:`select`, on its workers.)
    """
    return [_save(make(), path) for path, make in comparison_list(Path(out), results, series_by_label)]


def select(figures: list, part: tuple[int, int] | None) -> list:
    """The figures of ``part`` (``(k, n)``: those whose place is k modulo n; None: all)."""
    if part is None:
        return figures
    k, n = part
    if not (isinstance(n, int) and isinstance(k, int) and 0 <= k < n):
        raise ValueError(f"part {part!r}: expected (k, n) with 0 <= k < n")
    return figures[k::n]


def comparison_list(out: Path, results: Sequence[dict], series_by_label: dict[str, dict]) -> list[tuple[Path, Callable]]:
    """The figures of :func:`comparison_figures`, as (path, a function that draws it) in the order written."""
    figures: list[tuple[Path, Callable]] = []
    for r in [r for r in results if r.get("redundancy") == "forces" and not r.get("path")]:
        twin = next((x for x in results if x["case"] == r["case"] and x["forces"] == r["forces"] and not x.get("path")
                     and x["controller"] == r["controller"] and x.get("redundancy", "joint-limits") == "joint-limits"
                     and not x.get("task")), None)
        if twin is not None:
            what = f"Case {r['case']}" + (", forces" if r["forces"] else "") + f", {r['controller'].upper()}"
            figures.append((out / f"fig_case{r['case']}_forceopt_forces.png", partial(
                plan_forces_figure, series_by_label[twin["label"]], series_by_label[r["label"]],
                f"{what}: leg forces of the eq-12 and the force-optimal plans")))
    results = [r for r in results if not r.get("task") and r.get("redundancy", "joint-limits") == "joint-limits"]
    groups = sorted({(r["case"], r.get("path") or "") for r in results})  # a user's path gets figures of its own
    for case, path in groups:
        rs = [r for r in results if r["case"] == case and (r.get("path") or "") == path]
        series = {}
        for r in rs:
            name = r["controller"].upper() + ("" if r["case"] == 1 else (", forces" if r["forces"] else ", no forces"))
            series[name + hardware_suffix(r)] = series_by_label[r["label"]]
        nums = {1: (4, 5, 6), 2: (7, 8, 9)}.get(case, (0, 0, 0))
        if path:
            stem = Path(path).stem
            what, cf, base = f"Case {case}'s gains on the path of {stem}", ("",) * 3, f"fig_case{case}_{stem}"
        else:
            what, cf, base = f"Case {case}", tuple(f" (cf. paper Fig {n})" for n in nums), f"fig_case{case}"
        magnify = 100.0 if all(r["max_error_mm"] < 0.3 for r in rs) else 20.0
        figures += [
            (out / f"{base}_path.png", partial(path_figure, series, f"{what}: desired and actual tip path{cf[0]}",
                                               magnify=magnify)),
            (out / f"{base}_error.png", partial(error_figure, series, f"{what}: tracking error{cf[1]}",
                                                threshold_mm=rs[0]["threshold_mm"])),
            (out / f"{base}_forces.png", partial(forces_figure, series, f"{what}: leg forces{cf[2]}"))]
        observed = {k: v for k, v in series.items() if "f_tip_est" in v and np.abs(v["f_ext"]).max() > 0}
        if observed:
            figures.append((out / f"{base}_tool_force.png",
                            partial(tool_force_figure, observed, f"{what}: force on the tool, true and estimated")))
    return figures


def plan_forces_figure(eq12: dict[str, np.ndarray], forceopt: dict[str, np.ndarray], title: str, *,
                       transient: float = 0.2):
    """The leg forces of one controller on two plans of one path, overlaid leg by leg (cf. paper Figs 6 and 9):
    eq 12's (grey) and the force-optimal one (coloured), and their largest magnitude over the legs. The axes are
    scaled to the forces after ``transient`` [s] (the start-up peak runs off the top)."""
    fig = plt.figure(figsize=(11, 8.5), layout="constrained")
    grid = fig.add_gridspec(4, 2)
    big = fig.add_subplot(grid[3, :])
    axes = [fig.add_subplot(grid[i // 2, i % 2], sharex=big) for i in range(6)]
    after = eq12["t"] >= transient
    after_opt = forceopt["t"] >= transient

    def scale(ax, *values: np.ndarray) -> None:
        lo, hi = min(float(v.min()) for v in values), max(float(v.max()) for v in values)
        pad = 0.15 * max(hi - lo, 1e-9)
        ax.set_ylim(lo - pad, hi + pad)

    for i, ax in enumerate(axes):
        ax.plot(eq12["t"], eq12["force"][:, i], color="#888888", lw=0.8, label="eq-12 plan")
        ax.plot(forceopt["t"], forceopt["force"][:, i], color=PALETTE[i], lw=0.9, label="force-optimal plan")
        scale(ax, eq12["force"][after, i], forceopt["force"][after_opt, i])
        ax.set_ylabel(f"F {ACTUATED_NAMES[i]} [N]")
        ax.grid(alpha=0.3)
        ax.tick_params(labelbottom=False)
    axes[0].legend(fontsize=7, loc="upper right")
    a, b = np.abs(eq12["force"][:, :6]).max(axis=1), np.abs(forceopt["force"][:, :6]).max(axis=1)
    big.plot(eq12["t"], a, color="#555555", lw=0.9, label="eq-12 plan")
    big.plot(forceopt["t"], b, color="#d62728", lw=0.9, label="force-optimal plan")
    scale(big, a[after], b[after_opt])
    big.set_ylabel("largest abs(F) [N]")
    big.set_xlabel(f"t [s]   (axes scaled to t >= {transient:g} s: the start-up peak runs off the top)")
    big.grid(alpha=0.3)
    big.legend(fontsize=8, loc="upper right")
    fig.suptitle(title)
    return fig
