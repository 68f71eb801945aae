"""The run-directory format: what is written is what is read back, and a damaged or foreign directory is refused
with an error that names the file."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from vgt7sim import Params, RunSpec, run
from vgt7sim.errors import RunDirectoryError
from vgt7sim.output import run_dir as rd


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    r = run(RunSpec(case=1, duration=0.02))
    return r, rd.write_run(r, tmp_path_factory.mktemp("runs") / "short", figures=False)


def _copy(src, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(src, dst)
    return dst


def test_round_trip(recorded) -> None:
    r, d = recorded
    files = rd.load_run(d)
    assert files.summary["format_version"] == rd.FORMAT_VERSION
    assert files.summary["max_error_mm"] == rd.summarize(r)["max_error_mm"]
    assert set(files.series) == set(rd.SERIES_KEYS) | {"force_required"}  # what the plan asks: written as recorded
    for k in (*rd.SERIES_KEYS, "force_required"):
        np.testing.assert_array_equal(files.series[k], r.series[k])
    assert files.plant_params == Params.nominal()
    assert sorted(p.name for p in d.iterdir()) == sorted(
        [rd.SUMMARY_FILE, rd.TIMING_FILE, rd.TIMING_SERIES_FILE, rd.SERIES_FILE, rd.CSV_FILE, rd.PARAMS_FILE])


def test_the_csv_holds_the_series_exactly(recorded) -> None:
    """timeseries.csv: a header, then one row per control step whose fields read back to the recorded floats (each
    written as its shortest round-trip text, the way Python prints it)."""
    import csv

    r, d = recorded
    rows = list(csv.reader((d / rd.CSV_FILE).read_text().splitlines()))
    header, body = rows[0], rows[1:]
    assert len(body) == len(r.series["t"]) and {len(row) for row in body} == {len(header)}
    col = {name: i for i, name in enumerate(header)}
    values = np.array(body, dtype=float)
    np.testing.assert_array_equal(values[:, col["t_s"]], r.series["t"])
    np.testing.assert_array_equal(values[:, col["err_mm"]], r.series["err"] * 1e3)
    np.testing.assert_array_equal(values[:, col["r_tip_z_m"]], r.series["r_tip"][:, 2])
    np.testing.assert_array_equal(values[:, col["F_psi3"]], r.series["force"][:, 6])
    np.testing.assert_array_equal(values[:, col["v2_rate"]], r.series["qd"][:, 4])
    np.testing.assert_array_equal(values[:, col["scm_active"]], r.series["scm_active"].astype(float))
    assert body[1][col["t_s"]] == repr(float(r.series["t"][1]))


def test_another_format_version_is_refused(recorded, tmp_path) -> None:
    d = _copy(recorded[1], tmp_path)
    s = json.loads((d / rd.SUMMARY_FILE).read_text())
    s["format_version"] = rd.FORMAT_VERSION + 1
    (d / rd.SUMMARY_FILE).write_text(json.dumps(s))
    with pytest.raises(RunDirectoryError, match=rf"summary.json: run-directory format version {rd.FORMAT_VERSION + 1}, "
                                                rf"this vgt7sim reads version {rd.FORMAT_VERSION}"):
        rd.load_run(d)
    del s["format_version"]
    (d / rd.SUMMARY_FILE).write_text(json.dumps(s))
    with pytest.raises(RunDirectoryError, match="format_version must be an integer, got None"):
        rd.load_run(d)


@pytest.mark.parametrize(("file", "damage", "message"), [
    (rd.SERIES_FILE, lambda p: p.write_bytes(p.read_bytes()[:200]), r"timeseries.npz is damaged: not a readable .npz"),
    (rd.SERIES_FILE, lambda p: np.savez(p, t=np.zeros(3)), r"timeseries.npz is not a vgt7sim time series: missing r_des"),
    (rd.SERIES_FILE, lambda p: p.unlink(), r"is not a run directory: timeseries.npz is missing"),
    (rd.SUMMARY_FILE, lambda p: p.write_text('{"label": '), r"summary.json is damaged: not readable JSON"),
    (rd.SUMMARY_FILE, lambda p: p.write_text("[1, 2]"), r"summary.json is damaged: expected a JSON object, got list"),
    (rd.PARAMS_FILE, lambda p: p.write_text('{"plant": {}}'), r"params.json is damaged"),
])
def test_a_damaged_file_is_named(recorded, tmp_path, file, damage, message) -> None:
    d = _copy(recorded[1], tmp_path)
    damage(d / file)
    with pytest.raises(RunDirectoryError, match=message):
        rd.load_run(d)


def test_a_series_of_unequal_lengths_is_damaged(recorded, tmp_path) -> None:
    d = _copy(recorded[1], tmp_path)
    series = rd.load_series(d)
    series["err"] = series["err"][:-1]
    with open(d / rd.SERIES_FILE, "wb") as fh:
        np.savez(fh, **series)
    with pytest.raises(RunDirectoryError, match=r"timeseries.npz is damaged: err do not have the \d+ samples of t"):
        rd.load_run(d)


def test_not_a_directory(tmp_path) -> None:
    with pytest.raises(RunDirectoryError, match="no such directory"):
        rd.load_run(tmp_path / "nothing")


def test_summary_figures_follow_their_definitions(recorded) -> None:
    """RMS is the root of the mean square (not the mean of |e|), the maxima are maxima, and the time of the
    largest error is where it occurs: the definitions written here against what summary.json reports."""
    r, _ = recorded
    s = rd.summarize(r)
    err, t, force = r.series["err"], r.series["t"], r.series["force"]
    assert s["rms_error_mm"] == pytest.approx(1e3 * float(np.sqrt(np.sum(err * err) / len(err))), rel=1e-12)
    assert s["rms_error_mm"] > 1e3 * float(np.mean(np.abs(err))) * (1 + 1e-6)  # a varying error: RMS > mean
    assert s["max_error_mm"] == pytest.approx(1e3 * max(err), rel=1e-12)
    assert s["time_of_max_error_s"] == t[list(err).index(max(err))]
    assert s["max_leg_force_N"] == pytest.approx(max(abs(x) for x in force[:, :6].ravel()), rel=1e-12)
    assert s["rms_leg_force_N"] == pytest.approx(float(np.sqrt(np.sum(force[:, :6] ** 2) / force[:, :6].size)), rel=1e-12)


def test_the_figures_pixels_do_not_depend_on_the_png_compression(recorded, tmp_path, monkeypatch) -> None:
    """The run's figures are PNGs of the same pixels at the shipped zlib level as at PIL's default (the level only
    trades encoding time for size), and each decodes to an image of the figure's size."""
    from PIL import Image

    from vgt7sim.output import figures

    r, _ = recorded
    (tmp_path / "shipped").mkdir()
    (tmp_path / "default").mkdir()
    shipped = figures.run_figures(r.series, tmp_path / "shipped", title="run")
    monkeypatch.setattr(figures, "PNG_COMPRESSION", 6)
    default = figures.run_figures(r.series, tmp_path / "default", title="run")
    assert len(shipped) == len(default) >= 3
    for a, b in zip(shipped, default, strict=True):
        with Image.open(a) as ia, Image.open(b) as ib:
            assert ia.size == ib.size and ia.size[0] > 500
            assert np.array_equal(np.asarray(ia), np.asarray(ib))
        assert a.read_bytes() != b.read_bytes()  # the encoding did change
