"""The drilling task's figure: depth, lag, lateral deviation and thrust of each controller against time."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vgt7sim.tasks.base import Task


def drilling_figure(task: Task, runs: Mapping[str, Mapping[str, np.ndarray]], metrics: Mapping[str, dict],
                    color: Callable[[str, int], str]):
    """A drilling task: depth along the axis, its lag behind the plan, the lateral deviation from the axis and the
    thrust, against time, with each run's breakthrough marked.

    Args:
        task: the :class:`~vgt7sim.tasks.drilling.task.DrillingTask`.
        runs: each run's series, by controller name.
        metrics: each run's summary block (its ``breakthrough_s``), by controller name.
        color: ``color(name, i)``, the colour of the i-th run.
    """
    geometry = next(iter(metrics.values()))
    title = f"task {task.name}"
    e, a = np.array(geometry["entry_m"]), np.array(geometry["axis"])
    fig, axes = plt.subplots(4, 1, figsize=(9.5, 9.5), sharex=True, layout="constrained")
    first = next(iter(runs.values()))
    axes[0].plot(first["t"], (first["r_des"] - e) @ a * 1e3, color="#222222", lw=2.0, label="planned")
    top = 0.0
    for k, thickness in enumerate(geometry["layers_mm"]):
        axes[0].axhspan(top, top + thickness, color="#d9c9a3" if k % 2 == 0 else "#efe6cf", alpha=0.6, lw=0,
                        label="plate (cortical / cancellous)" if k == 0 else None)
        top += thickness
    axes[0].axhline(geometry["planned_depth_mm"], color="k", ls=":", lw=0.8, label="planned depth")
    for i, (name, s) in enumerate(runs.items()):
        c = color(name, i)
        rel = s["r_tip"] - e
        d = rel @ a
        lag = ((s["r_des"] - e) @ a - d) * 1e6
        lateral = np.maximum(np.linalg.norm(rel - d[:, None] * a, axis=1) * 1e6, 1e-3)  # 1 nm floor for the log axis
        axes[0].plot(s["t"], d * 1e3, lw=1.0, ls="--", color=c, label=name)
        axes[1].plot(s["t"], lag, lw=0.9, color=c, label=name)
        axes[2].plot(s["t"], lateral, lw=0.7, color=c, label=name)
        axes[3].plot(s["t"][:-1], s["thrust"][:-1], lw=0.9, color=c, label=name)
        t_bt = metrics.get(name, {}).get("breakthrough_s")
        if t_bt is not None:
            for ax in axes:
                ax.axvline(t_bt, color=c, ls=":", lw=1.0)
    axes[0].set_ylabel("depth [mm]")
    axes[1].set_ylabel("lag behind plan [um]\n(symlog: linear within 1 um)")
    axes[1].axhline(0.0, color="k", lw=0.6)
    axes[1].set_yscale("symlog", linthresh=1.0)  # micrometre and 0.4 mm lags on one axis
    axes[2].set_ylabel("lateral deviation [um]\n(log)")
    axes[2].set_yscale("log")
    axes[3].set_ylabel("thrust [N]")
    axes[3].set_xlabel("t [s]   (dotted verticals: breakthrough of the far cortex)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle(f"{title}: depth, lag, lateral deviation and thrust")
    return fig
