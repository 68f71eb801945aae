"""A hundred hostile inputs no test names, tried as a new user would, each in a process of its own, and classified:

* clean: exit code 2 and one line ``vgt7sim: error: ...`` (or, from Python, a vgt7sim error);
* accepted: exit code 0 (a value that is in fact valid: read the line to judge it);
* traceback: any traceback;
* hang: no answer within the time limit;
* other: anything else (another exit code, several lines).

    python tools/hostile_inputs.py [--out results/hostile]            # rounds 2-3 (hostile_cases3.py)
    python tools/hostile_inputs.py --round 4 --out results/hostile4   # round 4 (hostile_cases4.py)
    python tools/hostile_inputs.py --round 5 --out results/hostile5   # round 5 (hostile_cases5.py)
    python tools/hostile_inputs.py --round 6 --out results/hostile6   # round 6 (hostile_cases6.py)

Writes ``results.json`` and ``results.md`` (one row per input: what was typed, the class, the last line).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hostile_cases3
import hostile_cases4
import hostile_cases5
import hostile_cases6

from vgt7sim.files import atomic_write_json, atomic_write_text


def classify(rc: int | None, err: str, api: bool) -> str:
    if rc is None:
        return "hang"
    if "Traceback" in err:
        return "traceback"
    lines = [x for x in err.strip().splitlines() if x.strip()]
    if api:
        return "clean" if rc == 2 else "accepted" if rc == 0 else "other"
    if rc == 0:
        return "accepted"
    errors = [x for x in lines if x.startswith("vgt7sim") and "error:" in x]  # ours, or argparse's "vgt7sim run: error:"
    if rc == 2 and lines and len(errors) == 1 and errors[0] == lines[-1]:
        return "clean"
    return "other"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/hostile")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--round", type=int, choices=[3, 4, 5, 6], default=3, help="which set of inputs (default 3)")
    ap.add_argument("--match", default=None, help="only the inputs whose text contains this (e.g. gym)")
    a = ap.parse_args()
    cases_module = {3: hostile_cases3, 4: hostile_cases4, 5: hostile_cases5, 6: hostile_cases6}[a.round]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        cases_module.make_files(base)
        cases = [(c, False) for c in cases_module.cli_cases(base)] + [(c, True) for c in cases_module.api_cases()]
        if a.match is not None:
            cases = [(c, api) for c, api in cases if a.match in (c if api else " ".join(c))]
        for i, (case, api) in enumerate(cases):
            cmd = ([sys.executable, "-c", case] if api else [sys.executable, "-m", "vgt7sim", *case])
            start = time.perf_counter()
            try:
                p = subprocess.run(cmd, capture_output=True, text=True, timeout=a.timeout, cwd=base,
                                   env={**os.environ, "PYTHONUNBUFFERED": "1"})
                rc, err = p.returncode, p.stderr + (p.stdout if api else "")
            except subprocess.TimeoutExpired:
                rc, err = None, ""
            kind = classify(rc, err, api)
            last = (err.strip().splitlines() or [""])[-1][:200]
            what = case if api else "vgt7sim " + " ".join(case)
            rows.append({"input": what.replace(str(base), "TMP"), "class": kind, "rc": rc, "last_line":
                         last.replace(str(base), "TMP"), "seconds": round(time.perf_counter() - start, 2)})
            print(f"[{i + 1}/{len(cases)}] {kind:9s} {rows[-1]['input'][:90]}", file=sys.stderr, flush=True)
    counts = {k: sum(r["class"] == k for r in rows) for k in ("clean", "accepted", "traceback", "hang", "other")}
    out = Path(a.out)
    atomic_write_json(out / "results.json", {"counts": counts, "rows": rows})
    def shown(r: dict) -> str:  # a Python snippet by its statement, a command line as typed
        return r["input"].split("try:")[-1].split("except")[0].strip()[:100]

    table = ["| input | class | last line |", "|---|---|---|"] + [
        f"| `{shown(r)}` | {r['class']} | {r['last_line'][:140].replace('|', '/')} |" for r in rows]
    atomic_write_text(out / "results.md", f"{len(rows)} inputs: " + ", ".join(f"{k} {v}" for k, v in counts.items())
                      + "\n\n" + "\n".join(table) + "\n")
    print(f"{len(rows)} inputs: " + ", ".join(f"{k} {v}" for k, v in counts.items()))


if __name__ == "__main__":
    main()
