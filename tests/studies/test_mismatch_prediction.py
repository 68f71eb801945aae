"""A mismatch study moves the error the way linear theory says, with MuJoCo's own inverse dynamics as the
reference: a perturbation that never reached the plant, or reached it with the wrong size, fails here.

Under CFC with Kp = kp I and a slow path, the joint error settles to
``e = Kp^-1 M_model^-1 (tau_plant - tau_model)``, the actuated forces the plant needs for the desired motion
(MuJoCo's ``mj_inverse``, reduced to the actuated coordinates) minus those the model supplies; the tip error
is ``J e``. The study's measured max |e| after the start-up is compared with the largest predicted one.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import Params
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.planning.paths import TimeWindow
from vgt7sim.planning.planner import plan
from vgt7sim.studies.factors import perturb
from vgt7sim.studies.runner import run_study
from vgt7sim.studies.spec import Study
from vgt7sim.tasks.cases import case_study
from vgt7sim.validation.crosscheck import crosscheck_plant, mujoco_actuated_force

DURATION = 2.0
LEVELS = (-20.0, 0.0, 20.0)


def predicted_max_error(level: float, factor_name: str) -> float:
    """Largest quasi-static tip error [mm] of CFC (Case 1 gains) along the first DURATION s, after 0.2 s."""
    nominal = Params.nominal()
    plant = crosscheck_plant(perturb(nominal, {factor_name: level}))
    model = DynamicsModel(nominal, "lumped")
    cs = case_study(1)
    traj = plan(TimeWindow(cs.path, DURATION), nominal)
    worst = 0.0
    for k in range(200, len(traj), 10):
        q, qd, qdd = traj.q[k], traj.qd[k], traj.qdd[k]
        t = model.terms(q, qd)
        tau_plant = mujoco_actuated_force(plant, q, qd, qdd)
        tau_model = t.mass_matrix @ qdd + t.bias
        e = np.linalg.solve(t.mass_matrix, tau_plant - tau_model) / cs.kp
        worst = max(worst, float(np.linalg.norm(t.tip_jacobian @ e)))
    return worst * 1e3


@pytest.mark.parametrize("factor_name", ["platform_mass", "end_effector_mass"])
def test_cfc_error_moves_with_the_perturbation_as_predicted(tmp_path, factor_name: str) -> None:
    study = Study(kind="sweep", case=1, controllers=("cfc",), factor=factor_name, levels=LEVELS, duration=DURATION)
    rows = {r[f"level_{factor_name}"]: r for r in run_study(study, tmp_path).rows}
    measured = {lv: rows[lv]["max_error_after_transient_mm"] for lv in LEVELS}
    predicted = {lv: predicted_max_error(lv, factor_name) for lv in LEVELS}
    for lv in LEVELS:
        # 5 um absolute: what the quasi-static theory leaves out, the lag of the zero-order hold at 1 kHz
        # (measured: 4.5 um at the nominal level, where the model's missing leg masses are all there is)
        assert measured[lv] == pytest.approx(predicted[lv], rel=0.05, abs=0.005), (lv, measured, predicted)
        if lv != 0.0:
            assert measured[lv] == pytest.approx(predicted[lv], rel=0.01), (lv, measured, predicted)
    # and the perturbation matters: +-20 % moves the error by far more than the tolerance
    assert min(measured[-20.0], measured[20.0]) > 2 * measured[0.0]
