"""Mutation testing with a curated list: apply each mutant of ``mutation/mutants.toml`` to a scratch copy of the
repository, run its tests there, and report which ones the suite kills (it must kill every one).

    python mutation/run.py                     # every mutant, its own tests, 2 at a time (about 6 min)
    python mutation/run.py --full --jobs 1     # every mutant against the whole suite (roughly an hour; not timed)
    python mutation/run.py --only control-ga-pairing,sim-tool-force-sign

Writes ``results/mutation/results.json`` and ``report.md`` (atomically; one line per mutant as it finishes).
Exit code 1 when a mutant survives or a mutant no longer applies (its ``find`` is not in the file exactly once).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MUTANTS = ROOT / "mutation" / "mutants.toml"
#: What a scratch copy needs to run the suite.
COPIED = ("vgt7sim", "tests", "mjcf", "experiments", "examples", "pyproject.toml")


def load_mutants(path: Path = MUTANTS) -> list[dict]:
    """The curated mutants, each checked to apply exactly once to the current source."""
    mutants = tomllib.loads(path.read_text())["mutant"]
    ids = [m["id"] for m in mutants]
    if len(set(ids)) != len(ids):
        raise SystemExit(f"{path}: duplicate mutant ids")
    for m in mutants:
        text = (ROOT / m["file"]).read_text()
        if text.count(m["find"]) != 1:
            raise SystemExit(f"mutant {m['id']}: its find text occurs {text.count(m['find'])} times in {m['file']}, "
                             "expected exactly once (the code moved: update mutation/mutants.toml)")
    return mutants


def run_mutant(m: dict, *, full: bool, timeout: float) -> dict:
    """Apply one mutant in a scratch copy and run its tests; returns its result row."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"mutant-{m['id']}-") as tmp:
        scratch = Path(tmp)
        for name in COPIED:
            src = ROOT / name
            if src.is_dir():
                # numba's cache files come along (copytree keeps the sources' times, so a kernel of an unmutated
                # file loads; the mutated file's kernels recompile, its source stamp having changed)
                shutil.copytree(src, scratch / name, ignore=shutil.ignore_patterns("*.pyc"))
            else:
                shutil.copy2(src, scratch / name)
        target = scratch / m["file"]
        target.write_text(target.read_text().replace(m["find"], m["replace"], 1))
        env = {**os.environ, "PYTHONPATH": str(scratch), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        tests = [] if full else list(m["tests"])
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-n", "0", "-p", "no:cacheprovider", *tests]
        try:
            proc = subprocess.run(cmd, cwd=scratch, env=env, capture_output=True, text=True, timeout=timeout)
            out, rc = proc.stdout + proc.stderr, proc.returncode
        except subprocess.TimeoutExpired:
            out, rc = "", -1
    failed = re.findall(r"^FAILED (\S+)", out, flags=re.M) or re.findall(r"^ERROR (\S+)", out, flags=re.M)
    status = "killed" if rc not in (0, -1) else ("timeout" if rc == -1 else "SURVIVED")
    return {"id": m["id"], "file": m["file"], "why": m["why"], "status": status, "killed_by": failed[0] if failed else "",
            "tests": "whole suite" if full else " ".join(m["tests"]), "seconds": round(time.perf_counter() - start, 1)}


def report(rows: list[dict]) -> str:
    lines = [f"{sum(r['status'] == 'killed' for r in rows)} of {len(rows)} mutants killed.", "",
             "| mutant | what it breaks | status | killed by | s |", "|---|---|---|---|---:|"]
    for r in rows:
        lines.append(f"| {r['id']} | {r['why']} | {r['status']} | {r['killed_by'] or '-'} | {r['seconds']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default=None, help="comma-separated mutant ids")
    ap.add_argument("--full", action="store_true", help="run the whole suite against each mutant")
    ap.add_argument("--jobs", type=int, default=2, help="mutants at a time (default 2)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per mutant (default 900)")
    ap.add_argument("--out", default=str(ROOT / "results" / "mutation"), help="output directory")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from vgt7sim.files import atomic_write_json, atomic_write_text  # the repository's own atomic writers

    mutants = load_mutants()
    if args.only:
        wanted = set(args.only.split(","))
        unknown = wanted - {m["id"] for m in mutants}
        if unknown:
            raise SystemExit(f"unknown mutant ids {sorted(unknown)}; valid: {', '.join(m['id'] for m in mutants)}")
        mutants = [m for m in mutants if m["id"] in wanted]
    out = Path(args.out)
    rows: list[dict] = []
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for row in pool.map(lambda m: run_mutant(m, full=args.full, timeout=args.timeout), mutants):
            rows.append(row)
            print(f"{row['status']:9s} {row['id']:32s} {row['killed_by'] or '-'}  ({row['seconds']:.0f} s)", flush=True)
            atomic_write_json(out / "results.json", rows)
    text = report(rows)
    atomic_write_text(out / "report.md", text)
    print(text)
    return 0 if all(r["status"] == "killed" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
