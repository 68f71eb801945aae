"""The believed against the true drive inertia in the stability analysis: the plant's gain ``M_plant^-1 M_model``
in the sub-stepped joint is a controller that much stronger, the coupled gain is built from the model with the true
drive, and the verdicts hold in runs on both sides of the boundary."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import DynamicsModel, Params, RunSpec, load_hardware, run
from vgt7sim.analysis.stability import analyze, plant_against_model
from vgt7sim.control.base import HardwareInfo
from vgt7sim.errors import DivergenceError
from vgt7sim.hardware import Drive, LagInfo
from vgt7sim.lti import LinearJoint, linear_map, loop_systems
from vgt7sim.model.dynamics import DriveModel
from vgt7sim.sim.spec import controller_model

T = 1e-3
DRIVE = Drive(reflected_inertia=[2.05] * 6 + [3.25e-3], viscous=[5.0] * 6 + [0.0], coulomb=[10.0] * 6 + [0.05])


@pytest.mark.parametrize("gain", [0.3, 1.0, 1.7])
def test_the_plants_gain_is_a_controller_that_much_stronger(gain) -> None:
    kp, kv = 900.0, 55.0
    ctl = linear_map(lambda x, y: (x, np.array([-kp * y[0] - kv * y[1]])), 0, 2)
    strong = LinearJoint(ctl.A, ctl.B, ctl.C * gain, ctl.D * gain)
    info = HardwareInfo(parts=(LagInfo(lag_time_constant=(5e-4,) * 7),))
    a1, ol1 = loop_systems(ctl, info, 0, T, substeps=10, gain=gain)
    a2, _ = loop_systems(strong, info, 0, T, substeps=10)
    # the same loop up to the lag state's scale (it holds the force before the gain): the same eigenvalues
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(a1)), np.sort_complex(np.linalg.eigvals(a2)),
                               rtol=1e-10, atol=1e-12)
    # the open loop sees the gain at the plant: its input-to-state map is the gain times the plain one's
    _, plain = loop_systems(ctl, info, 0, T, substeps=10)
    np.testing.assert_allclose(ol1.B[:2], gain * plain.B[:2], rtol=1e-12, atol=1e-18)


def test_the_coupled_gain_is_the_model_with_the_true_drive() -> None:
    hw = load_hardware("industrial")
    told = hw.with_part(None, Drive(reflected_inertia=DRIVE.reflected_inertia * 0.6, viscous=DRIVE.viscous,
                                    coulomb=DRIVE.coulomb))
    spec = RunSpec(case=2, controller="dob-hw", hardware=hw.with_part(None, DRIVE), controller_hardware=told)
    model = controller_model(spec)
    gain, friction, compensation = plant_against_model(spec, model)
    q = Params.nominal().q_home
    true = DynamicsModel(Params.nominal(), drive=DriveModel(inertia=DRIVE.reflected_inertia, viscous=DRIVE.viscous,
                                                            coulomb=DRIVE.coulomb))
    m_true = true.mass_matrix(q)
    np.testing.assert_allclose(gain, np.linalg.solve(m_true, model.mass_matrix(q)), rtol=1e-12, atol=1e-14)
    assert (np.diag(gain)[:6] < 1.0).all() and (np.diag(gain)[:6] > 0.6).all()  # the model believes less
    c_true = np.diag(np.array([Params.nominal().friction] * 6 + [0.0]) + DRIVE.viscous)
    np.testing.assert_allclose(friction, np.linalg.solve(m_true, c_true), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(compensation, np.linalg.solve(model.mass_matrix(q), c_true), rtol=1e-12, atol=1e-12)
    same = RunSpec(case=2, controller="dob-hw", hardware=hw.with_part(None, DRIVE))
    assert plant_against_model(same, controller_model(same))[0] is None


@pytest.mark.parametrize(("ratio", "stable"), [(0.0, False), (1.0, True), (4.0, False)])
def test_the_verdict_holds_in_the_run(ratio, stable) -> None:
    """dob-hw on ideal hardware with a 2.05 kg drive (its dry friction left out: the analysis is linear): told none
    (it diverges), the truth, or four times it."""
    told = load_hardware("ideal") if ratio == 0 else load_hardware("ideal").with_part(
        None, Drive(reflected_inertia=DRIVE.reflected_inertia * ratio, viscous=DRIVE.viscous))
    drive = Drive(reflected_inertia=DRIVE.reflected_inertia, viscous=DRIVE.viscous)
    spec = RunSpec(case=2, controller="dob-hw", forces=True, hardware=load_hardware("ideal").with_part(None, drive),
                   controller_hardware=told, duration=1.5)
    assert analyze(spec).stable is stable
    if stable:
        run(spec)
    else:
        with pytest.raises(DivergenceError):
            run(spec)
