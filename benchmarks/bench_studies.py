"""Whole commands, timed as a user runs them: SCM with forces, the combined Monte Carlo, the first run's compile.

    python benchmarks/bench_studies.py [--skip-montecarlo] [--cold]

* ``vgt7sim run --case 2 --controller scm --forces`` in a fresh process (plan and kernel loading included);
  goal (issue 12): at most 15 s on 2 cores (about 65 s before it).
* ``vgt7sim mismatch experiments/studies/combined_montecarlo.toml --workers 2`` (12 samples x CFC, SCM);
  goal: at most half of the 5 minutes it took before.
* ``--cold``: first empties numba's cache of this checkout, so that the first command pays the compile
  (goal: at most 20 s more for the first ``vgt7sim run``, at most 1 s of loading afterwards).

Each command runs in a temporary output directory; the table gives its wall time and its headline numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine, table

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str]) -> tuple[float, str]:
    """Wall time [s] of a command in a fresh process, and its stderr."""
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env={**os.environ, "MUJOCO_GL": "egl"},
                          check=False)
    wall = time.perf_counter() - start
    if proc.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall, proc.stderr


def clear_cache() -> int:
    """Delete numba's cache files of this checkout's package; returns how many."""
    n = 0
    for p in (ROOT / "vgt7sim").rglob("__pycache__/*"):
        if p.suffix in (".nbi", ".nbc"):
            p.unlink()
            n += 1
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--skip-montecarlo", action="store_true")
    ap.add_argument("--cold", action="store_true", help="empty numba's cache first (the first run compiles)")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    exe = [sys.executable, "-m", "vgt7sim.cli"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        if args.cold:
            print(f"removed {clear_cache()} cached kernel files")
            wall, err = timed([*exe, "run", "--case", "1", "--controller", "cfc", "--duration", "0.1", "--no-figures",
                               "--out", f"{tmp}/cold"])
            compiled = "compiling" in err
            rows.append(["first `vgt7sim run` after an install (Case 1 CFC, 0.1 s)", f"{wall:.1f}",
                         "printed the compile line" if compiled else "no compile line"])
            wall, _ = timed([*exe, "run", "--case", "1", "--controller", "cfc", "--duration", "0.1", "--no-figures",
                             "--out", f"{tmp}/warm"])
            rows.append(["the same again (kernels from the cache)", f"{wall:.1f}", ""])
        wall, _ = timed([*exe, "run", "--case", "2", "--controller", "scm", "--forces", "--no-figures",
                         "--out", f"{tmp}/scm"])
        s = json.loads((Path(tmp) / "scm" / "case2_scm_forces" / "summary.json").read_text())
        rows.append(["vgt7sim run --case 2 --controller scm --forces (goal 15 s)", f"{wall:.1f}",
                     f"RMS {s['rms_error_mm']:.4f} mm, max {s['max_error_mm']:.4f} mm, "
                     f"{s['scm_active_steps']} GA activations"])
        if not args.skip_montecarlo:
            wall, _ = timed([*exe, "mismatch", "experiments/studies/combined_montecarlo.toml", "--workers", "2",
                             "--out", f"{tmp}/mc"])
            summary = (Path(tmp) / "mc" / "summary.md").read_text().strip().splitlines()
            rows.append(["vgt7sim mismatch combined_montecarlo.toml --workers 2 (goal 150 s)", f"{wall:.1f}",
                         f"{len(summary)} summary lines"])
            print("\n".join(summary))
    print(table(["command", "wall [s]", "result"], rows))


if __name__ == "__main__":
    main()
