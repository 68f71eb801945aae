"""Reports of a mismatch study: the tables (CSV, JSON), the markdown summary and the plots."""

from __future__ import annotations

import csv
import io
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vgt7sim.files import atomic_write_bytes, atomic_write_json, atomic_write_text
from vgt7sim.output.figures import COLORS
from vgt7sim.studies.factors import FACTORS, factor
from vgt7sim.studies.spec import Study


def table_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows without wall-clock columns (what must be equal between two runs of a study)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def write_tables(study: Study, rows: Sequence[dict[str, Any]], out: Path) -> None:
    """results.csv, results.json, plots and summary.md of a study."""
    cols = ["trial", "index", "controller"] + [f"level_{n}" for n in study.factor_names] + list(study.metrics) + [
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
    hardware = any(FACTORS[n].target == "hardware" for n in study.factor_names if n in FACTORS)
    target = {"plant": "the robot's hardware, the controller told the study's" if hardware else
              "the plant (MuJoCo), controller nominal",
              "model": "what the controller is told of its hardware, the robot's unchanged" if hardware else
              "the controller's model and planner, plant nominal",
              "both": "the robot's hardware, and the controller knows it" if hardware else
              "the plant and the controller's model alike"}[study.perturb]
    if study.hardware != "ideal":
        target += f"; hardware {study.hardware}"
    lines = [f"# Mismatch study: {study.name or study.kind}", "",
             (f"the task {study.task}" if study.task else f"Case {study.case}")
             + (f" on the path of {study.path}" if study.path else "")
             + f", forces {'on' if study.forces else 'off'}, perturbed: {target}; "
             f"{len(rows)} trials ({sum(r['status'] != 'ok' for r in rows)} failed).", ""]
    rounded = [n for n in (study.distributions or {}) if factor(n).integer] if study.kind != "sweep" else []
    if rounded:  # the draws of a factor of whole levels are rounded to the nearest one: said, not hidden
        lines += [f"The draws of {', '.join(rounded)} are rounded to whole {factor(rounded[0]).unit} (the trials' "
                  "levels are the rounded ones).", ""]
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
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        reasons = Counter(r["failure"].split(":", 1)[0] for r in failed)
        lines += ["", f"**{len(failed)} trial{'s' if len(failed) != 1 else ''} failed** ("
                  + ", ".join(f"{n} {kind}" for kind, n in reasons.most_common()) + "; rerun with `--retry-failed` "
                  "to try them again):", ""]
        lines += [f"- {r['trial']}: {' '.join(r['failure'].split('|')[0].split())[:200]}" for r in failed[:20]]
        if len(failed) > 20:
            lines.append(f"- ... and {len(failed) - 20} more (trials/*.json)")
    return "\n".join(lines) + "\n"


def plot(study: Study, rows: Sequence[dict[str, Any]], out: Path) -> Path:
    """max |e| against the level (sweep) or its distribution (Monte Carlo), per controller."""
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
        values = [r[m] for r in rows if r["status"] == "ok" for m in ("max_error_mm", "rms_error_mm")]
        spread = bool(values) and min(values) > 0 and max(values) / min(values) > 30
        for ax, what in zip(axes, ("max", "RMS"), strict=True):
            ax.set_xlabel(f"{f.name} [{f.unit}]")
            ax.set_ylabel(f"{what} |e| [mm]")
            if spread:  # errors from micrometres to millimetres: on a log scale
                ax.set_yscale("log")
            ax.grid(alpha=0.3)
            ax.legend()
        where = f"the task {study.task}" if study.task else f"Case {study.case}"
        hw = "" if study.hardware == "ideal" else f", hardware {study.hardware}"
        fig.suptitle(f"{where}: tracking error vs {f.description} ({study.perturb} perturbed{hw})")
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
    return atomic_write_bytes(path, buf.getvalue())
