"""dob-hw, the observer that knows its hardware: it holds where dob diverges, it designs from its Setup (never from
MuJoCo), it respects the force limits without wind-up, and its design keeps the margins it says."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import ActuatorChain, ComputationDelay, ForceLag, ForceLimit, Hardware, RunSpec, run, summarize
from vgt7sim.errors import DivergenceError
from vgt7sim.lti import loop_systems, margins

SHORT = 0.6  # [s] of Case 2 with its forces: past the start, where the cutting force flips


@pytest.mark.parametrize(("hardware", "bound_um"), [("ideal", 15.0), ("delay", 40.0), ("industrial", 50.0),
                                                    ("budget", 70.0)])
def test_it_holds_case_2_with_forces_where_dob_diverges(hardware, bound_um) -> None:
    s = summarize(run(RunSpec(case=2, controller="dob-hw", forces=True, hardware=hardware, duration=SHORT)))
    assert s["max_error_mm"] * 1e3 < bound_um  # measured over the whole path, seeds 0-4: 12.6 / 33 / 38 / 53 um
    if hardware != "ideal":
        with pytest.raises(DivergenceError):
            run(RunSpec(case=2, controller="dob", forces=True, hardware=hardware, duration=SHORT))


def test_it_respects_the_limits_without_winding_up() -> None:
    # legs limited to 90 N: Case 2 with forces asks for more at times; the observer clips its own force and
    # remembers what was applied, so the clamp is not taken for a disturbance
    tight = Hardware(name="tight", actuator=ActuatorChain((ComputationDelay(1), ForceLimit(np.array([90.0] * 6 + [20.0])),
                                                           ForceLag(300.0))))
    r = run(RunSpec(case=2, controller="dob-hw", forces=True, hardware=tight, duration=SHORT))
    s = r.series
    assert np.abs(s["force_cmd"][:, :6]).max() <= 90.0 + 1e-9  # it never asks for more than the drive has
    assert s["saturated"].any()  # and the limit did bind
    late = s["t"] > 0.3
    assert s["err"][late].max() < 30e-6, s["err"][late].max()  # and it tracks (measured 19 um)


def test_its_design_keeps_the_margins_it_states() -> None:
    from vgt7sim import DynamicsModel, Params
    from vgt7sim.control.hdob import MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, TRACKING_FREQUENCIES_HZ
    from vgt7sim.sim.spec import make_controller

    for hardware in ("ideal", "delay", "industrial", "budget"):
        spec = RunSpec(case=2, controller="dob-hw", hardware=hardware)
        ctl = make_controller(spec, DynamicsModel(Params.nominal()), np.random.default_rng(0))
        info = spec.resolved.hardware.info()
        for g in ctl.groups:
            _, ol = loop_systems(g.linear(), info, int(g.joints[0]), 1e-3)
            gm, pm, _ = margins(ol, 1e-3, points=600)
            assert g.fn_hz in TRACKING_FREQUENCIES_HZ
            assert (gm >= MIN_GAIN_MARGIN_DB and pm >= MIN_PHASE_MARGIN_DEG) or g.fn_hz == min(TRACKING_FREQUENCIES_HZ)
            faster = [f for f in TRACKING_FREQUENCIES_HZ if f > g.fn_hz]
            assert not faster or g.fn_hz < max(TRACKING_FREQUENCIES_HZ)  # it took the fastest that keeps them


def test_it_knows_its_hardware_only_from_its_setup() -> None:
    """Told of no delay where there is one, its design is the ideal one (it does not look at the plant)."""
    a = run(RunSpec(case=2, controller="dob-hw", forces=False, hardware="delay", controller_hardware="ideal",
                    duration=0.05))
    b = run(RunSpec(case=2, controller="dob-hw", forces=False, hardware="delay", duration=0.05))
    assert not np.array_equal(a.series["force_cmd"], b.series["force_cmd"])
    c = run(RunSpec(case=2, controller="dob-hw", forces=False, hardware="ideal", duration=0.05))
    np.testing.assert_array_equal(a.series["force_cmd"][0], c.series["force"][0])  # the same first command


def test_the_clamp_is_not_taken_for_a_disturbance() -> None:
    """A plant that is exactly the controller's model, with force limits: asked for a step it cannot make at once,
    dob-hw clips its force, and because it remembers the clipped acceleration as the one applied, its disturbance
    estimate stays at zero while the limit binds (remembering the unclipped one would invent a disturbance of the
    size of the clamp)."""
    from vgt7sim import DynamicsModel, Observation, Params
    from vgt7sim.sim.spec import make_controller

    limit = np.array([40.0] * 6 + [5.0])
    hw = Hardware(name="limited", actuator=ActuatorChain((ForceLimit(limit),)))
    spec = RunSpec(case=2, controller="dob-hw", hardware=hw)
    model = DynamicsModel(Params.nominal())
    ctl = make_controller(spec, model, np.random.default_rng(0))
    T = 1e-3
    q = Params.nominal().q_home.copy()
    v = np.zeros(7)
    target = q + np.array([2e-3, -2e-3, 1e-3, 0, 0, 0, 0])  # a 2 mm step: far more force than 40 N at once
    zero = np.zeros(7)
    worst, saturated = 0.0, 0
    for k in range(60):
        obs = Observation(t=k * T, q=q.copy(), qd=v.copy(), q_des=target, qd_des=zero, qdd_des=zero,
                          r_des=np.zeros(3))
        act = ctl.step(obs)
        assert (np.abs(act.force) <= limit + 1e-9).all()
        saturated += bool(act.diagnostics["saturated"])
        worst = max(worst, float(np.abs(act.diagnostics["disturbance"]).max()))
        terms = model.terms(q, v, check=False)
        a = np.linalg.solve(terms.mass_matrix, act.force - terms.bias)  # the plant is the model
        q, v = q + v * T + 0.5 * a * T * T, v + a * T
    assert saturated > 10
    assert worst < 1e-2, worst  # [m/s^2]; the clamp itself is some 10-100 m/s^2
