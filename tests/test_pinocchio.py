"""Pinocchio as a second engine (``vgt7sim crosscheck --engine pinocchio``): its closed-loop forward dynamics against
MuJoCo's rigid-loop solve and against eq 15, its RNEA with the loop forces against eq 15, at the levels measured on
200 states (docs/validation.md) with a margin of 10x to 100x."""

from __future__ import annotations

import json

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from vgt7sim import Params  # noqa: E402
from vgt7sim.cli import main  # noqa: E402
from vgt7sim.errors import ParameterError  # noqa: E402
from vgt7sim.model.dynamics import DynamicsModel  # noqa: E402
from vgt7sim.validation.crosscheck import crosscheck_plant, random_states  # noqa: E402
from vgt7sim.validation.pinocchio_check import PinocchioModel, _state, pinocchio_crosscheck  # noqa: E402


@pytest.fixture(scope="module")
def report():
    return pinocchio_crosscheck(states=12, seed=3)


def test_forward_agrees_with_mujoco_rigid_loops_and_eq15(report):
    e = report.errors
    assert e["forward_vs_mujoco_rigid"].max() < 1e-9  # seen 3.8e-11 over 200 states: MuJoCo's J-dot by differences
    assert e["lcaba_vs_constraint"].max() < 1e-8  # seen 1.4e-10
    assert e["forward_vs_model"].max() < 1e-10  # seen 3.4e-12
    assert e["loop_gap_m"].max() < 1e-13  # Pinocchio's anchors from the connects' sites close the loops


def test_inverse_agrees_with_eq15_full_and_not_lumped(report):
    e = report.errors
    assert e["inverse_full"].max() < 1e-12  # seen 1.2e-14: round-off
    assert e["inverse_fit_residual"].max() < 1e-12  # the actuators and the loops carry all of the tree's forces
    # the lumped body set leaves out the legs' own motion: a real difference of 0.3-1.7 %, which Pinocchio sees
    assert 1e-3 < np.median(e["inverse_lumped"]) < 3e-2


def test_soft_loops_are_not_rigid_at_acceleration_level(report):
    """MuJoCo's soft loops hold no J-dot q-dot at an instant: the reason the forward check solves them rigid."""
    assert np.median(report.errors["mujoco_soft_vs_rigid"]) > 1e-3


def test_the_check_sees_a_wrong_model():
    """A platform 1 % heavier in Pinocchio's engine than in eq 15: the inverse check moves by far more than its
    level, and so does the forward one."""
    params = Params.nominal()
    heavy = params.replace(platform1=params.platform1.scaled(1.01))
    plant = crosscheck_plant(params)
    pm = PinocchioModel.from_mjcf(heavy, plant.settings)
    model = DynamicsModel(params, "full")
    q, qd, qdd = next(random_states(np.random.default_rng(0), params, 1))
    qpos, qvel, qacc = _state(plant, q, qd, qdd)
    u_pin, residual = pm.inverse(qpos, qvel, qacc)
    u = model.inverse(q, qd, qdd)
    assert residual < 1e-12
    assert np.linalg.norm(u - u_pin) / np.linalg.norm(u_pin) > 1e-4
    a = pm.forward(qpos, qvel, u)
    assert np.linalg.norm(a[plant._act_v] - qdd) / np.linalg.norm(qdd) > 1e-4


def test_bad_states_are_named():
    with pytest.raises(ParameterError, match="states must be an integer"):
        pinocchio_crosscheck(states=0)
    with pytest.raises(ParameterError, match="seed"):
        pinocchio_crosscheck(states=1, seed=-1)


def test_cli_engine_pinocchio_writes_its_summary(tmp_path, capsys):
    out = tmp_path / "pin.json"
    assert main(["crosscheck", "--engine", "pinocchio", "--states", "2", "--json", str(out)]) == 0
    assert "second engine: Pinocchio" in capsys.readouterr().out
    summary = json.loads(out.read_text())
    assert summary["engine"] == "pinocchio" and summary["states"] == 2
    assert summary["inverse_full"]["max"] < 1e-12
