"""What a controller spends beyond what the plan requires: the plan's required force is the model's inverse
dynamics with the task's expected force (the cutting force: -J^T f), and a disturbance observer, which cancels eq
16's white draw a period late, spends at least that draw through J^T, where CFC on a path without forces spends next
to nothing."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import RunSpec, run
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.params import Params
from vgt7sim.sim.metrics import TRANSIENT, summarize
from vgt7sim.sim.run import plan_run


@pytest.fixture(scope="module")
def dob_forces():
    spec = RunSpec(case=2, controller="dob", forces=True, duration=1.0)
    return run(spec), plan_run(spec)


def test_the_required_force_is_the_plans_inverse_dynamics_less_the_cutting_force_through_j_transposed(dob_forces):
    r, plan = dob_forces
    model = DynamicsModel(Params.nominal())
    k = np.array([300, 600, 900])
    f_cut = r.resolved.task.force_model().expected(plan.t[k], plan.rd[k])  # 20 N against the planned velocity
    np.testing.assert_allclose(np.linalg.norm(f_cut, axis=1), 20.0, rtol=1e-12)
    want = model.inverse(plan.q[k], plan.qd[k], plan.qdd[k]) - np.einsum("nia,na->ni", model.tip_force_map(plan.q[k]),
                                                                         f_cut)
    np.testing.assert_allclose(r.series["force_required"][k], want, rtol=1e-10, atol=1e-9)


def test_a_disturbance_observer_spends_at_least_the_white_draw_cfc_on_the_path_spends_little(dob_forces) -> None:
    r, plan = dob_forces
    s = r.series
    model = DynamicsModel(Params.nominal())
    after = s["t"] >= TRANSIENT
    n = len(s["t"])
    f_cut = r.resolved.task.force_model().expected(plan.t[:n], plan.rd[:n])[after]
    draw = s["f_ext"][after] - f_cut  # eq 16's uniform draw, redrawn each period
    through = np.einsum("nia,na->ni", model.tip_force_map(s["q"][after]), draw)
    white = float(np.sqrt(np.mean(through[:, :6] ** 2)))
    spent = summarize(r)["rms_leg_force_spent_N"]
    assert white * 0.99 < spent < 4.0 * white  # cancelled a period late: the last draw's force, and the error it left
    cfc = summarize(run(RunSpec(case=1, controller="cfc", duration=1.0)))
    assert cfc["rms_leg_force_spent_N"] < 0.05 * cfc["rms_leg_force_after_transient_N"]
