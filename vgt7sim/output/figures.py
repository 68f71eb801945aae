"""Figures of runs, in the manner of the paper's Figs 4-9 (matplotlib, no display needed).

Figures read recorded runs only (time series dicts or run directories); they never simulate.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vgt7sim.files import atomic_write_bytes
from vgt7sim.params import ACTUATED_NAMES

COLORS = {"cfc": "#1f77b4", "scm": "#d62728", "dob": "#2ca02c", "desired": "#222222"}
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


def _save(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight", metadata={"Software": None})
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
    """|e(t)| of each run [mm], with the SCM threshold and the steps where SCM was active."""
    fig, ax = plt.subplots(figsize=(9, 4))
    for i, (label, s) in enumerate(runs.items()):
        color = PALETTE[i % len(PALETTE)]
        ax.plot(s["t"], s["err"] * 1e3, lw=1.0, label=label, color=color,
                alpha=0.55 if "no forces" in label else 1.0)
        if s["scm_active"].any():
            t_on = s["t"][s["scm_active"]]
            ax.plot(t_on, np.full(t_on.shape, -0.02 * ax.get_ylim()[1]), "|", ms=4, color=color, alpha=0.4)
    if threshold_mm is not None:
        ax.axhline(threshold_mm, color="k", ls=":", lw=1, label=f"SCM threshold {threshold_mm:g} mm")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|e| [mm]")
    ax.set_ylim(bottom=-0.05 * max(s["err"].max() * 1e3 for s in runs.values()))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


def forces_figure(runs: dict[str, dict[str, np.ndarray]], title: str):
    """Leg forces of each run (one panel per run) [N]."""
    n = len(runs)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n + 0.6), sharex=True, squeeze=False)
    for ax, (label, s) in zip(axes[:, 0], runs.items(), strict=True):
        for i in range(6):
            ax.plot(s["t"], s["force"][:, i], lw=0.8, label=ACTUATED_NAMES[i])
        ax.set_ylabel("F [N]")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(ncol=6, fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def run_figures(series: dict[str, np.ndarray], directory: Path | str, *, title: str) -> list[Path]:
    """The three figures of one run: path, error, forces."""
    directory = Path(directory)
    runs = {title: series}
    return [_save(path_figure(runs, title), directory / "tracking_3d.png"),
            _save(error_figure(runs, title), directory / "error.png"),
            _save(forces_figure(runs, title), directory / "forces.png")]


def comparison_figures(out: Path | str, results: Sequence[dict], series_by_label: dict[str, dict]) -> list[Path]:
    """Per case: path (Figs 4 / 7), |e(t)| CFC vs SCM with and without forces (5 / 8), forces (6 / 9).

    Args:
        out: directory of the figures.
        results: the runs' summaries.
        series_by_label: each run's time series, by its label.
    """
    out = Path(out)
    written = []
    for case in sorted({r["case"] for r in results}):
        rs = [r for r in results if r["case"] == case]
        series = {}
        for r in rs:
            name = r["controller"].upper() + ("" if r["case"] == 1 else (", forces" if r["forces"] else ", no forces"))
            series[name] = series_by_label[r["label"]]
        nums = {1: (4, 5, 6), 2: (7, 8, 9)}.get(case, (0, 0, 0))
        magnify = 100.0 if all(r["max_error_mm"] < 0.3 for r in rs) else 20.0
        written.append(_save(path_figure(series, f"Case {case}: desired and actual tip path (cf. paper Fig {nums[0]})",
                                         magnify=magnify),
                             out / f"fig_case{case}_path.png"))
        written.append(_save(error_figure(series, f"Case {case}: tracking error, CFC vs SCM (cf. paper Fig {nums[1]})",
                                          threshold_mm=rs[0]["threshold_mm"]), out / f"fig_case{case}_error.png"))
        written.append(_save(forces_figure(series, f"Case {case}: leg forces (cf. paper Fig {nums[2]})"),
                             out / f"fig_case{case}_forces.png"))
    return written
