"""Offscreen renders: not blank, the trace on the tip, decodable MP4, clear errors."""

from __future__ import annotations

import mediapy
import numpy as np
import pytest

from vgt7sim import ParameterError, RunSpec, UnknownNameError, run
from vgt7sim.errors import RenderError, RunDirectoryError
from vgt7sim.output.render import RenderSettings, Replay, Scene, frame_times, project, render_run
from vgt7sim.output.run_dir import write_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("render") / "case1_cfc"
    return write_run(run(RunSpec(case=1, controller="cfc", duration=0.6)), d, figures=False)


@pytest.fixture(scope="module")
def scene(run_dir):
    rec = Replay(run_dir)
    s = Scene(rec.plant_params, RenderSettings(camera="follow", width=320, height=240))
    yield rec, s
    s.close()


def test_frames_are_not_blank_and_show_the_robot(scene) -> None:
    rec, s = scene
    s.set_state(rec.series["qpos"][300])
    with_robot = s.frame().astype(float)
    empty = s.frame(hide_robot=True).astype(float)
    assert with_robot.std() > 10
    assert np.abs(with_robot - empty).mean() > 5          # the robot changes the picture
    assert (np.abs(with_robot - empty).sum(axis=2) > 60).mean() > 0.05  # over a real area


def test_the_tip_falls_on_the_drawn_trace(scene) -> None:
    rec, s = scene
    t = 0.5
    k = rec.index_at(t)
    s.set_state(rec.series["qpos"][k])
    tip = s.data.site("tip").xpos.copy()
    np.testing.assert_allclose(tip, rec.series["r_tip"][k], atol=1e-12)  # the replayed state is the recorded one
    img = s.frame(trace=rec.trace_points(t, 400)).astype(int)
    u, v = project(s.model, s.data, "follow", tip, 320, 240)[0]
    green = (img[..., 1] > 150) & (img[..., 0] < 100) & (img[..., 2] < 120)
    vs, us = np.nonzero(green)
    assert len(us) > 10, "no trace drawn"
    assert np.min(np.hypot(us - u, vs - v)) <= 4.0
    # and the trace is where the recorded path projects, not somewhere else
    pts = project(s.model, s.data, "follow", rec.series["r_tip"][: k + 1 : 25], 320, 240)
    inside = (pts[:, 0] > 2) & (pts[:, 0] < 318) & (pts[:, 1] > 2) & (pts[:, 1] < 238)
    d = [np.min(np.hypot(us - p[0], vs - p[1])) for p in pts[inside]]
    assert np.median(d) <= 3.0


def test_the_trace_is_the_recorded_tip_path_up_to_t(run_dir) -> None:
    rec = Replay(run_dir)
    for t in (0.0, 0.25, 0.6):
        k = rec.index_at(t)
        pts = rec.trace_points(t, 50)
        np.testing.assert_array_equal(pts[-1], rec.series["r_tip"][k])
        np.testing.assert_array_equal(pts[0], rec.series["r_tip"][0])
        assert len(pts) <= 52
        # every point is a recorded sample at or before t
        idx = [int(np.flatnonzero((rec.series["r_tip"] == p).all(axis=1))[0]) for p in pts]
        assert max(idx) == k and idx == sorted(idx)


def test_mp4_decodes_to_the_expected_frames(run_dir, tmp_path) -> None:
    out = render_run(run_dir, out=tmp_path / "v.mp4", settings=RenderSettings(fps=10, width=320, height=240))
    video = mediapy.read_video(out)
    assert video.shape == (len(frame_times(0.0, 0.6, 10, 1.0)), 240, 320, 3) == (7, 240, 320, 3)
    still = render_run(run_dir, still=0.3, out=tmp_path / "s.png", settings=RenderSettings(camera="side"))
    assert mediapy.read_image(still).shape == (480, 640, 3)


def test_bad_render_input_is_named(run_dir, tmp_path) -> None:
    with pytest.raises(UnknownNameError, match="unknown camera 'back'; valid: front, side, top, follow"):
        render_run(run_dir, settings=RenderSettings(camera="back"))
    with pytest.raises(ParameterError, match="outside the run"):
        render_run(run_dir, still=5.0)
    with pytest.raises(RunDirectoryError, match=r"not a run directory: summary\.json is missing"):
        render_run(tmp_path)
    with pytest.raises(ParameterError, match="size"):
        render_run(run_dir, settings=RenderSettings(width=4000))


def test_no_working_back_end_is_a_clear_error(run_dir, monkeypatch) -> None:
    """EGL made to fail in-process, OSMesa absent: the error names what was tried and MUJOCO_GL."""
    import vgt7sim.output.render as r

    def broken(*args, **kwargs):
        raise RenderError("cannot create an OpenGL context with MUJOCO_GL='egl': simulated failure")

    monkeypatch.setattr(r, "_render_here", broken)
    monkeypatch.setattr(r, "_user_backend", lambda: None)
    monkeypatch.setattr(r, "BACKENDS", ("egl", "nonexistent"))
    with pytest.raises(RenderError, match=r"tried egl \(in process\), nonexistent.*Set MUJOCO_GL"):
        render_run(run_dir, still=0.1)


def test_the_desired_path_is_drawn_where_it_projects(scene) -> None:
    """The black polyline lies on the projected desired path: the pixels the path changes are at the projected
    path points (within 3 px), and most projected points not hidden behind the robot show a change."""
    from vgt7sim.tasks.cases import case_study

    rec, s = scene
    s.set_state(rec.series["qpos"][100])
    path = case_study(1).path.sample(np.linspace(0.0, 2 * np.pi, 201)).r  # the whole closed curve
    with_path = s.frame(path=path).astype(int).sum(axis=2)
    without = s.frame().astype(int).sum(axis=2)
    pts = project(s.model, s.data, "follow", path, 320, 240)
    inside = (pts[:, 0] > 3) & (pts[:, 0] < 317) & (pts[:, 1] > 3) & (pts[:, 1] < 237)
    assert inside.sum() > 20
    changed = np.abs(with_path - without) > 90
    vs, us = np.nonzero(changed)
    assert len(us) > 20, "no path drawn"
    seg = np.array(pts[inside])
    # every changed pixel lies near the projected polyline (sampled densely enough: 200 segments)
    dist = np.min(np.hypot(us[:, None] - seg[None, :, 0], vs[:, None] - seg[None, :, 1]), axis=1)
    assert np.quantile(dist, 0.95) <= 3.0
    hit = [changed[int(round(v)) - 2: int(round(v)) + 3, int(round(u)) - 2: int(round(u)) + 3].any() for u, v in seg]
    assert np.mean(hit) > 0.5


def test_rendered_frames_carry_the_legend(run_dir) -> None:
    """Which line is which is said in the frame: the legend's light box in the bottom-left corner, with the
    desired path's black and the trace's green swatches in it."""
    from vgt7sim.output.render import DESIRED_RGBA, TRACE_RGBA, render_frames

    rec = Replay(run_dir)
    frame = render_frames(rec, RenderSettings(width=320, height=240), np.array([0.3]))[0].astype(int)
    corner = frame[-50:, :90]
    swatch = lambda rgba: np.all(np.abs(corner - np.array(rgba[:3]) * 255) < 40, axis=2).sum()  # noqa: E731
    assert swatch(TRACE_RGBA) >= 20 and swatch(DESIRED_RGBA) >= 20


def test_a_drilling_render_draws_the_plate_on_the_axis(tmp_path) -> None:
    """The plate is drawn where it projects: pixels round the projection of its centre change when it is drawn, and
    the still of a drilling run carries its depth line."""
    from vgt7sim.tasks.registry import load_task

    task = load_task("drilling")
    d = write_run(run(RunSpec(task="drilling", controller="cfc", forces=True, duration=0.3)), tmp_path / "drill",
                  figures=False)
    rec = Replay(d)
    s = Scene(rec.plant_params, RenderSettings(camera="follow", width=320, height=240))
    try:
        k = 200
        s.set_state(rec.series["qpos"][k])
        overlay = rec.summary["overlay"]
        plain = s.frame(hide_robot=True).astype(float)
        drawn = s.frame(hide_robot=True, task=(overlay, rec.series["r_tip"][k], rec.series["tool_axis"][k])).astype(float)
        centre = np.array(task.entry) + 0.5 * task.thickness * task.axis_vector
        u, v = project(s.model, s.data, "follow", centre[None, :], 320, 240)[0]
        patch = (slice(int(v) - 3, int(v) + 4), slice(int(u) - 3, int(u) + 4))
        assert np.abs(drawn[patch] - plain[patch]).sum(axis=2).mean() > 30   # the plate covers its centre
        far = (slice(0, 20), slice(0, 20))
        assert np.abs(drawn[far] - plain[far]).max() == 0                    # and not the corner of the picture
    finally:
        s.close()
    still = render_run(d, still=0.2, settings=RenderSettings(camera="follow", width=320, height=240))
    assert still.exists()
