"""The tracker: a tip in its frame is the rigid transform of the tip in {0}; its noise is the run's seeded draw at
the RMS asked; it samples at its rate and reports its latency late."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vgt7sim.errors import ParameterError
from vgt7sim.sim.tracker import Tracker, rotation_from_vector


def test_a_rotation_vector_is_the_rotation_it_names() -> None:
    r = rotation_from_vector(np.array([0.0, 0.0, math.pi / 2]))
    np.testing.assert_allclose(r @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-15)
    rv = np.array([0.3, -0.2, 0.5])
    r = rotation_from_vector(rv)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(r @ rv, rv, atol=1e-14)  # the axis stays
    assert math.acos((np.trace(r) - 1) / 2) == pytest.approx(np.linalg.norm(rv))


def test_the_tracker_reports_the_tip_in_its_frame() -> None:
    rng = np.random.default_rng(4)
    tr = Tracker.placed_at_random(rng, noise=0.0)
    tr.reset(np.random.default_rng(0))
    tips = rng.normal(0, 0.1, (20, 3)) + [0, 0, 0.6]
    for k, tip in enumerate(tips):
        m = tr.measure(k * 1e-3, tip)
        np.testing.assert_allclose(tr.rotation @ m + tr.position, tip, rtol=0, atol=1e-15)  # back in {0}
    # the pose is a few degrees and centimetres off, as asked
    angle = math.degrees(math.acos((np.trace(tr.rotation) - 1) / 2))
    assert 0.1 < angle < 12 and 0.001 < np.linalg.norm(tr.position) < 0.2


def test_its_noise_is_the_runs_seeded_draw() -> None:
    draws = []
    for seed in (1, 1, 2):
        tr = Tracker(noise=10e-6)
        tr.reset(np.random.default_rng(seed))
        draws.append(np.array([tr.measure(k * 1e-3, np.zeros(3)) for k in range(3000)]))
    np.testing.assert_array_equal(draws[0], draws[1])
    assert not np.array_equal(draws[0], draws[2])
    np.testing.assert_allclose(draws[0].std(axis=0), 10e-6, rtol=0.06)
    np.testing.assert_allclose(draws[0].mean(axis=0), 0.0, atol=1e-6)


def test_its_rate_and_latency() -> None:
    tr = Tracker(noise=0.0, rate_hz=100.0, latency_s=0.005)
    tr.reset(np.random.default_rng(0))
    reports = {}
    for k in range(60):  # called at 1 kHz with the tip at x = t
        t = k * 1e-3
        m = tr.measure(t, np.array([t, 0.0, 0.0]))
        if m is not None:
            reports[round(t, 6)] = m[0]
    # a sample every 10 ms, each reported 5 ms after it was taken
    assert sorted(reports) == pytest.approx([0.005, 0.015, 0.025, 0.035, 0.045, 0.055])
    for t, x in reports.items():
        assert x == pytest.approx(t - 0.005, abs=1e-12)


def test_bad_trackers_are_named() -> None:
    with pytest.raises(ParameterError, match="must be a rotation matrix"):
        Tracker(rotation=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ParameterError, match="tracker noise must be a finite number >= 0"):
        Tracker(noise=-1.0)
    with pytest.raises(ParameterError, match="tracker rate_hz must be a finite number > 0"):
        Tracker(rate_hz=0.0)
    with pytest.raises(ParameterError, match=r"reset\(rng\) must come before"):
        Tracker().measure(0.0, np.zeros(3))
