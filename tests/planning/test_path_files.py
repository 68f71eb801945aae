"""Tip paths from users' files (CSV, TOML) and the waypoint time scalings, against differences and each other."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import ParameterError, Params, UnknownNameError
from vgt7sim.errors import PathFileError
from vgt7sim.model.kinematics import forward_kinematics
from vgt7sim.planning.path_files import SampledPath, load_path
from vgt7sim.planning.paths import Waypoints
from vgt7sim.planning.planner import plan
from vgt7sim.planning.tool_axis import axis_from_tilt

POINTS = ((-0.04, -0.04, 0.58), (0.04, 0.00, 0.63), (-0.02, 0.05, 0.60))


def _toml(tmp_path, scaling: str = "quintic", points=POINTS, durations=(1.0, 1.0), extra: str = ""):
    f = tmp_path / f"path_{scaling}.toml"
    f.write_text(f'[path]\nscaling = "{scaling}"\nwaypoints = {[list(p) for p in points]}\n'
                 f"durations = {list(durations)}\n{extra}")
    return f


@pytest.mark.parametrize("scaling", ["cubic", "quintic", "linear"])
def test_time_scalings_have_the_derivatives_they_claim(scaling: str) -> None:
    """Velocity and acceleration of each scaling against central differences of its own position."""
    pts = POINTS[:2] if scaling == "linear" else POINTS
    w = Waypoints(points=pts, durations=(1.0,) * (len(pts) - 1), t0=0.5, scaling=scaling)
    t = np.linspace(0.51, w.t_span[1] - 0.01, 97)
    t = t[np.abs((t - 0.5) % 1.0) > 1e-3]   # off the corners
    h = 1e-5
    s, sp, sm = w.sample(t), w.sample(t + h), w.sample(t - h)
    np.testing.assert_allclose(s.rd, (sp.r - sm.r) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(s.rdd, (sp.rd - sm.rd) / (2 * h), atol=1e-6)
    ends = w.sample(np.array([0.5, w.t_span[1]]))
    np.testing.assert_allclose(ends.r, [pts[0], pts[-1]], atol=1e-15)
    if scaling == "quintic":  # rest to rest in velocity and acceleration at every waypoint
        corners = w.sample(np.array([0.5, 1.5, 2.5]))
        assert np.abs(corners.rd).max() < 1e-12 and np.abs(corners.rdd).max() < 1e-12


def test_cubic_is_still_the_papers_case_2_scaling() -> None:
    w, c = Waypoints(points=POINTS, durations=(2.0, 2.0)), Waypoints(points=POINTS, durations=(2.0, 2.0), scaling="cubic")
    t = np.linspace(0.0, 4.0, 41)
    tau = (t % 2.0) / 2.0
    np.testing.assert_array_equal(w.sample(t).r, c.sample(t).r)
    np.testing.assert_allclose(w.sample(t[:20]).r[:, 0], POINTS[0][0] + (3 * tau[:20]**2 - 2 * tau[:20]**3) * 0.08, atol=1e-15)


def test_a_linear_corner_where_the_velocity_jumps_is_refused_naming_its_time() -> None:
    with pytest.raises(ParameterError, match=r"velocity jumps at t = 1\.5 s \(waypoint 1\)"):
        Waypoints(points=POINTS, durations=(1.0, 1.0), t0=0.5, scaling="linear")
    Waypoints(points=((0, 0, 0.6), (0.01, 0, 0.6), (0.03, 0, 0.6)), durations=(1.0, 2.0), scaling="linear")  # no jump
    with pytest.raises(UnknownNameError, match="quintic"):
        Waypoints(points=POINTS, durations=(1.0, 1.0), scaling="septic")


def test_a_csv_path_and_the_equivalent_toml_path_plan_to_the_same_joint_trajectory(tmp_path) -> None:
    params = Params.nominal()
    toml = load_path(_toml(tmp_path, durations=(0.4, 0.4)))
    t = np.arange(0, 801) / 1000.0
    s = toml.sample(t)
    csv_file = tmp_path / "path.csv"
    lines = [f"{ti:.17g},{x:.17g},{y:.17g},{z:.17g}" for ti, (x, y, z) in zip(t, s.r, strict=True)]
    csv_file.write_text("t,x,y,z\n" + "\n".join(lines))
    from_csv = load_path(csv_file)
    assert from_csv.t_span == toml.t_span
    a, b = plan(toml, params), plan(from_csv, params)
    assert len(a) == len(b) == 801
    np.testing.assert_allclose(b.r, a.r, atol=1e-12)
    np.testing.assert_allclose(b.q, a.q, atol=1e-12)
    np.testing.assert_allclose(b.qd, a.qd, atol=1e-6)
    np.testing.assert_allclose(b.qdd[5:-5], a.qdd[5:-5], atol=2e-4)  # the spline's ends are not-a-knot, not at rest


def test_a_csv_path_with_an_axis_and_the_equivalent_toml_path_plan_alike(tmp_path) -> None:
    """The axis columns of a CSV hold the tool axis as ``axis`` does in a TOML path: same joint trajectory, and the
    axis held in it to 1e-9 rad."""
    params = Params.nominal()
    axis = axis_from_tilt(np.radians(12.0), np.radians(-30.0))
    toml = load_path(_toml(tmp_path, durations=(0.4, 0.4), extra=f"axis = {axis.tolist()}\n"))
    t = np.arange(0, 801) / 1000.0
    s = toml.sample(t)
    csv_file = tmp_path / "axis.csv"
    lines = [",".join(f"{v:.17g}" for v in (ti, *r, *axis)) for ti, r in zip(t, s.r, strict=True)]
    csv_file.write_text("t,x,y,z,ax,ay,az\n" + "\n".join(lines))
    a, b = plan(toml, params), plan(load_path(csv_file), params)
    np.testing.assert_allclose(b.q, a.q, atol=1e-12)
    np.testing.assert_allclose(b.qd, a.qd, atol=1e-6)
    u3 = forward_kinematics(b.q, params).rotation[:, :, 2]
    assert np.arctan2(np.linalg.norm(np.cross(u3, axis), axis=1), u3 @ axis).max() <= 1e-9
    np.testing.assert_allclose(b.axis, np.broadcast_to(axis, b.axis.shape), atol=1e-12)


def test_an_axis_that_turns_along_the_path_is_planned_with_its_rates() -> None:
    """The axis tilting from 4 to 16 deg while the tip moves: the plan holds it at every sample, and its q-dot and
    q-ddot are the derivatives of its q (the axis's own rates enter the KKT sensitivities)."""
    params = Params.nominal()
    t = np.linspace(0.0, 0.6, 61)
    tau = t / 0.6
    r = np.stack((0.01 * tau, -0.005 * tau, 0.60 + 0.004 * tau**2), axis=1)
    axis = axis_from_tilt(np.radians(4.0 + 12.0 * tau**2 * (3 - 2 * tau)), np.radians(30.0 + 40.0 * tau))
    jt = plan(SampledPath(t=t, r=r, axis=axis), params)
    u3 = forward_kinematics(jt.q, params).rotation[:, :, 2]
    assert np.arctan2(np.linalg.norm(np.cross(u3, jt.axis), axis=1), np.einsum("ij,ij->i", u3, jt.axis)).max() <= 1e-9
    dt = 1.0 / jt.rate_hz
    assert np.abs(jt.qd[1:-1]).max() > 1e-3  # the legs do move
    np.testing.assert_allclose((jt.q[2:] - jt.q[:-2]) / (2 * dt), jt.qd[1:-1], atol=2e-6)  # h^2 q''' / 6 of the spline
    np.testing.assert_allclose((jt.qd[2:] - jt.qd[:-2]) / (2 * dt), jt.qdd[1:-1], atol=2e-4)


def test_a_sampled_path_whose_velocity_jumps_is_refused_naming_the_time(tmp_path) -> None:
    t = np.arange(0, 101) / 1000.0
    r = np.zeros((101, 3)) + (0.0, 0.0, 0.6)
    r[:, 0] = np.where(t < 0.05, 0.0, 0.01 * (t - 0.05))         # 0 -> 10 mm/s at t = 50 ms
    with pytest.raises(PathFileError, match=r"velocity jumps at t = 0\.05 s"):
        SampledPath(t=t, r=r)
    SampledPath(t=t, r=r, max_acceleration=20.0)                  # 10 m/s^2 jump: allowed above the limit
    f = tmp_path / "jump.csv"
    f.write_text("x,y,z,t\n" + "\n".join(f"{x},{y},{z},{ti}" for ti, (x, y, z) in zip(t, r, strict=True)))
    with pytest.raises(PathFileError, match=r"jump\.csv: the path's velocity jumps at t = 0\.05 s"):
        load_path(f)


@pytest.mark.parametrize(("text", "suffix", "message"), [
    ("t,x,y\n0,0,0\n", ".csv", "expected exactly t, x, y, z"),
    ("t,x,y,z\n0,0,0,0.6\n0.001,0,0,0.6\n0.001,0,0,0.6\n0.003,0,0,0.6\n", ".csv", "t = 0.001 s is followed by 0.001 s"),
    ("t,x,y,z\n0,0,0,0.6\n1,0,zero,0.6\n", ".csv", "line 3 holds a value that is not a number"),
    ("t,x,y,z\n0,0,0,0.6\n1,0,0\n", ".csv", "line 3 has 3 values, the header 4"),
    ("t,x,y,z\n0,0,0,0.6\n1,0,0,0.6\n", ".csv", "N >= 4"),
    ("", ".csv", "it is empty"),
    ("[path\n", ".toml", "not valid TOML"),
    ('[path]\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [1]\ncolour = "red"\n', ".toml",
     "[path] has no key 'colour'; valid: axis, durations, scaling, t0, timing, waypoints"),
    ('[path]\nscaling = "cubicc"\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [1]\n', ".toml",
     "[path] scaling = 'cubicc' is not one of cubic, quintic, linear"),
    ("[path]\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\n", ".toml", "needs 'durations'"),
    ('[path]\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [1]\ntiming = "fastest"\n', ".toml",
     "[path] timing = 'fastest' is not one of fixed, fit"),
    ("[path]\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [-1]\n", ".toml", "durations must be 1 positive"),
    ("[study]\n", ".toml", "expected one [path] table"),
    ('[path]\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [1]\naxis = [0, 1, 1]\n', ".toml",
     "must be a unit vector"),
    ('[path]\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [1]\naxis = [0, 1]\n', ".toml",
     "[path] axis must be a list of 3 finite numbers, got [0, 1]"),
    ("t,x,y,z,ax,ay,az\n" + "".join(f"{k},0,0,0.6,0,0,{-1 if k == 2 else 1}\n" for k in range(5)), ".csv",
     "the axis of sample 2 (t = 2 s)"),
    ("t,x,y,z,ax\n0,0,0,0.6,0\n", ".csv", "optionally with ax, ay, az"),
    ("t,x,y,z\n", ".txt", "expected a .csv (t, x, y, z) or a .toml"),
])
def test_malformed_path_files_get_an_error_naming_the_file_and_the_fault(tmp_path, text, suffix, message) -> None:
    f = tmp_path / f"bad{suffix}"
    f.write_text(text)
    with pytest.raises(PathFileError) as exc:
        load_path(f)
    assert message in str(exc.value) and str(f) in str(exc.value)
    with pytest.raises(PathFileError, match=r"missing\.csv does not exist"):
        load_path(tmp_path / "missing.csv")


def test_a_run_follows_the_path_of_a_file_through_the_cli(tmp_path, capsys) -> None:
    """`vgt7sim run --path FILE`: the run directory is named after the file and tracks the file's path."""
    import json

    from vgt7sim.cli import main
    from vgt7sim.output.run_dir import load_series

    f = _toml(tmp_path, points=((0.0, 0.0, 0.6), (0.01, 0.005, 0.61)), durations=(0.3,), scaling="quintic")
    out = tmp_path / "res"
    assert main(["run", "--case", "2", "--controller", "cfc", "--no-forces", "--path", str(f), "--no-figures",
                 "--out", str(out)]) == 0
    run_dir = out / f"case2_cfc_{f.stem}"
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["path"] == str(f) and summary["duration_s"] == pytest.approx(0.3)
    series = load_series(run_dir)
    np.testing.assert_allclose(series["r_des"], load_path(f).sample(series["t"]).r, atol=1e-15)
    assert summary["max_error_after_transient_mm"] < 0.05  # CFC follows it
    table = capsys.readouterr().out
    assert "| case2_cfc_path_quintic |" in table
    cells = table.split("| case2_cfc_path_quintic |")[1].split("|")
    assert cells[0].strip() == "ideal" and cells[2].strip() == "-"  # the hardware; no paper figure for a user's path


def test_a_mismatch_sweep_follows_a_path_file(tmp_path) -> None:
    """`vgt7sim mismatch --path FILE` (and `path` in a study file, relative to it); a bad one fails before any trial."""
    import json

    from vgt7sim.cli import main

    f = _toml(tmp_path, points=((0.0, 0.0, 0.6), (0.01, 0.005, 0.61)), durations=(0.1,), scaling="quintic")
    out = tmp_path / "sweep"
    assert main(["mismatch", "--factor", "platform_mass", "--levels", "0,20", "--controllers", "cfc", "--path", str(f),
                 "--out", str(out)]) == 0
    rows = json.loads((out / "results.json").read_text())
    rows = rows["rows"]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert f"on the path of {f}" in (out / "summary.md").read_text()
    study = tmp_path / "study.toml"
    study.write_text('[study]\nkind = "sweep"\ncontrollers = ["cfc"]\npath = "nowhere.csv"\n'
                     '[sweep]\nfactor = "friction"\nlevels = [0]\n')
    assert main(["mismatch", str(study), "--out", str(tmp_path / "s2")]) == 2
    assert not (tmp_path / "s2" / "trials").exists()


def test_runs_on_a_users_path_get_figures_of_their_own(tmp_path) -> None:
    """A case's run and a path file's run in one directory: each desired path is drawn with its own runs."""
    from vgt7sim import RunSpec
    from vgt7sim.studies.case_runs import run_all

    f = _toml(tmp_path, points=((0.0, 0.0, 0.6), (0.01, 0.005, 0.61)), durations=(0.1,), scaling="quintic")
    out = tmp_path / "res"
    run_all([RunSpec(case=2, duration=0.1), RunSpec(case=2, duration=0.1, path=str(f))], out)
    names = {p.name for p in out.glob("fig_*.png")}
    assert {"fig_case2_path.png", f"fig_case2_{f.stem}_path.png", f"fig_case2_{f.stem}_error.png"} <= names
