"""The cone of reachable tool axes: how far the drill axis can tilt, towards each azimuth, at a few tip positions.

    python experiments/tool_axis_cone.py [--azimuths 24] [--workers 2] [--out results/tool_axis_cone]

At each point (the drilling task's entry and the three waypoints of Case 2) and each azimuth, the largest tilt of
an axis leaning that way that can be held with the tip there, within the joint limits
(:func:`vgt7sim.planning.ik.reachable_tilt`: continuation in the tilt with the exact axis IK, then bisection to
0.05 deg). Writes ``cone.json`` and ``cone.png`` (a polar plot: azimuth round, tilt out; the drilling task's
axis marked) and prints the smallest and largest reachable tilt at each point.
"""

from __future__ import annotations

import argparse
import io
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vgt7sim.files import atomic_write_bytes, atomic_write_json
from vgt7sim.params import Params
from vgt7sim.planning.ik import reachable_tilt
from vgt7sim.planning.tool_axis import tilt_azimuth
from vgt7sim.tasks.cases import case_study
from vgt7sim.tasks.registry import load_task


def _tilt(job: tuple[tuple[float, float, float], float]) -> float:
    r, az = job
    return reachable_tilt(np.array(r), az, Params.nominal(), step=np.radians(2.0), tol=np.radians(0.05))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--azimuths", type=int, default=24)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/tool_axis_cone")
    args = ap.parse_args()
    task = load_task("drilling")
    points = {"drilling entry": task.entry, **{f"Case 2 waypoint {i + 1}": p
                                                for i, p in enumerate(case_study(2).path.points)}}
    az = np.linspace(-np.pi, np.pi, args.azimuths, endpoint=False)
    jobs = [(tuple(p), float(a)) for p in points.values() for a in az]
    with ProcessPoolExecutor(args.workers) as pool:
        tilts = np.array(list(pool.map(_tilt, jobs))).reshape(len(points), len(az))
    out = Path(args.out)
    atomic_write_json(out / "cone.json", {"azimuth_deg": np.degrees(az).tolist(),
                                          "points": {name: {"r_m": list(p), "max_tilt_deg": np.degrees(t).tolist()}
                                                     for (name, p), t in zip(points.items(), tilts, strict=True)}})
    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    for (name, p), t in zip(points.items(), tilts, strict=True):
        closed = np.append(az, az[0]), np.degrees(np.append(t, t[0]))
        ax.plot(*closed, lw=1.5, label=f"{name} ({p[0] * 1e3:.0f}, {p[1] * 1e3:.0f}, {p[2] * 1e3:.0f}) mm")
        print(f"{name}: reachable tilt {np.degrees(t.min()):.2f} .. {np.degrees(t.max()):.2f} deg over the azimuths")
    tilt, azimuth = tilt_azimuth(task.axis_vector)
    ax.plot([azimuth], [np.degrees(tilt)], "k*", ms=12, label="the drilling task's axis")
    ax.set_title("largest reachable tilt of the tool axis [deg], by azimuth", fontsize=10)
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.1, -0.18))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    print(f"wrote {atomic_write_bytes(out / 'cone.png', buf.getvalue())}")


if __name__ == "__main__":
    main()
