"""Offscreen video renders and stills of recorded runs (headless: no display, no GPU needed).

A render replays the recorded plant state of a run directory (all 15 joints, so the whole
mechanism) at the video's frame times; it never simulates again. The desired tip path is drawn
as a line, the actual tip as a trace up to the frame's time, with an overlay of time and |e|.

GL back end: ``MUJOCO_GL`` chooses it. When it is not set, vgt7sim sets ``egl`` before MuJoCo
is imported (Mesa renders on the CPU), and falls back to ``osmesa`` in a subprocess if EGL
cannot make a context. ffmpeg comes from the ``imageio-ffmpeg`` wheel when none is on PATH.
"""

from __future__ import annotations

import io
import itertools
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mediapy
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from vgt7sim import gl
from vgt7sim.errors import ParameterError, RenderError, UnknownNameError
from vgt7sim.files import atomic_write_bytes, check_writable_file
from vgt7sim.output.replay import DESIRED_RGBA, TRACE_RGBA, path_indices, qpos_addresses, trace_indices
from vgt7sim.output.run_dir import load_run
from vgt7sim.params import Params
from vgt7sim.sim.mjcf import CAMERAS, load_model

BACKENDS = gl.OFFSCREEN
#: The ranges of the render settings that size the work, and the most frames one video may have (20 minutes at 30 fps;
#: about 30 ms a frame here, so some 20 minutes of rendering).
BOUNDS = {"fps": (0.1, 240.0), "speed": (0.001, 1000.0), "magnify": (0.001, 1.0e6)}
MAX_FRAMES = 36_000


def _frame_along(axis: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose third column is the unit vector ``axis``."""
    e1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return np.column_stack((e1, np.cross(axis, e1), axis))


def _loaded_backend() -> str | None:
    """The GL back end MuJoCo loaded in this process (it reads MUJOCO_GL once, at import)."""
    return gl.loaded_backend()


def _user_backend() -> str | None:
    return gl.USER_CHOICE


@dataclass(frozen=True)
class RenderSettings:
    """How to render.

    Attributes:
        camera: camera preset of ``scene.xml`` (front, side, top, follow).
        fps: frames per second of the video.
        width, height: frame size [px].
        speed: playback speed (2 = twice as fast as real time).
        path_segments: segments of the desired-path polyline.
        trace_segments: segments of the actual-tip trace (at most).
        magnify: draw the trace at r_des + magnify (r_tip - r_des); 1 = the true tip.
    """

    camera: str = "front"
    fps: float = 30.0
    width: int = 640
    height: int = 480
    speed: float = 1.0
    path_segments: int = 400
    trace_segments: int = 400
    magnify: float = 1.0

    def validate(self) -> None:
        if self.camera not in CAMERAS:
            raise UnknownNameError("camera", self.camera, CAMERAS)
        for name in ("fps", "speed", "magnify"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (np.isfinite(v) and v > 0):
                raise ParameterError(f"render {name} must be a finite number > 0, got {v!r}")
        for name, (lo, hi) in BOUNDS.items():
            v = getattr(self, name)
            if not lo <= v <= hi:
                raise ParameterError(f"render {name} must be in [{lo:g}, {hi:g}], got {v!r}")
        if not (16 <= self.width <= 1920 and 16 <= self.height <= 1080):
            raise ParameterError(f"render size must be within 16x16 and 1920x1080, got {self.width}x{self.height}")


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> (640, 480)."""
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise ParameterError(f"--size must look like 640x480, got {text!r}") from None
    return w, h


class Replay:
    """A run directory opened for replay."""

    def __init__(self, run_dir: Path | str) -> None:
        files = load_run(run_dir)
        self.dir = files.dir
        self.series = files.series
        self.plant_params = files.plant_params
        self.summary = files.summary
        self.t = self.series["t"]

    def index_at(self, t: float) -> int:
        """Sample index at time t [s] (the last sample at or before t)."""
        return int(np.clip(np.searchsorted(self.t, t + 1e-9, side="right") - 1, 0, len(self.t) - 1))

    def trace_points(self, t: float, segments: int, magnify: float = 1.0) -> np.ndarray:
        """Points of the actual-tip trace up to time t, shape (m, 3) [m]: recorded samples,
        thinned to at most ``segments`` segments, always ending at the sample at t."""
        idx = trace_indices(self.index_at(t), segments)
        r_des, r_tip = self.series["r_des"][idx], self.series["r_tip"][idx]
        return r_des + magnify * (r_tip - r_des)

    def path_points(self, segments: int) -> np.ndarray:
        """Points of the desired path, shape (m, 3) [m]."""
        return self.series["r_des"][path_indices(len(self.t), segments)]


def project(model, data, camera: str, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel coordinates (u right, v down) of world points seen by a camera, shape (n, 2).

    Uses MuJoCo's camera pose (``cam_xpos``, ``cam_xmat``, after ``mj_forward``) and ``fovy``.
    """
    cam = model.camera(camera).id
    pos = data.cam_xpos[cam]
    rot = data.cam_xmat[cam].reshape(3, 3)
    local = (np.atleast_2d(points) - pos) @ rot          # camera frame: x right, y up, looking along -z
    f = 0.5 * height / np.tan(np.radians(model.cam_fovy[cam]) / 2)
    u = 0.5 * width + f * local[:, 0] / -local[:, 2]
    v = 0.5 * height - f * local[:, 1] / -local[:, 2]
    return np.stack((u, v), axis=1)


class Scene:
    """A MuJoCo model, data and offscreen renderer for replaying a recorded run."""

    def __init__(self, params: Params, settings: RenderSettings) -> None:
        # Imported here, not at the top: with a broken GL back end the import itself fails, and
        # _render_here turns that into a RenderError (or the OSMesa fallback) before a Scene is made.
        import mujoco

        self.mj = mujoco
        settings.validate()
        self.settings = settings
        self.model = load_model(params)
        self.data = mujoco.MjData(self.model)
        self._qadr = qpos_addresses(self.model)
        try:
            self.renderer = mujoco.Renderer(self.model, settings.height, settings.width)
        except Exception as exc:
            raise RenderError(f"cannot create an OpenGL context with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: "
                              f"{exc}") from exc
        self.option = mujoco.MjvOption()

    def set_state(self, qpos15: np.ndarray) -> None:
        self.data.qpos[self._qadr] = qpos15
        self.mj.mj_forward(self.model, self.data)

    def _polyline(self, points: np.ndarray, rgba, width: float) -> None:
        scn = self.renderer.scene
        for a, b in itertools.pairwise(points):
            if scn.ngeom >= scn.maxgeom:
                break
            g = scn.geoms[scn.ngeom]
            self.mj.mjv_initGeom(g, self.mj.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                 np.asarray(rgba, np.float32))
            self.mj.mjv_connector(g, self.mj.mjtGeom.mjGEOM_LINE, width, a, b)
            scn.ngeom += 1

    def _solid(self, kind, size, pos: np.ndarray, mat: np.ndarray, rgba) -> None:
        scn = self.renderer.scene
        if scn.ngeom < scn.maxgeom:
            self.mj.mjv_initGeom(scn.geoms[scn.ngeom], kind, np.asarray(size, float), np.asarray(pos, float),
                                 np.asarray(mat, float).ravel(), np.asarray(rgba, np.float32))
            scn.ngeom += 1

    def _task(self, overlay: dict, tip: np.ndarray, u3: np.ndarray | None) -> None:
        """What a task asks to be drawn (its summary's ``overlay``: boxes, lines, and a tool along the tool axis)."""
        g = self.mj.mjtGeom
        for box in overlay.get("boxes", ()):
            self._solid(g.mjGEOM_BOX, box["half_sizes"], np.asarray(box["centre"], float), np.asarray(box["rotation"]),
                        box["rgba"])
        for line in overlay.get("lines", ()):
            self._polyline(np.asarray(line["points"], float), line["rgba"], float(line["width"]))
        tool = overlay.get("tool")
        if tool is not None and u3 is not None:
            u3 = np.asarray(u3, float) / np.linalg.norm(u3)
            self._solid(g.mjGEOM_CYLINDER, (tool["radius"], tool["length"] / 2, 0.0), tip - tool["length"] / 2 * u3,
                        _frame_along(u3), tool["rgba"])

    def frame(self, *, path: np.ndarray | None = None, trace: np.ndarray | None = None, hide_robot: bool = False,
              task: tuple[dict, np.ndarray, np.ndarray | None] | None = None) -> np.ndarray:
        """Render the current state with the paths drawn (and a task's overlay, ``(overlay, tip, tool axis)``: see
        :class:`~vgt7sim.tasks.base.Overlay`); (height, width, 3) uint8."""
        opt = self.option
        opt.geomgroup[2] = 0 if hide_robot else 1
        self.renderer.update_scene(self.data, camera=self.settings.camera, scene_option=opt)
        if task is not None:
            self._task(*task)
        if path is not None:
            self._polyline(path, DESIRED_RGBA, 2.0)
        if trace is not None and len(trace) > 1:
            self._polyline(trace, TRACE_RGBA, 3.0)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def overlay(image: np.ndarray, lines: list[str]) -> np.ndarray:
    """Write text lines in the top-left corner of a frame (white on a dark box)."""
    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img)
    font = _font(max(12, image.shape[0] // 28))
    y = 6
    for line in lines:
        box = draw.textbbox((8, y), line, font=font)
        draw.rectangle((box[0] - 4, box[1] - 2, box[2] + 4, box[3] + 2), fill=(20, 20, 20))
        draw.text((8, y), line, fill=(255, 255, 255), font=font)
        y = box[3] + 6
    return np.asarray(img)


def legend(image: np.ndarray, *, magnify: float = 1.0) -> np.ndarray:
    """Say in the bottom-left corner which drawn line is which: the desired path and the actual tip's trace."""
    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img)
    size = max(11, image.shape[0] // 34)
    font = _font(size)
    trace = "actual tip" + (f" (error x{magnify:g})" if magnify != 1.0 else "")
    entries = [("desired path", DESIRED_RGBA), (trace, TRACE_RGBA)]
    y = image.shape[0] - 8 - len(entries) * (size + 6)
    for text, rgba in entries:
        colour = tuple(int(round(255 * c)) for c in rgba[:3])
        box = draw.textbbox((34, y), text, font=font)
        draw.rectangle((4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(245, 245, 245))
        draw.line((8, (box[1] + box[3]) // 2, 28, (box[1] + box[3]) // 2), fill=colour, width=3)
        draw.text((34, y), text, fill=(20, 20, 20), font=font)
        y = box[3] + 6
    return np.asarray(img)


def frame_times(t0: float, t1: float, fps: float, speed: float) -> np.ndarray:
    """Simulated times of the video frames [s]."""
    n = int(np.floor((t1 - t0) / speed * fps + 1e-9)) + 1
    return t0 + np.arange(n) * speed / fps


def render_frames(rec: Replay, settings: RenderSettings, times: np.ndarray,
                  progress: Callable[[str], None] | None = None) -> list[np.ndarray]:
    """Frames of a recorded run at the given simulated times."""
    scene = Scene(rec.plant_params, settings)
    path = rec.path_points(settings.path_segments)
    frames = []
    last = time.perf_counter()
    label = rec.summary.get("label", rec.dir.name)
    drawing = rec.summary.get("overlay")  # what the run's task asks to be drawn
    axis = None if drawing is None else drawing.get("axis")
    try:
        for i, t in enumerate(times):
            k = rec.index_at(float(t))
            scene.set_state(rec.series["qpos"][k])
            drawn = None
            if drawing is not None:
                drawn = (drawing, rec.series["r_tip"][k], rec.series["tool_axis"][k] if "tool_axis" in rec.series
                         else None)
            img = scene.frame(path=path, trace=rec.trace_points(float(t), settings.trace_segments, settings.magnify),
                              task=drawn)
            err = rec.series["err"][k] * 1e3
            text = [f"{label}   t = {rec.t[k]:6.3f} s", f"|e| = {err:.4f} mm"]
            if axis is not None:
                direction = np.asarray(axis["direction"], float)
                rel = rec.series["r_tip"][k] - np.asarray(axis["origin"], float)
                depth = float(rel @ direction)
                lateral = float(np.linalg.norm(rel - depth * direction))
                text.append(f"depth {depth * 1e3:.3f} mm of {axis['planned_depth_m'] * 1e3:.2f}, "
                            f"lateral {lateral * 1e6:.1f} um")
            frames.append(legend(overlay(img, text), magnify=settings.magnify))
            if progress is not None and time.perf_counter() - last > 2.0:
                last = time.perf_counter()
                progress(f"    rendering frame {i + 1}/{len(times)}")
    finally:
        scene.close()
    return frames


def _ffmpeg() -> None:
    if shutil.which("ffmpeg") is None:
        try:  # optional: only needed when no ffmpeg is on PATH
            import imageio_ffmpeg
        except ImportError as exc:
            raise RenderError("no ffmpeg on PATH and the imageio-ffmpeg wheel is not installed") from exc
        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


def _render_here(run_dir: Path, out: Path | None, still: float | None, settings: RenderSettings,
                 progress: Callable[[str], None] | None) -> Path:
    try:
        import mujoco  # noqa: F401  (loads the GL back end named by MUJOCO_GL)
    except Exception as exc:
        raise RenderError(f"MuJoCo could not load the OpenGL back end MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: "
                          f"{type(exc).__name__}: {exc}") from exc
    rec = Replay(run_dir)

    if still is not None:
        if not (rec.t[0] <= still <= rec.t[-1]):
            raise ParameterError(f"--still {still} s is outside the run [{rec.t[0]:g}, {rec.t[-1]:g}] s")
        frame = render_frames(rec, settings, np.array([still]))[0]
        out = out or run_dir / f"still_{settings.camera}_{still:g}s.png"
        buf = io.BytesIO()
        Image.fromarray(frame).save(buf, format="PNG")
        return atomic_write_bytes(out, buf.getvalue())
    times = frame_times(float(rec.t[0]), float(rec.t[-1]), settings.fps, settings.speed)
    frames = render_frames(rec, settings, times, progress)  # (the frame count was checked by render_run)
    _ffmpeg()
    out = out or run_dir / f"video_{settings.camera}.mp4"
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    try:
        try:
            mediapy.write_video(tmp, frames, fps=settings.fps)
        except (RuntimeError, OSError, ValueError) as exc:  # ffmpeg missing, refusing its arguments, or failing
            raise RenderError(f"ffmpeg could not write {out}: {' '.join(str(exc).split())[:200]}") from None
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out


def render_run(run_dir: Path | str, *, out: Path | str | None = None, still: float | None = None,
               settings: RenderSettings | None = None, progress: Callable[[str], None] | None = None) -> Path:
    """Render a run directory to an MP4 (or, with ``still``, a PNG at that time).

    Returns the path written. Tries EGL, then OSMesa, unless ``MUJOCO_GL`` was set by the user.

    Raises:
        RenderError: no GL back end works (names the back ends tried and ``MUJOCO_GL``).
    """
    settings = settings or RenderSettings()
    settings.validate()
    run_dir = Path(run_dir)
    rec = load_run(run_dir)  # a missing, damaged or foreign run directory is named before any GL work
    if still is None:
        n = len(frame_times(float(rec.series["t"][0]), float(rec.series["t"][-1]), settings.fps, settings.speed))
        if n > MAX_FRAMES:
            raise ParameterError(f"a video of this run at {settings.fps:g} fps and speed {settings.speed:g} has {n} "
                                 f"frames; at most {MAX_FRAMES} are rendered (raise --speed or lower --fps)")
    out = None if out is None else check_writable_file(out, suffix=".png" if still is not None else ".mp4")
    current = gl.current()
    tried = []
    try:
        tried.append(f"{_loaded_backend() or current} (in process)")
        return _render_here(run_dir, out, still, settings, progress)
    except RenderError as first:
        if _user_backend() is not None:
            raise RenderError(f"{first}. The back end was chosen with MUJOCO_GL={current!r}; set MUJOCO_GL to one "
                              f"of {', '.join(BACKENDS)} to choose another.") from None
        errors = [str(first)]
    loaded = _loaded_backend()
    for backend in BACKENDS:
        if backend == loaded:  # this one just failed in-process
            continue
        tried.append(backend)
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        args = {"run_dir": str(run_dir), "out": None if out is None else str(out), "still": still,
                "settings": settings.__dict__}
        proc = subprocess.run([sys.executable, "-P", "-m", "vgt7sim.output.render", json.dumps(args)], env=env,
                              capture_output=True, text=True)
        if proc.returncode == 0:
            return Path(proc.stdout.strip().splitlines()[-1])
        errors.append(f"{backend}: {proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else proc.returncode}")
    raise RenderError(f"no OpenGL back end could render (tried {', '.join(tried)}): {'; '.join(errors)}. "
                      f"Set MUJOCO_GL (egl, osmesa or glfw) to choose the back end; egl needs Mesa's libEGL, "
                      f"osmesa needs libosmesa6.")


if __name__ == "__main__":  # subprocess entry for the back-end fallback
    a = json.loads(sys.argv[1])
    path = _render_here(Path(a["run_dir"]), None if a["out"] is None else Path(a["out"]), a["still"],
                        RenderSettings(**a["settings"]), None)
    print(path)
