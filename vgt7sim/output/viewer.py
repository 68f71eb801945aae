"""A recorded run replayed in MuJoCo's interactive viewer: ``vgt7sim view RUN_DIR``.

The viewer is MuJoCo's own (``mujoco.viewer.launch_passive``): the whole mechanism from the recorded ``qpos``, the
desired path and the actual tip's trace drawn into its scene, the time, the speed and the error written over it.
It replays; it never simulates again.

The frame logic is plain code, tested without a display:

* :class:`Playback` is the clock: which recorded sample is shown after a given wall time at a given speed, paused,
  stepped a sample at a time, faster or slower, looping or stopping at the end;
* :func:`drawn` is what is drawn with the sample shown: the desired path and the trace up to it, as polylines;
* :func:`overlay_text` is what is written.

Keys: space pauses and resumes; the right and left arrows step one sample forward and back (pausing); up and down
double and halve the speed; Home goes back to the start.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vgt7sim import gl
from vgt7sim.errors import ParameterError, ViewerError
from vgt7sim.output.replay import DESIRED_RGBA, TRACE_RGBA, qpos_addresses, trace_indices
from vgt7sim.output.run_dir import load_run
from vgt7sim.sim.mjcf import load_model

#: GLFW key codes the viewer answers (GLFW's own numbering, as MuJoCo's viewer passes them on).
KEY_SPACE, KEY_RIGHT, KEY_LEFT, KEY_DOWN, KEY_UP, KEY_HOME = 32, 262, 263, 264, 265, 268
#: The playback speeds allowed.
SPEED_RANGE = (1.0 / 64.0, 64.0)
#: Segments of the drawn path and of the trace (the viewer's scene holds a few thousand geoms).
PATH_SEGMENTS, TRACE_SEGMENTS = 400, 600


def check_speed(speed: float) -> float:
    if isinstance(speed, bool) or not isinstance(speed, int | float) or not (
            SPEED_RANGE[0] <= speed <= SPEED_RANGE[1]):
        raise ParameterError(f"speed must be a number in [{SPEED_RANGE[0]:g}, {SPEED_RANGE[1]:g}] (1: real time), "
                             f"got {speed!r}")
    return float(speed)


@dataclass
class Playback:
    """The replay clock over the recorded sample times ``times`` (ascending) [s].

    Attributes:
        times: the recorded times [s].
        speed: simulated seconds per wall second.
        loop: start again at the end (else stay on the last sample).
        paused: whether the clock stands still.
        sim_time: the simulated time shown [s].
    """

    times: np.ndarray
    speed: float = 1.0
    loop: bool = False
    paused: bool = False
    sim_time: float = field(default=math.nan)

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float)
        if self.times.ndim != 1 or len(self.times) == 0 or np.any(np.diff(self.times) <= 0):
            raise ParameterError("the recorded times must be a non-empty ascending series")
        self.speed = check_speed(self.speed)
        if math.isnan(self.sim_time):
            self.sim_time = float(self.times[0])

    @property
    def index(self) -> int:
        """The sample shown: the last one recorded at or before the simulated time."""
        k = np.searchsorted(self.times, self.sim_time + 1e-9, side="right") - 1
        return int(np.clip(k, 0, len(self.times) - 1))

    @property
    def at_end(self) -> bool:
        return self.sim_time >= self.times[-1] - 1e-12

    def advance(self, wall_dt: float) -> None:
        """Let ``wall_dt`` seconds of wall time pass (nothing while paused)."""
        if self.paused or wall_dt <= 0:
            return
        t0, t1 = float(self.times[0]), float(self.times[-1])
        t = self.sim_time + wall_dt * self.speed
        if t > t1:
            t = t0 + (t - t0) % (t1 - t0) if self.loop and t1 > t0 else t1
        self.sim_time = t

    def step(self, n: int) -> None:
        """Pause and move ``n`` samples (back for n < 0), within the run."""
        self.paused = True
        self.sim_time = float(self.times[int(np.clip(self.index + n, 0, len(self.times) - 1))])

    def key(self, keycode: int) -> None:
        """Answer a key (module docstring); others are left to MuJoCo's viewer."""
        if keycode == KEY_SPACE:
            self.paused = not self.paused
        elif keycode == KEY_RIGHT:
            self.step(1)
        elif keycode == KEY_LEFT:
            self.step(-1)
        elif keycode == KEY_UP:
            self.speed = min(self.speed * 2.0, SPEED_RANGE[1])
        elif keycode == KEY_DOWN:
            self.speed = max(self.speed / 2.0, SPEED_RANGE[0])
        elif keycode == KEY_HOME:
            self.sim_time = float(self.times[0])


def samples_at(times: np.ndarray, wall_times: np.ndarray, *, speed: float = 1.0, loop: bool = False) -> np.ndarray:
    """The sample shown at each wall time since the start (ascending) of an uninterrupted replay."""
    play = Playback(times, speed=speed, loop=loop)
    shown, last = [], 0.0
    for w in np.asarray(wall_times, dtype=float):
        play.advance(w - last)
        last = w
        shown.append(play.index)
    return np.array(shown, dtype=int)


def drawn(series: dict, k: int) -> list[tuple[str, np.ndarray, tuple]]:
    """What is drawn with sample ``k``: ``(name, points (m, 3) [m], rgba)`` polylines, the desired path whole and
    the actual tip's trace up to the sample (both thinned to a few hundred segments, the sample's own point last)."""
    n = len(series["t"])
    path = series["r_des"][np.unique(np.linspace(0, n - 1, PATH_SEGMENTS + 1).astype(int))]
    return [("desired path", path, DESIRED_RGBA), ("actual tip", series["r_tip"][trace_indices(k, TRACE_SEGMENTS)],
                                                    TRACE_RGBA)]


def overlay_text(label: str, series: dict, play: Playback) -> tuple[str, str]:
    """The two columns written over the scene: names, and the values of the sample shown."""
    k = play.index
    state = "paused" if play.paused else f"x{play.speed:g}"
    left = "run\ntime\nspeed\n|e|\nkeys"
    right = (f"{label}\n{series['t'][k]:.4f} s ({k + 1}/{len(series['t'])})\n{state}\n{series['err'][k] * 1e6:.2f} um\n"
             "space pause, arrows step/speed, Home restart")
    return left, right


def check_display() -> None:
    """Raise :class:`ViewerError` in one line when no display can show a window."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerError("vgt7sim view opens MuJoCo's interactive viewer, which needs a display, and neither "
                          "DISPLAY nor WAYLAND_DISPLAY is set; headless, use vgt7sim render RUN_DIR (a video) or "
                          "vgt7sim export RUN_DIR --rerun FILE.rrd")
    backend = gl.current()
    if backend in gl.OFFSCREEN:
        raise ViewerError(f"MUJOCO_GL={backend} renders offscreen only; vgt7sim view needs a window (unset MUJOCO_GL or "
                          "set it to glfw)")


def _draw(viewer, mujoco, lines) -> None:
    scn = viewer.user_scn
    scn.ngeom = 0
    for _, points, rgba in lines:
        for a, b in itertools.pairwise(points):
            if scn.ngeom >= scn.maxgeom:
                return
            g = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                np.asarray(rgba, np.float32))
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, 3.0, a, b)
            scn.ngeom += 1


def view(run_dir: Path | str, *, speed: float = 1.0, loop: bool = False) -> None:
    """Replay a run directory in MuJoCo's viewer until its window is closed (module docstring).

    Raises:
        ViewerError: no display, or an offscreen-only GL back end.
        RunDirectoryError: not a run directory.
    """
    speed = check_speed(speed)
    rec = load_run(run_dir)
    check_display()
    import mujoco  # here, not at the top: the CLI chooses the window's GL back end first (MuJoCo reads it once)
    import mujoco.viewer

    model = load_model(rec.plant_params)
    data = mujoco.MjData(model)
    qadr = qpos_addresses(model)
    play = Playback(rec.series["t"], speed=speed, loop=loop)
    label = rec.summary.get("label", rec.dir.name)
    try:
        handle = mujoco.viewer.launch_passive(model, data, key_callback=play.key)
    except Exception as exc:  # noqa: BLE001 - GLFW's failures come as several kinds
        raise ViewerError(f"MuJoCo's viewer could not open a window: {exc}") from None
    with handle:
        last = time.perf_counter()
        while handle.is_running():
            now = time.perf_counter()
            play.advance(now - last)
            last = now
            k = play.index
            with handle.lock():
                data.qpos[qadr] = rec.series["qpos"][k]
                mujoco.mj_forward(model, data)
                _draw(handle, mujoco, drawn(rec.series, k))
            handle.set_texts((None, None, *overlay_text(label, rec.series, play)))
            handle.sync()
            time.sleep(1.0 / 60.0)
