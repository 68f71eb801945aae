"""The controller interface: shipped controllers and a user's class run the same way, and a class that does
not follow the interface is refused with an error that names what is wrong."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vgt7sim import DivergenceError, Params, UnknownNameError
from vgt7sim.control.base import Action
from vgt7sim.errors import ControllerError
from vgt7sim.output.run_dir import load_run
from vgt7sim.sim.loop import RunSpec, run

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "experiments" / "custom_controller.py"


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
    with pytest.raises(UnknownNameError, match=r"unknown controller 'pid'; valid: cfc, scm, dob, FILE.py:Class"):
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
    """Full body set, no forces: the observer sees only the plant's soft constraints and the zero-order hold, and
    dob tracks like CFC: within 1 um after the 0.2 s start-up (measured 0.15 um); during the start-up, where the
    plant at rest meets a path at 64 mm/s and the error is ~90 um, the two differ by 1.4 um (measured)."""
    spec = {"case": 1, "body_set": "full", "duration": 1.0}
    cfc, dob = run(RunSpec(controller="cfc", **spec)), run(RunSpec(controller="dob", **spec))
    diff = np.abs(cfc.series["err"] - dob.series["err"])
    assert diff[cfc.t >= 0.2].max() < 1e-6
    assert diff.max() < 1.5e-6
    assert np.abs(cfc.series["err"]).max() > 1e-5  # the start-up transient is there in both


def test_observer_estimates_a_constant_tip_force() -> None:
    """A constant known force on the tool (model = plant): the observer's tip-force estimate converges to it
    within 2 % in 50 ms."""
    from vgt7sim.tasks import forces as tf

    f_true = np.array([6.0, -8.0, 12.0])
    orig = tf.external_force
    try:
        import vgt7sim.sim.loop as loop_mod

        loop_mod.external_force = lambda forces, v, rng: f_true.copy()
        r = run(RunSpec(case=1, controller="dob", body_set="full", forces=True, duration=0.1))
    finally:
        loop_mod.external_force = orig
    est = r.series["f_tip_est"]
    k50 = int(round(0.05 / 1e-3))
    rel = np.linalg.norm(est[k50:-1] - f_true, axis=1) / np.linalg.norm(f_true)
    assert rel.max() < 0.02, rel.max()
    assert np.linalg.norm(est[0]) == 0.0  # it starts from nothing


def test_shipped_controllers_declare_what_they_record() -> None:
    r = run(RunSpec(case=1, controller="dob", duration=0.02))
    assert r.series["f_tip_est"].shape == (len(r.t), 3) and r.series["disturbance"].shape == (len(r.t), 7)
    assert Params.nominal() is not None
