"""Render time per frame at 640x480 (CPU, Mesa through EGL), with and without the drawn paths.

    python benchmarks/bench_render.py [RUN_DIR]

Makes a short Case 1 run first if no run directory is given.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import machine, table

from vgt7sim import RunSpec, run
from vgt7sim.output.render import RenderSettings, Replay, Scene, overlay
from vgt7sim.output.run_dir import write_run


def main() -> None:
    if len(sys.argv) > 1:
        run_dir = Path(sys.argv[1])
    else:
        run_dir = write_run(run(RunSpec(case=1, duration=1.0)), Path(tempfile.mkdtemp()) / "case1_cfc", figures=False)
    rec = Replay(run_dir)
    rows = []
    for camera in ("front", "follow"):
        scene = Scene(rec.plant_params, RenderSettings(camera=camera, width=640, height=480))
        path = rec.path_points(400)
        times = {"plain": [], "paths": [], "paths+overlay": []}
        for k in range(0, len(rec.t), 25):
            scene.set_state(rec.series["qpos"][k])
            t0 = time.perf_counter()
            scene.frame()
            times["plain"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            img = scene.frame(path=path, trace=rec.trace_points(float(rec.t[k]), 400))
            times["paths"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            img = scene.frame(path=path, trace=rec.trace_points(float(rec.t[k]), 400))
            overlay(img, ["t", "|e|"])
            times["paths+overlay"].append(time.perf_counter() - t0)
        scene.close()
        for kind, ts in times.items():
            rows.append([camera, kind, f"{np.median(ts) * 1e3:.1f}", f"{1 / np.median(ts):.1f}"])
    print(f"machine: {machine()}")
    print(table(["camera", "frame", "median time per frame [ms]", "frames per second"], rows))


if __name__ == "__main__":
    main()
