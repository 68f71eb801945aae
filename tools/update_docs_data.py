"""Copy the numbers the docs quote from the files the main job and the experiments write into ``docs/data/``.

The docs quote a number as ``24.7<!--data:NAME:KEY:FORMAT-->``; ``tests/test_docs.py`` holds it to ``docs/data/
NAME.json``. After running an experiment again, run this and the docs test says which quoted numbers went stale.

    python tools/update_docs_data.py [--results results] [--main results/main]

Each data file is the source file's content (or, for per-seed tables, the worst over the seeds, as the page says),
with the path it came from.
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

from vgt7sim.files import atomic_write_json

DOCS_DATA = Path(__file__).resolve().parents[1] / "docs" / "data"


def _worst_hardware(path: Path) -> dict:
    """The hardware study's rows as the page's table shows them: the worst over the seeds of each task, hardware and
    controller (and how many diverged)."""
    data = json.loads(path.read_text())
    rows, bounds, margins = data["rows"], data.get("bounds", {}), data.get("margins", {})
    groups: dict[str, list] = defaultdict(list)
    for r in rows:
        groups[f"{r['task']}/{r['hardware']}/{r['controller']}"].append(r)
    out = {}
    for key, rs in groups.items():
        ok = [r for r in rs if r["diverged_at_s"] is None]
        metrics = [m for m in ("max_um", "rms_um", "plunge_um", "lateral_um", "max_leg_force_N", "limit_fraction",
                               "clip_fraction") if ok and ok[0].get(m) is not None]
        worst = {m: max(r[m] for r in ok) for m in metrics}
        # the seeds' spread beside the worst: a quantised loop's figure is one draw of a distribution
        worst.update({f"{m}_least": min(r[m] for r in ok) for m in metrics})
        worst.update({f"{m}_mean": sum(r[m] for r in ok) / len(ok) for m in metrics})
        bound = bounds.get(key.rsplit("/", 1)[0])
        if bound is not None and ok:
            worst["rms_over_bound"] = worst["rms_um"] / bound["rms_um"]
        out[key] = {**worst, **margins.get(key, {}), "diverged": len(rs) - len(ok), "seeds": len(rs)}
    return {**out, "bounds": bounds}


def _feasibility(path: Path) -> dict:
    """The feasibility study's rows by ``plan/hardware`` (the plan's name with spaces and commas as ``_``)."""
    data = json.loads(path.read_text())
    rows = {f"{re.sub(r'[^A-Za-z0-9-]+', '_', r['plan'])}/{r['hardware']}": r for r in data["rows"]}
    held = [r for r in data["rows"] if r["holds"] is not None]
    return {**rows, "summary": {"claims": len(held), "held": sum(r["holds"] is True for r in held),
                                "plans": len(data["rows"]), "all_hold": data["all_hold"]}}


def _worst_bound_study(path: Path) -> dict:
    """The bound study as its page shows it: the bound by force budget, and the worst over the seeds of each dob-hw
    variant and profile, with its margins (the variant's label as a key: ``dob-hw_disturbance_drift.5``)."""
    data = json.loads(path.read_text())
    out = {"bounds": data["bounds"], "curve": data["curve"], "frictionless": data.get("frictionless"), "variants": {}}
    for key, m in data["margins"].items():
        label, hw = key.rsplit("/", 1)
        ok = [r for r in data["rows"] if (r["variant"], r["hardware"]) == (label, hw) and r["diverged_at_s"] is None]
        rms = max(r["rms_um"] for r in ok)
        slug = re.sub(r"[^A-Za-z0-9.-]+", "_", label)
        out["variants"][f"{slug}/{hw}"] = {**m, "rms_um": rms, "max_um": max(r["max_um"] for r in ok),
                                "rms_over_bound": rms / data["bounds"][hw],
                                "clip_fraction": max(r["clip_fraction"] or 0.0 for r in ok)}
    return out


def _by_level(path: Path) -> dict:
    """A sweep's rows by controller and level (``cfc.-30``), as the page's table reads them."""
    data = json.loads(path.read_text())
    factor = data["study"]["factor"]
    return {"study": data["study"], "rows": {r["controller"]: {} for r in data["rows"]} | {
        c: {f"{r[f'level_{factor}']:g}": r for r in data["rows"] if r["controller"] == c}
        for c in {r["controller"] for r in data["rows"]}}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="results", help="where the experiments wrote (default results)")
    ap.add_argument("--main", default="results/main", help="the main job's output (default results/main)")
    ap.add_argument("--fill", action="store_true",
                    help="also rewrite every quoted number of the README and docs/ from the data (review the diff: the "
                         "prose around a number is not rewritten)")
    args = ap.parse_args()
    res, main_job = Path(args.results), Path(args.main)
    sources = {
        "calibration_study": (res / "calibration_study" / "summary.json", None),
        "hardware_study": (res / "hardware_study" / "hardware_study.json", _worst_hardware),
        "stability_check": (res / "stability_check" / "stability_check.json", None),
        "bound_study": (res / "bound_study" / "bound_study.json", _worst_bound_study),
        "gym_residual": (res / "gym_residual" / "summary.json", None),
        "platform_mass_sweep": (res / "mismatch_platform_mass_sweep" / "results.json", _by_level),
        "main_job": (main_job / "summary.json", lambda p: {r["label"]: r for r in json.loads(p.read_text())}),
        "feasibility_study": (res / "feasibility" / "feasibility.json", _feasibility),
        "margin_rules": (res / "margin_rules" / "margin_rules.json", lambda p: json.loads(p.read_text())["table"]),
        "controller_limits": (res / "controller_limits" / "controller_limits.json",
                              lambda p: json.loads(p.read_text())["table"]),
    }
    DOCS_DATA.mkdir(exist_ok=True)
    for name, (path, derive) in sources.items():
        if not path.exists():
            print(f"skipped {name}: {path} does not exist (run its experiment first)")
            continue
        data = derive(path) if derive else json.loads(path.read_text())
        atomic_write_json(DOCS_DATA / f"{name}.json", {"source": str(path), "data": data})
        print(f"wrote {DOCS_DATA / f'{name}.json'} from {path}")
    if args.fill:
        fill()


#: A number the docs quote, and its marker: ``NUMBER<!--data:NAME:KEY:FORMAT-->`` (tests/test_docs.py reads it too).
MARKER = r"\s*<!--data:([\w-]+):([\w./\[\]-]+):([^>]*?)-->"
QUOTED = re.compile(r"(-?[\d.,]+(?:e-?\d+)?)" + MARKER)
#: The same, where the number is still to be filled (``TBD``).
FILLABLE = re.compile(r"(-?[\d.,]+(?:e-?\d+)?|TBD)" + MARKER)


def lookup(data, key: str):
    """The value at a dotted key (list indices as numbers)."""
    for part in key.split("."):
        data = data[int(part)] if isinstance(data, list) else data[part]
    return data


def render(value, fmt: str) -> str:
    """``format(value, fmt)``; a format ``xK:SPEC`` shows the value times K (mm as um: ``x1000:.1f``)."""
    if fmt.startswith("x"):
        factor, _, fmt = fmt[1:].partition(":")
        value = value * float(factor)
    return format(value, fmt)


def fill() -> None:
    """Rewrite each quoted number from its data file."""
    root = DOCS_DATA.parents[1]
    cache: dict[str, dict] = {}
    for page in [root / "README.md", *sorted((root / "docs").rglob("*.md"))]:
        text = page.read_text()

        def value(m: re.Match) -> str:
            data = cache.setdefault(m.group(2), json.loads((DOCS_DATA / f"{m.group(2)}.json").read_text()))
            return f"{render(lookup(data, m.group(3)), m.group(4))}<!--data:{m.group(2)}:{m.group(3)}:{m.group(4)}-->"

        new = FILLABLE.sub(value, text)
        if new != text:
            page.write_text(new)
            print(f"filled {page}")


if __name__ == "__main__":
    main()
