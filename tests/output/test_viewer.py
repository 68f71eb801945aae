"""The viewer's frame logic against the recorded series, without a display: the sample shown at each wall time at
speed 1 and 0.25, the keys, what is drawn and written; and the one-line error without a display."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import RunSpec, run
from vgt7sim.cli import main
from vgt7sim.errors import ParameterError, ViewerError
from vgt7sim.output.run_dir import load_run, write_run
from vgt7sim.output.viewer import (
    KEY_DOWN,
    KEY_HOME,
    KEY_LEFT,
    KEY_RIGHT,
    KEY_SPACE,
    KEY_UP,
    TRACE_SEGMENTS,
    Playback,
    check_display,
    drawn,
    overlay_text,
    samples_at,
)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = write_run(run(RunSpec(case=2, controller="cfc", duration=0.2)), tmp_path_factory.mktemp("view") / "run",
                  figures=False)
    return d, load_run(d).series


def _reference(t: np.ndarray, wall: np.ndarray, speed: float) -> np.ndarray:
    """The last recorded sample at or before t0 + speed * wall, found by brute force (the run's end held)."""
    shown = []
    for w in wall:
        target = min(t[0] + speed * w, t[-1])
        shown.append(max(k for k in range(len(t)) if t[k] <= target + 1e-9))
    return np.array(shown)


@pytest.mark.parametrize("speed", [1.0, 0.25])
def test_the_sample_shown_at_each_wall_time(recorded, speed) -> None:
    t = recorded[1]["t"]
    wall = np.cumsum(np.random.default_rng(0).uniform(0.0, 1.0 / 30.0, 400))  # uneven frame times
    shown = samples_at(t, wall, speed=speed)
    np.testing.assert_array_equal(shown, _reference(t, wall, speed))
    if speed == 0.25:  # a quarter of real time: after 0.4 s of wall time the 0.1 s sample
        assert t[samples_at(t, np.array([0.4]), speed=0.25)[0]] == pytest.approx(0.1, abs=1e-9)
    assert shown[-1] == len(t) - 1  # held at the end (no loop)


def test_looping_starts_again_and_keys_pause_step_and_change_speed(recorded) -> None:
    t = recorded[1]["t"]
    play = Playback(t, loop=True)
    play.advance(t[-1] - t[0] + 0.05)
    assert t[play.index] == pytest.approx(t[0] + 0.05, abs=1e-9)
    play = Playback(t)
    play.key(KEY_SPACE)
    play.advance(0.1)
    assert play.index == 0 and play.paused
    play.key(KEY_RIGHT)
    play.key(KEY_RIGHT)
    assert play.index == 2
    play.key(KEY_LEFT)
    assert play.index == 1
    play.key(KEY_UP)
    assert play.speed == 2.0
    play.key(KEY_DOWN)
    play.key(KEY_DOWN)
    assert play.speed == 0.5
    play.key(KEY_SPACE)
    play.advance(0.02)
    assert t[play.index] == pytest.approx(t[1] + 0.01, abs=1e-9)
    play.key(KEY_HOME)
    assert play.index == 0
    for _ in range(5):
        play.key(KEY_LEFT)
    assert play.index == 0  # never before the start
    with pytest.raises(ParameterError, match="speed must be a number in"):
        Playback(t, speed=0.0)


def test_what_is_drawn_and_written_is_the_recorded_sample(recorded) -> None:
    s = recorded[1]
    for k in (0, 57, len(s["t"]) - 1):
        (name_p, path, _), (name_t, trace, _) = drawn(s, k)
        assert name_p == "desired path" and name_t == "actual tip"
        np.testing.assert_array_equal(path[0], s["r_des"][0])
        np.testing.assert_array_equal(path[-1], s["r_des"][-1])
        np.testing.assert_array_equal(trace[-1], s["r_tip"][k])  # the trace ends at the sample shown
        np.testing.assert_array_equal(trace[0], s["r_tip"][0])
        assert len(trace) <= TRACE_SEGMENTS + 2
    play = Playback(s["t"])
    play.advance(0.1)
    left, right = overlay_text("case2_cfc", s, play)
    k = play.index
    assert f"{s['t'][k]:.4f} s" in right and f"{s['err'][k] * 1e6:.2f} um" in right and "x1" in right
    assert left.count("\n") == right.count("\n")


def test_without_a_display_the_viewer_is_one_line(recorded, monkeypatch, capsys) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ViewerError, match="needs a display"):
        check_display()
    assert main(["view", str(recorded[0])]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "neither DISPLAY nor WAYLAND_DISPLAY is set" in err[0]


def test_the_viewer_loop_drives_mujocos_viewer(recorded, monkeypatch) -> None:
    """The loop of ``view`` against a stand-in for MuJoCo's passive viewer (no display here): the recorded joints
    reach the viewer's data, the path and the trace reach its user scene as line geoms, and the text is the
    overlay's; it ends when the window closes."""
    import contextlib

    import mujoco
    import mujoco.viewer

    from vgt7sim.output import viewer as viewer_module

    class Handle:
        def __init__(self, model, data, key_callback):
            self.model, self.data, self.key = model, data, key_callback
            self.user_scn = mujoco.MjvScene(model, maxgeom=2000)
            self.frames, self.texts = 0, None

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def is_running(self):
            return self.frames < 5

        def lock(self):
            return contextlib.nullcontext()

        def set_texts(self, texts):
            self.texts = texts

        def sync(self):
            self.frames += 1
            if self.frames == 2:
                self.key(KEY_SPACE)  # paused from here on

    made = {}

    def launch_passive(model, data, key_callback=None):
        made["handle"] = Handle(model, data, key_callback)
        return made["handle"]

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch_passive)
    clock = iter(np.arange(100) / 60.0)  # a 60 Hz wall clock, one tick per call
    monkeypatch.setattr(viewer_module.time, "perf_counter", lambda: next(clock))
    monkeypatch.setattr(viewer_module.time, "sleep", lambda s: None)
    viewer_module.view(recorded[0], speed=0.25)
    h = made["handle"]
    assert h.frames == 5
    assert h.user_scn.ngeom > 100  # the path's and the trace's segments
    assert int(h.user_scn.geoms[0].type) == int(mujoco.mjtGeom.mjGEOM_LINE)
    s = recorded[1]
    _, _, left, right = h.texts
    assert "paused" in right and "time" in left
    k = int(right.split("(")[1].split("/")[0]) - 1  # the sample shown, as the text says
    assert k == int(np.searchsorted(s["t"], s["t"][0] + 2 * 0.25 / 60.0 + 1e-9, side="right")) - 1  # 2 frames, x0.25
    assert f"{s['err'][k] * 1e6:.2f} um" in right
    from vgt7sim.sim.mjcf import JOINT_NAMES

    qadr = [h.model.jnt_qposadr[h.model.joint(n).id] for n in JOINT_NAMES]
    np.testing.assert_array_equal(h.data.qpos[qadr], s["qpos"][k])  # the recorded joints of that sample
