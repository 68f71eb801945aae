"""The rerun export read back with rerun's dataframe API: every series, every sample, on the run's timeline, equal
to ``timeseries.npz``; and the 3D scene's bodies where MuJoCo puts them."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rerun")
pytest.importorskip("datafusion")

from vgt7sim import Params, RunSpec, run
from vgt7sim.cli import main
from vgt7sim.output.rerun_export import body_poses, export_rerun, read_series
from vgt7sim.output.run_dir import load_run, write_run
from vgt7sim.sim.mjcf import load_model
from vgt7sim.sim.plant import Plant


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    base = tmp_path_factory.mktemp("rerun")
    d = write_run(run(RunSpec(case=2, controller="dob", forces=True, duration=0.15)), base / "run", figures=False)
    return d, export_rerun(d, base / "run.rrd")


def test_every_series_every_sample_reads_back_equal(exported) -> None:
    d, rrd = exported
    series = load_run(d).series
    t, back = read_series(rrd)
    np.testing.assert_array_equal(t, series["t"])
    assert set(back) == set(series) - {"t"}
    for key, values in series.items():
        if key == "t":
            continue
        a = np.asarray(values, dtype=float).reshape(len(t), -1)
        np.testing.assert_array_equal(back[key].reshape(len(t), -1), a, err_msg=key)
    for key in ("err", "force", "f_ext", "f_tip_est", "scm_active", "qpos"):  # the series, by name
        assert key in back


def test_the_scene_poses_are_the_plants(exported) -> None:
    series = load_run(exported[0]).series
    model = load_model(Params.nominal())
    pos, quat = body_poses(model, series["qpos"][[0, -1]])
    plant = Plant()
    plant.reset(series["q"][-1])
    tip_body = model.body("end_effector").id
    np.testing.assert_allclose(pos[1, tip_body], plant.data.xpos[tip_body], atol=2e-6)  # the loops' give only
    assert np.allclose(np.linalg.norm(quat, axis=-1), 1.0)


def test_export_errors_are_one_line(exported, tmp_path, capsys) -> None:
    assert main(["export", str(exported[0]), "--rerun", str(tmp_path / "x.txt")]) == 2
    assert "expected a .rrd file name" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "none"), "--rerun", str(tmp_path / "x.rrd")]) == 2
    assert "is not a run directory" in capsys.readouterr().err
