"""The controller interface: shipped controllers and a user's class run the same way, and a class that does
not follow the interface is refused with an error that names what is wrong."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vgt7sim import DivergenceError, Params, RunSpec, UnknownNameError, run
from vgt7sim.control.base import Action
from vgt7sim.errors import ControllerError
from vgt7sim.output.run_dir import load_run

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "controllers" / "pd_gravity.py"


class _NoStep:
    name = "nostep"

    def __init__(self, model, period, setup) -> None:
        pass

    def reset(self) -> None:
        pass


class _SixForces(_NoStep):
    name = "six"

    def step(self, obs):
        return Action(force=np.zeros(6))


class _NaN(_NoStep):
    name = "nan"

    def step(self, obs):
        return Action(force=np.full(7, np.nan))


class _Undeclared(_NoStep):
    name = "undeclared"

    def step(self, obs):
        return Action(force=np.zeros(7), diagnostics={"secret": 1.0})


def test_bad_controllers_are_named() -> None:
    with pytest.raises(UnknownNameError,
                       match=r"unknown controller 'pid'; valid: cfc, scm, dob, scm-smooth, dob-hw, dob-kf, FILE.py:Class"):
        RunSpec(controller="pid").validate()
    with pytest.raises(ControllerError, match=r"lacks the method.* step"):
        RunSpec(controller=_NoStep).validate()
    with pytest.raises(ControllerError, match=r"returned force of shape \(6,\) at t = 0\.000000 s; expected .*\(7,\)"):
        run(RunSpec(controller=_SixForces, duration=0.01))
    with pytest.raises(DivergenceError, match=r"diverged at t = 0\.000000 s: controller produced non-finite forces"):
        run(RunSpec(controller=_NaN, duration=0.01))
    with pytest.raises(ControllerError, match=r"diagnostic 'secret' .* which it does not declare"):
        run(RunSpec(controller=_Undeclared, duration=0.01))


def test_bad_references_are_named(tmp_path) -> None:
    with pytest.raises(ControllerError, match=r"controller file 'nowhere.py' does not exist"):
        RunSpec(controller="nowhere.py:X").validate()
    with pytest.raises(ControllerError, match=r"has no class 'Nope'; classes there: .*PDGravity"):
        RunSpec(controller=f"{EXAMPLE}:Nope").validate()
    with pytest.raises(ControllerError, match="cannot be imported"):
        RunSpec(controller="no_such_package_xyz.mod:Cls").validate()
    broken = tmp_path / "broken.py"
    broken.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(ControllerError, match="failed to import: RuntimeError: boom"):
        RunSpec(controller=f"{broken}:X").validate()


def test_the_example_controller_runs_through_the_cli(tmp_path) -> None:
    """A user's file, named on the command line, runs on the plant; its diagnostic is recorded."""
    out = tmp_path / "res"
    proc = subprocess.run([sys.executable, "-m", "vgt7sim", "run", "--case", "1", "--controller",
                           f"{EXAMPLE}:PDGravity", "--duration", "0.3", "--out", str(out), "--no-figures"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    files = load_run(out / "case1_pdgravity")
    assert files.summary["controller"] == "pdgravity"
    g = files.series["gravity_norm"][:-1]
    assert np.all(g > 10.0)  # it holds the platforms up: tens of newtons on the legs
    # PD without feed-forward tracks, but worse than CFC: a number that could be wrong either way
    assert 0.01 < files.summary["max_error_after_transient_mm"] < 20.0


def test_dob_equals_cfc_when_the_model_is_the_plant() -> None:
    """Full body set, no forces: the observer sees only the plant's soft constraints and the zero-order hold,
    and dob (with the case gains) tracks like CFC: within 1 um after the 0.2 s start-up (measured 0.34 um).
    During the start-up, where the plant at rest meets a path at 64 mm/s and the error is up to 160 um, the
    two differ by 1.4 um (measured)."""
    spec = {"case": 1, "body_set": "full", "duration": 1.0}
    cfc = run(RunSpec(controller="cfc", **spec))
    dob = run(RunSpec(controller="dob", controller_options={"natural_frequency_hz": None}, **spec))  # CFC's gains
    diff = np.abs(cfc.series["err"] - dob.series["err"])
    assert diff[cfc.t >= 0.2].max() < 1e-6
    assert diff.max() < 1.5e-6
    assert np.abs(cfc.series["err"]).max() > 1e-5  # the start-up transient is there in both


def test_observer_estimates_a_constant_tip_force() -> None:
    """A constant known force on the tool (model = plant): the observer's tip-force estimate converges to it
    within 2 % in 50 ms (asked), checked at 20 ms (measured: 0.07 %; a filter ten times slower: 8 %)."""
    from vgt7sim import Task, ToolForce, case_study

    f_true = np.array([6.0, -8.0, 12.0])

    class Constant(Task):
        name, case = "constant", 1
        path = case_study(1).path

        def force_model(self):
            return lambda t, tip, rng: ToolForce(f_true.copy())

    r = run(RunSpec(task=Constant(), controller="dob", body_set="full", forces=True, duration=0.1))
    est = r.series["f_tip_est"]
    k20 = int(round(0.02 / 1e-3))
    rel = np.linalg.norm(est[k20:-1] - f_true, axis=1) / np.linalg.norm(f_true)
    assert rel.max() < 0.02, rel.max()
    assert np.linalg.norm(est[0]) == 0.0  # it starts from nothing


def test_shipped_controllers_declare_what_they_record() -> None:
    r = run(RunSpec(case=1, controller="dob", duration=0.02))
    assert r.series["f_tip_est"].shape == (len(r.t), 3) and r.series["disturbance"].shape == (len(r.t), 7)
    assert Params.nominal() is not None


def test_dob_holds_case2_with_forces_to_micrometres() -> None:
    """End to end, the first 0.5 s of Case 2 with the cutting and disturbance forces: CFC is off by a large
    fraction of a millimetre, the observer by micrometres."""
    cfc = run(RunSpec(case=2, controller="cfc", forces=True, duration=0.5))
    dob = run(RunSpec(case=2, controller="dob", forces=True, duration=0.5))
    after = cfc.t >= 0.2
    assert cfc.series["err"][after].min() > 300e-6
    assert dob.series["err"][after].max() < 15e-6
    # the estimate follows the true tool force (the random part, redrawn each period, it cannot follow)
    est, true = dob.series["f_tip_est"][after][:-1], dob.series["f_ext"][after][:-1]
    assert np.abs((est - true).mean(axis=0)).max() < 3.0  # [N], against a 20 N cutting force


def test_smooth_scm_bounds_the_force_spikes() -> None:
    """Blending the GA's gains over periods cuts SCM's force spikes at a similar error (first 0.25 s, forces)."""
    spec = {"case": 2, "forces": True, "duration": 0.25}
    paper = run(RunSpec(controller="scm", **spec))
    smooth = run(RunSpec(controller="scm", controller_options={"blend": 0.3}, **spec))
    f_paper, f_smooth = (np.abs(r.series["force"][:, :6]).max() for r in (paper, smooth))
    assert paper.series["scm_active"].any() and smooth.series["scm_active"].any()
    assert f_smooth < 0.7 * f_paper
    rms = [float(np.sqrt(np.mean(r.series["err"] ** 2))) for r in (paper, smooth)]
    assert rms[1] < 1.3 * rms[0]


def test_a_user_controller_in_a_mismatch_study(tmp_path) -> None:
    from vgt7sim.studies.runner import run_study
    from vgt7sim.studies.spec import Study

    ref = f"{EXAMPLE}:PDGravity"
    study = Study(kind="sweep", case=1, controllers=("cfc", ref), factor="platform_mass", levels=(0.0,), duration=0.1)
    res = run_study(study, tmp_path / "study")
    assert [r["status"] for r in res.rows] == ["ok", "ok"]
    assert res.rows[1]["controller"] == ref and res.rows[1]["trial"].startswith("00000_")
    with pytest.raises(ControllerError, match="does not exist"):
        Study(kind="sweep", case=1, controllers=("nowhere.py:X",), factor="platform_mass", levels=(0.0,)).validate()


def test_bad_controller_options_are_named() -> None:
    from vgt7sim import ParameterError

    with pytest.raises(ParameterError, match=r"controller scm: option blend must be in \(0, 1\], got 1.5"):
        run(RunSpec(controller="scm", controller_options={"blend": 1.5}, duration=0.01))
    with pytest.raises(ParameterError, match=r"controller scm: option force_weight must be >= 0, got -1\.0"):
        run(RunSpec(controller="scm", controller_options={"force_weight": -1.0}, duration=0.01))
    with pytest.raises(ParameterError, match=r"controller dob: option bandwidth_hz must be > 0, got 0\.0"):
        run(RunSpec(controller="dob", controller_options={"bandwidth_hz": 0.0}, duration=0.01))
    with pytest.raises(ParameterError, match="controller dob: option natural_frequency_hz must be finite, got nan"):
        run(RunSpec(controller="dob", controller_options={"natural_frequency_hz": float("nan")}, duration=0.01))
    assert RunSpec(case=2, controller="scm-smooth", forces=True).label == "case2_scm-smooth_forces"


@pytest.mark.parametrize("name", ["cfc", "scm", "scm-smooth", "dob"])
def test_a_shipped_class_runs_as_its_name_does_bit_for_bit(name: str) -> None:
    """One contract: ``RunSpec(controller=<the class>)`` is ``RunSpec(controller="<its name>")``, array for array (Case
    2 with forces, where the GA acts)."""
    from vgt7sim.control.registry import SHIPPED

    cls = SHIPPED[name]
    by_name = run(RunSpec(case=2, controller=name, forces=True, duration=0.12, seed=4))
    by_class = run(RunSpec(case=2, controller=cls, forces=True, duration=0.12, seed=4))
    assert by_class.spec.label == by_name.spec.label == f"case2_{name}_forces"
    assert by_name.series.keys() == by_class.series.keys()
    for key, value in by_name.series.items():
        assert value.tobytes() == by_class.series[key].tobytes(), key
    if name.startswith("scm"):
        assert by_name.series["scm_active"].any()


def test_options_are_declared_typed_and_checked_before_anything_runs() -> None:
    from vgt7sim import ParameterError

    with pytest.raises(ParameterError, match=r"controller scm has no option 'horizn'; valid: threshold \(float or None "
                                             r"\[m\]\), ga \(GASettings\), horizon \(int \[control periods\]\)"):
        RunSpec(controller="scm", controller_options={"horizn": 8}).validate()
    with pytest.raises(ParameterError, match=r"controller cfc has no option 'bandwidth_hz'; valid: none"):
        RunSpec(controller="cfc", controller_options={"bandwidth_hz": 50.0}).validate()
    with pytest.raises(ParameterError, match=r"option latency must be int \[control periods\], got 1.0 \(float\)"):
        RunSpec(controller="scm", controller_options={"latency": 1.0}).validate()
    with pytest.raises(ParameterError, match=r"option warm_start must be bool, got 'no' \(str\)"):
        RunSpec(controller="scm", controller_options={"warm_start": "no"}).validate()
    opts = RunSpec(controller="dob", controller_options={"bandwidth_hz": 50}).validate().options
    assert opts == {"bandwidth_hz": 50.0, "natural_frequency_hz": 90.0}  # an int where a float is asked: taken
    assert RunSpec(controller="scm-smooth").validate().options["blend"] == 0.1  # its own default


def test_a_user_class_with_the_wrong_constructor_or_step_is_one_named_error() -> None:
    class TwoArgs(_NoStep):
        def __init__(self, model, period) -> None:
            pass

        def step(self, obs):
            return Action(force=np.zeros(7))

    class NoObs(_NoStep):
        def step(self):
            return Action(force=np.zeros(7))

    class Raises(_NoStep):
        name = "raises"

        def __init__(self, model, period, setup) -> None:
            raise KeyError("kp")

        def step(self, obs):
            return Action(force=np.zeros(7))

    class Fails(_NoStep):
        name = "fails"

        def step(self, obs):
            if obs.t > 0.005:
                raise ZeroDivisionError("division by zero")
            return Action(force=np.zeros(7))

    class Writes(_NoStep):
        name = "writes"

        def step(self, obs):
            obs.q_des[0] += 1.0
            return Action(force=np.zeros(7))

    with pytest.raises(ControllerError, match=r"its constructor \(model, period\) does not fit: expected "
                                              r"__init__\(self, model, period, setup\)"):
        RunSpec(controller=TwoArgs).validate()
    with pytest.raises(ControllerError, match=r"its step\(self\) does not fit: expected step\(self, observation\)"):
        RunSpec(controller=NoObs).validate()
    with pytest.raises(ControllerError, match=r"controller raises raised KeyError in its constructor: 'kp'"):
        run(RunSpec(controller=Raises, duration=0.01))
    with pytest.raises(ControllerError, match=r"controller fails raised ZeroDivisionError at t = 0\.006000 s"):
        run(RunSpec(controller=Fails, duration=0.01))
    from vgt7sim import plan_run

    spec = RunSpec(controller=Writes, duration=0.01)
    plan = plan_run(spec)
    before = plan.q.copy()
    with pytest.raises(ControllerError, match=r"controller writes raised ValueError at t = 0\.000000 s: assignment "
                                              r"destination is read-only"):
        run(spec, plan=plan)
    np.testing.assert_array_equal(plan.q, before)  # the plan others share is untouched


def test_every_shipped_controller_declares_the_linear_model_protocol() -> None:
    """``vgt7sim analyze`` reads ``linear_variants()`` (:class:`~vgt7sim.control.base.LinearModel`): each shipped
    controller has it, each variant gives seven LinearJoint, and a class without it is not one."""
    from vgt7sim import RunSpec
    from vgt7sim.control.base import LinearModel
    from vgt7sim.control.registry import CONTROLLERS
    from vgt7sim.lti import LinearJoint
    from vgt7sim.sim.spec import controller_model, make_controller

    for name in CONTROLLERS:
        spec = RunSpec(case=2, controller=name, hardware="industrial", forces=True)
        ctl = make_controller(spec, controller_model(spec), np.random.default_rng(0))
        assert isinstance(ctl, LinearModel), name
        for fn in ctl.linear_variants().values():
            assert all(isinstance(fn(j), LinearJoint) for j in range(7)), name
    assert not isinstance(object(), LinearModel)
