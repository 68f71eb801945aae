"""A recorded run as a rerun recording: ``vgt7sim export RUN_DIR --rerun FILE.rrd`` (the optional ``rerun`` extra).

One timeline, ``time`` (the run's simulated time), carries

* **every recorded series** of the run directory under ``series/NAME`` (one scalar per component: the error, the
  leg forces, the tool force and a controller's estimate of it, SCM's activity and gains, the plant's ``qpos``...),
  sample for sample;
* **the 3D scene** under ``scene/``: each body of the truss as its MJCF geoms (capsules, cylinders, boxes) moving
  with its pose from the recorded ``qpos`` (MuJoCo's forward kinematics), the desired path, the tip, and its trace
  up to the time shown.

The export replays what was recorded; it never simulates. :func:`read_series` reads a recording back (rerun's
dataframe API) for the tests.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vgt7sim.errors import OutputPathError, ParameterError
from vgt7sim.files import check_writable_file
from vgt7sim.output.replay import qpos_addresses, trace_indices
from vgt7sim.output.run_dir import load_run
from vgt7sim.sim.mjcf import load_model

#: The timeline of the recording.
TIMELINE = "time"
#: How many times the tip's trace is logged again, grown to the time shown (each thinned to TRACE_POINTS points).
TRACE_UPDATES, TRACE_POINTS = 200, 600


def _rerun():
    try:  # optional: the rerun extra
        import rerun as rr
    except ImportError:
        raise ParameterError("vgt7sim export --rerun needs the rerun extra: pip install 'vgt7sim[rerun]'") from None
    return rr


def _geoms(rr, model, body: int) -> list:
    """The body's visible geoms as rerun archetypes in the body's frame."""
    import mujoco

    out = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body or model.geom_group[g] == 0:
            continue
        kind, size, pos = int(model.geom_type[g]), model.geom_size[g], model.geom_pos[g]
        w, x, y, z = model.geom_quat[g]
        quat = rr.Quaternion(xyzw=[x, y, z, w])
        colour = [int(255 * c) for c in model.geom_rgba[g]]
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            out.append(rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[pos - _axis(quat, size[1])],
                                     quaternions=[quat], colors=[colour]))
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            out.append(rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=[quat],
                                      colors=[colour]))
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            out.append(rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[quat], colors=[colour]))
    return out


def _axis(quat, half: float) -> np.ndarray:
    """The half-length vector along a capsule's z axis (rerun's capsule starts at its translation)."""
    x, y, z, w = quat.xyzw
    return half * np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def body_poses(model, qpos15: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each body's position (N, nbody, 3) [m] and orientation quaternion (N, nbody, 4) as (x, y, z, w), from the
    recorded joints (N, 15), by MuJoCo's forward kinematics."""
    import mujoco

    data = mujoco.MjData(model)
    qadr = qpos_addresses(model)
    pos = np.empty((len(qpos15), model.nbody, 3))
    quat = np.empty((len(qpos15), model.nbody, 4))
    for k, q in enumerate(qpos15):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        pos[k] = data.xpos
        quat[k] = data.xquat[:, [1, 2, 3, 0]]
    return pos, quat


def export_rerun(run_dir: Path | str, out: Path | str) -> Path:
    """Write the recording of a run directory to ``out`` (``.rrd``; module docstring).

    Raises:
        RunDirectoryError: not a run directory; OutputPathError: ``out`` not writable or not ``.rrd``;
        ParameterError: rerun is not installed.
    """
    out = check_writable_file(out, suffix=".rrd")
    rr = _rerun()
    rec = load_run(run_dir)
    s = rec.series
    t = np.asarray(s["t"], dtype=float)
    label = rec.summary.get("label", rec.dir.name)
    stream = rr.RecordingStream("vgt7sim", recording_id=label)
    tmp = out.with_name(f".{out.name}.tmp")
    stream.save(str(tmp))
    index = [rr.TimeColumn(TIMELINE, duration=t)]
    for key, values in s.items():
        if key == "t":
            continue
        v = np.asarray(values, dtype=float).reshape(len(t), -1)
        stream.send_columns(f"series/{key}", indexes=index, columns=rr.Scalars.columns(scalars=v))
    model = load_model(rec.plant_params)
    pos, quat = body_poses(model, s["qpos"])
    for b in range(1, model.nbody):
        path = f"scene/bodies/{model.body(b).name}"
        for i, shape in enumerate(_geoms(rr, model, b)):
            stream.log(f"{path}/geom{i}", shape, static=True)
        stream.send_columns(path, indexes=index, columns=rr.Transform3D.columns(translation=pos[:, b],
                                                                                  quaternion=quat[:, b]))
    stream.log("scene/desired_path", rr.LineStrips3D([s["r_des"]], colors=[[30, 30, 30]]), static=True)
    stream.send_columns("scene/tip", indexes=index, columns=rr.Points3D.columns(positions=s["r_tip"]))
    updates = np.unique(np.linspace(0, len(t) - 1, min(TRACE_UPDATES, len(t))).astype(int))
    for k in updates:
        idx = trace_indices(int(k), TRACE_POINTS)
        stream.set_time(TIMELINE, duration=float(t[k]))
        stream.log("scene/trace", rr.LineStrips3D([s["r_tip"][idx]], colors=[[0, 200, 50]]))
    stream.flush()
    stream.disconnect()
    try:
        tmp.replace(out)
    except OSError as exc:
        raise OutputPathError(f"cannot write {out}: {exc.strerror or exc}") from None
    return out


def read_series(rrd: Path | str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The ``series/*`` of a recording read back by rerun's dataframe API: the times [s] and each series (N, k)."""
    rr = _rerun()
    with rr.server.Server(datasets={"run": [str(rrd)]}) as server:
        client = server.client()  # kept while the query runs (the reader borrows its context)
        frame = client.get_dataset("run").reader(index=TIMELINE).to_pandas()
        del client
    times = frame[TIMELINE].to_numpy()
    t = np.array([x / np.timedelta64(1, "s") if isinstance(x, np.timedelta64) else x.total_seconds()
                  for x in times])
    series = {}
    for col in frame.columns:
        if col.startswith("/series/") and col.endswith(":Scalars:scalars"):
            key = col[len("/series/"):-len(":Scalars:scalars")]
            series[key] = np.array([np.asarray(v, dtype=float) for v in frame[col]])
    order = np.argsort(t)
    return t[order], {k: v[order] for k, v in series.items()}
