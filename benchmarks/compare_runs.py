"""Compare two output directories of ``vgt7sim run`` run by run: every number of every ``summary.json`` and every
array of every ``timeseries.npz``.

    python benchmarks/compare_runs.py BEFORE_DIR AFTER_DIR [--rename OLD=NEW ...]

Arrays are compared byte for byte (dtype, shape and bytes); summaries number by number after flattening (a key
renamed between the two is given as ``--rename OLD=NEW``; keys only one side has are listed, not failed). Prints one
line per run and a verdict; exits 1 if any number or array differs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def flatten(x, prefix: str = "") -> dict[str, object]:
    if isinstance(x, dict):
        out = {}
        for k, v in x.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(x, list):
        out = {}
        for i, v in enumerate(x):
            out.update(flatten(v, f"{prefix}[{i}]"))
        return out
    return {prefix: x}


def numbers(d: dict) -> dict[str, float]:
    return {k: v for k, v in d.items() if isinstance(v, int | float) and not isinstance(v, bool)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--rename", action="append", default=[], help="OLD=NEW: a summary key renamed")
    ap.add_argument("--ignore", action="append", default=["versions", "format_version"],
                    help="summary keys (prefixes) not compared")
    a = ap.parse_args(argv)
    renames = dict(r.split("=", 1) for r in a.rename)
    before, after = Path(a.before), Path(a.after)
    runs = sorted(d.name for d in before.iterdir() if (d / "summary.json").exists())
    bad = 0
    for name in runs:
        b, c = before / name, after / name
        if not (c / "summary.json").exists():
            print(f"{name}: missing in {after}")
            bad += 1
            continue
        sb, sc = (flatten(json.loads((d / "summary.json").read_text())) for d in (b, c))
        for old, new in renames.items():
            sb = {(new + k[len(old):] if k == old or k.startswith(old + ".") or k.startswith(old + "[") else k): v
                  for k, v in sb.items()}
        nb, nc = (numbers({k: v for k, v in s.items() if not any(k.startswith(p) for p in a.ignore)}) for s in (sb, sc))
        diff = [k for k in nb if k in nc and nb[k] != nc[k]]
        only = sorted(set(nb) ^ set(nc))
        zb, zc = np.load(b / "timeseries.npz"), np.load(c / "timeseries.npz")
        arrays = [k for k in zb.files if k not in zc.files or zb[k].dtype != zc[k].dtype or zb[k].shape != zc[k].shape
                  or zb[k].tobytes() != zc[k].tobytes()]
        extra = sorted(set(zc.files) - set(zb.files))
        same_bytes = (b / "timeseries.npz").read_bytes() == (c / "timeseries.npz").read_bytes()
        ok = not diff and not arrays
        bad += not ok
        print(f"{name}: {len(nb)} numbers, {len(diff)} differ{(' ' + str(diff[:4])) if diff else ''}; "
              f"{len(zb.files)} arrays, {len(arrays)} differ{(' ' + str(arrays)) if arrays else ''}; "
              f"npz file {'byte-identical' if same_bytes else 'differs'}"
              + (f"; keys on one side only: {only[:6]}" if only else "") + (f"; new arrays {extra}" if extra else ""))
    print(f"{len(runs)} runs: " + ("every number and every array equal" if not bad else f"{bad} differ"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
