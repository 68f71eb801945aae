"""A task of a user's own, defined in this file alone: a point held still under a constant push on the tool, with one
metric. It runs through ``RunSpec`` and through the CLI as ``--task FILE.py:Class``, and the physics it shows is
checked against the linear theory of CFC: a constant tip force f deflects the tip by ``J M^-1 J^T f / kp``."""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np

import vgt7sim
from vgt7sim import Column, FunctionPath, RunSpec, Task, ToolForce, run

POINT = np.array([0.01, -0.01, 0.60])
PUSH = np.array([4.0, -3.0, -10.0])  # [N]
SETTLED = 0.25  # [s]: CFC's slowest mode at Case 1's gains has settled by then


class HeldPush:
    """The force model: the constant push, and its magnitude as a declared series."""

    series: Mapping = {"push_N": vgt7sim.Diagnostic(unit="N")}

    def __call__(self, t, tip, rng) -> ToolForce:
        return ToolForce(PUSH.copy(), {"push_N": float(np.linalg.norm(PUSH))})


class ConstantPush(Task):
    """Hold the tip at ``POINT`` for 0.4 s while the tool is pushed with ``PUSH``; the metric is the mean
    deflection of the tip along the push once it has settled."""

    name = "push"
    case = 1
    columns = (Column("deflection_um", "deflection along the push [um]", 3),)

    @property
    def path(self):
        still = np.zeros((1, 3))
        return FunctionPath(r=lambda t: np.broadcast_to(POINT, (len(t), 3)).copy(),
                            rd=lambda t: np.repeat(still, len(t), axis=0),
                            rdd=lambda t: np.repeat(still, len(t), axis=0), t_span=(0.0, 0.4))

    def force_model(self) -> HeldPush:
        return HeldPush()

    def metrics(self, series) -> dict:
        late = series["t"] >= SETTLED
        along = (series["r_tip"][late] - series["r_des"][late]) @ (PUSH / np.linalg.norm(PUSH))
        return {"deflection_um": float(np.mean(along) * 1e6)}


def _predicted_deflection() -> np.ndarray:
    """The tip's static deflection under CFC with the model equal to the plant (full body set): at rest,
    ``M Kp e = -J^T f`` for e = q_d - q, so the tip moves by ``J (q - q_d) = J M^-1 J^T f / kp`` [m]."""
    p = vgt7sim.Params.nominal()
    q = vgt7sim.ik_solve(POINT, p).q
    terms = vgt7sim.DynamicsModel(p, "full").terms(q, np.zeros(7))
    jac, m = terms.tip_jacobian, terms.mass_matrix
    return jac @ np.linalg.solve(m, jac.T @ PUSH) / vgt7sim.case_study(1).kp


def test_a_user_task_runs_and_its_force_and_metric_are_the_runs() -> None:
    r = run(RunSpec(task=ConstantPush(), controller="cfc", forces=True, body_set="full"))
    assert r.spec.label == "push_cfc"
    np.testing.assert_array_equal(r.series["f_ext"][:-1], np.broadcast_to(PUSH, (len(r.t) - 1, 3)))
    np.testing.assert_allclose(r.series["push_N"][:-1], np.linalg.norm(PUSH))
    summary = vgt7sim.summarize(r)
    predicted = _predicted_deflection() @ (PUSH / np.linalg.norm(PUSH))
    measured = summary["task_metrics"]["deflection_um"] * 1e-6
    assert measured > 20e-6  # tens of micrometres: a push the controller does not cancel
    assert abs(measured - predicted) < 0.02 * predicted, (measured, predicted)
    off = run(RunSpec(task=ConstantPush(), controller="cfc", forces=False, body_set="full"))
    assert off.spec.label == "push_cfc_no_forces"
    assert abs(vgt7sim.summarize(off)["task_metrics"]["deflection_um"]) < 0.02 * predicted * 1e6
    assert np.all(off.series["push_N"] == 0.0)  # declared, recorded, at its default without the forces


def test_a_user_task_runs_from_the_command_line(tmp_path, capsys) -> None:
    from vgt7sim.cli import main

    out = tmp_path / "res"
    assert main(["run", "--task", f"{__file__}:ConstantPush", "--controller", "dob", "--no-figures",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| task run | hardware | deflection along the push [um] |" in printed
    summary = json.loads((out / "push_dob" / "summary.json").read_text())
    assert summary["task_name"] == "push" and summary["task"] == f"{__file__}:ConstantPush"
    again = vgt7sim.summarize(run(RunSpec(task=ConstantPush(), controller="dob", forces=True)))
    assert summary["task_metrics"] == again["task_metrics"]  # the file's class and this one: the same run
    # the observer takes the constant push out: far less deflection than CFC's tens of micrometres
    assert abs(summary["task_metrics"]["deflection_um"]) < 2.0


def test_one_run_with_workers_draws_its_figures_in_this_process(tmp_path) -> None:
    """One run is run here whatever the workers, and so are the job's figures: a task of a local class, which cannot
    reach a worker process, still gets them (before: the final figures went to a pool and failed to pickle it)."""
    from vgt7sim.studies.case_runs import run_all

    class LocalPush(ConstantPush):
        name = "local_push"

    spec = RunSpec(task=LocalPush(), controller="cfc", forces=True, body_set="full")
    (summary,) = run_all([spec], tmp_path, figures=True, workers=2)
    assert summary["label"] == "local_push_cfc" and (tmp_path / "local_push_cfc" / "error.png").exists()
