"""Every number the analyses give, written to one JSON file, to compare two versions of the code bit for bit: the
stability analysis of every shipped controller on every shipped profile (Case 2 with forces) and of the 38
combinations of ``experiments/stability_check.py``, the bound of every shipped profile for Case 2 and for drilling,
and the identification of random robots (``experiments/identify_study.py``'s draws).

    python benchmarks/analysis_fingerprint.py OUT.json [--robots 30] [--bound-points 11] [--skip bound,identify]
    python benchmarks/analysis_fingerprint.py --compare BEFORE.json AFTER.json

``--compare`` prints, per section, how many numbers are equal bit for bit and the largest relative difference of
the others; it exits 1 if any differ. Floats are written with ``repr`` (JSON's own), so equal files mean equal bits.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

PROFILES = ("ideal", "delay", "industrial", "budget", "industrial-drive", "budget-drive")
CONTROLLERS = ("cfc", "scm", "dob", "dob-hw")


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, np.floating | float):
        x = float(x)
        return x if math.isfinite(x) else repr(x)
    if isinstance(x, np.integer):
        return int(x)
    return x


def stability() -> dict:
    from vgt7sim import RunSpec
    from vgt7sim.analysis.stability import analyze

    out = {}
    for hw in PROFILES:
        for ctl in CONTROLLERS:
            out[f"{ctl}@{hw}"] = analyze(RunSpec(case=2, controller=ctl, forces=True, hardware=hw)).as_dict()
    import stability_check as sc

    for ctl in sc.CONTROLLERS:
        for hw in sc.HARDWARE:
            out[f"grid:{ctl[0]}@{hw[0]}"] = analyze(sc.spec_of(ctl, hw, 4.0)).as_dict()
    for ctl, hw in sc.EXTRA:
        out[f"grid:{ctl[0]}@{hw[0]}"] = analyze(sc.spec_of(ctl, hw, 4.0)).as_dict()
    return out


def bounds(points: int) -> dict:
    from vgt7sim import RunSpec
    from vgt7sim.analysis.bound import bound
    from vgt7sim.errors import ParameterError

    out = {}
    for hw in PROFILES:
        for name, spec in (("case2", RunSpec(case=2, controller="dob-hw", forces=True, hardware=hw)),
                           ("drilling", RunSpec(task="drilling", controller="dob-hw", forces=True, hardware=hw))):
            t0 = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    b = bound(spec, points=points).as_dict()
            except ParameterError as exc:
                b = {"refused": str(exc)}
            out[f"{name}@{hw}"] = b
            print(f"  bound {name}@{hw}: {b.get('rms_um', b.get('refused'))} ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
    return out


def identification(robots: int) -> dict:
    from vgt7sim.calibration.drive_procedure import identify_drive, random_drive_robot

    out = {}
    for robot in range(robots):
        t0 = time.perf_counter()
        plant, hw, truth = random_drive_robot(np.random.default_rng(robot), hardware="industrial")
        ident = identify_drive(plant, hw, seed=robot, truth=truth)
        out[str(robot)] = {"estimates": {k: np.asarray(v).tolist() for k, v in ident.fit.__dict__.items()
                                         if isinstance(v, np.ndarray | float | int)},
                           "errors": {k: v.tolist() for k, v in ident.errors().items()}}
        print(f"  robot {robot}: {time.perf_counter() - t0:.0f} s", flush=True)
    return out


def flat(x, prefix=""):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from flat(v, f"{prefix}.{k}" if prefix else k)
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from flat(v, f"{prefix}[{i}]")
    else:
        yield prefix, x


def compare(before: Path, after: Path) -> int:
    a, b = json.loads(before.read_text()), json.loads(after.read_text())
    bad = 0
    for section in sorted(set(a) | set(b)):
        if section == "machine":
            continue
        fa, fb = dict(flat(a.get(section, {}))), dict(flat(b.get(section, {})))
        keys = sorted(set(fa) | set(fb))
        same = sum(fa.get(k, object()) == fb.get(k, object()) for k in keys)
        rel, where = 0.0, ""
        for k in keys:
            x, y = fa.get(k), fb.get(k)
            if x != y:
                if isinstance(x, float) and isinstance(y, float):
                    r = abs(x - y) / max(abs(x), abs(y), 1e-300)
                    if r > rel:
                        rel, where = r, k
                elif not where or rel == 0.0:
                    rel, where = math.inf, f"{k}: {x!r:.60} -> {y!r:.60}"
        print(f"{section}: {len(keys)} values, {same} equal bit for bit"
              + (f"; largest relative difference {rel:.3g} at {where}" if same != len(keys) else ""))
        bad += same != len(keys)
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--robots", type=int, default=30)
    ap.add_argument("--bound-points", type=int, default=11)
    ap.add_argument("--skip", default="", help="comma-separated sections to leave out: stability, bound, identify")
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*map(Path, args.compare))
    if not args.out:
        ap.error("give OUT.json or --compare BEFORE AFTER")
    import vgt7sim

    skip = set(filter(None, args.skip.split(",")))
    result = {"machine": {"python": sys.version.split()[0], "platform": platform.platform(),
                          "processor": platform.processor(), "vgt7sim": vgt7sim.__version__}}
    for name, fn in (("stability", stability), ("bound", lambda: bounds(args.bound_points)),
                     ("identify", lambda: identification(args.robots))):
        if name in skip:
            continue
        t0 = time.perf_counter()
        result[name] = _clean(fn())
        print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
        Path(args.out).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
