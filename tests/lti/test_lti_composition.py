"""The loop composed from the parts' linear models (:mod:`vgt7sim.lti`), held to hand-written references: the open
plant against a sub-step recursion written out, and a user's second lag (``examples/hardware/current_loop.py``)
against the same two lags written by hand as one two-state stage, in ``vgt7sim analyze``, the bound and the
identification's applied force."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from vgt7sim import RunSpec, load_hardware
from vgt7sim.analysis.bound import bound
from vgt7sim.analysis.stability import analyze
from vgt7sim.hardware import ActuatorChain, ActuatorStage, ForceLag, Hardware, PartInfo, Sensor
from vgt7sim.lti import (
    HardwareModel,
    LinearJoint,
    delay_line,
    hardware_model,
    lag_retention,
    lag_step,
    lag_time_constant,
    open_plant,
)

CURRENT_LOOP = Path(__file__).resolve().parents[2] / "examples" / "hardware" / "current_loop.toml"
PERIOD, SUBSTEPS = 1e-3, 10


def _hand_plant(fric: np.ndarray, taus: np.ndarray, delay: int, u: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The joints' positions (N, 7) under the commands ``u`` and disturbances ``d`` (N, 7), written out: the command
    ``delay`` periods late, in each sub-step the lag's force at its start, ``v <- (I + h F)^-1 (v + h (f + d))``,
    ``q <- q + h v``, then ``f <- r f + (1 - r) a``."""
    h = PERIOD / SUBSTEPS
    imp = np.linalg.inv(np.eye(7) + h * fric)
    r = np.array([math.exp(-h / t) if t > 0 else 0.0 for t in taus])
    q, v, f = np.zeros(7), np.zeros(7), np.zeros(7)
    out = []
    for k in range(len(u)):
        a = u[k - delay] if k >= delay else np.zeros(7)
        for _ in range(SUBSTEPS):
            force = np.where(taus > 0, f, a)
            v = imp @ (v + h * (force + d[k]))
            q = q + h * v
            f = r * f + (1 - r) * a
        out.append(q.copy())
    return np.array(out)


def test_the_open_plant_is_the_sub_step_recursion_written_out() -> None:
    rng = np.random.default_rng(4)
    m = rng.normal(size=(7, 7))
    fric = m @ m.T * 20.0 + np.diag(np.full(7, 50.0))  # coupled, as M^-1 C_f is
    taus = np.array([lag_time_constant(300.0)] * 5 + [0.0, lag_time_constant(150.0)])
    hw = HardwareModel(None, ((delay_line(2),) * 7,), (tuple(lag_step(t, PERIOD / SUBSTEPS) for t in taus),))
    a, b, g = open_plant(hw, PERIOD, SUBSTEPS, fric)
    u, d = rng.normal(size=(40, 7)), rng.normal(size=(40, 7))
    x, got = np.zeros(a.shape[0]), []
    for k in range(40):
        x = a @ x + b @ u[k] + g @ d[k]
        got.append(x[:7].copy())
    want = _hand_plant(fric, taus, 2, u, d)
    np.testing.assert_allclose(np.array(got), want, rtol=1e-11, atol=1e-12 * np.abs(want).max())
    assert a.shape[0] == 14 + 6 + 14  # q, v, six lagged joints' forces, two periods of queue per joint


@dataclass(frozen=True)
class CascadeInfo(PartInfo):
    """The current loop and the force lag written by hand as one two-state stage per sub-step: ``x1`` the current
    loop's force, ``x2`` the lag's; the output ``x2`` at the sub-step's start."""

    kind: ClassVar[str] = "hand-cascade"
    acts: ClassVar[str] = "substep"
    tau1: float = 0.0
    tau2: float = 0.0
    lag_time_constant: tuple = ()  # what dob-hw designs for: the sum, as the two parts' own fields add up

    def __post_init__(self) -> None:
        object.__setattr__(self, "lag_time_constant", (self.tau1 + self.tau2,) * 7)

    def linearize(self, period: float, substeps: int):
        h = period / substeps
        r1, r2 = lag_retention(h, self.tau1), lag_retention(h, self.tau2)
        sys = LinearJoint(np.array([[r1, 0.0], [1.0 - r2, r2]]), np.array([[1.0 - r1], [0.0]]),
                          np.array([[0.0, 1.0]]), np.zeros((1, 1)))
        return (sys,) * 7


@dataclass
class Cascade(ActuatorStage):
    acts: ClassVar[str] = "substep"
    tau1: float = 0.0
    tau2: float = 0.0

    def describe(self) -> CascadeInfo:
        return CascadeInfo(tau1=self.tau1, tau2=self.tau2)


def _hand_hardware():
    """``current_loop.toml`` and the same with its two lags (the user's 500 Hz and the shipped 300 Hz) replaced by
    the hand cascade."""
    user = load_hardware(CURRENT_LOOP)
    loop = next(p for p in user.stages if type(p).__name__ == "CurrentLoop")
    lag = user.find(ForceLag)
    cascade = Cascade(tau1=lag_time_constant(loop.bandwidth_hz), tau2=float(lag.time_constant[0]))
    stages = tuple(cascade if s is loop else s for s in user.stages if s is not lag)
    return user, Hardware(name="hand_cascade", sensor=user.sensor, actuator=ActuatorChain(stages))


def test_a_users_second_lag_changes_the_margins_as_the_hand_cascade_does() -> None:
    user, hand = _hand_hardware()
    assert [p.kind for p in hand.info().parts] == ["encoders", "computation-delay", "hand-cascade", "force-limit"]
    got = analyze(RunSpec(case=2, controller="dob-hw", forces=True, hardware=user))
    want = analyze(RunSpec(case=2, controller="dob-hw", forces=True, hardware=hand))
    plain = analyze(RunSpec(case=2, controller="dob-hw", forces=True, hardware="industrial"))
    for a, b in zip(got.joints, want.joints, strict=True):
        assert a.spectral_radius == pytest.approx(b.spectral_radius, rel=1e-12)
        assert a.gain_margin_db == pytest.approx(b.gain_margin_db, rel=1e-9)
        assert a.phase_margin_deg == pytest.approx(b.phase_margin_deg, rel=1e-9)
    assert got.critical[0] == pytest.approx(want.critical[0], rel=1e-12)
    # and the second lag matters, though dob-hw designs for the two lags' sum: 2.24 dB and 17.6 deg against
    # industrial's 3.35 dB and 21.8 deg
    assert got.joints[0].gain_margin_db < plain.joints[0].gain_margin_db - 1.0
    assert got.joints[0].phase_margin_deg < plain.joints[0].phase_margin_deg - 3.0


def _instants(hw):
    """The bound's instants of Case 2 on ``hw`` (two points) and its force budget."""
    import dataclasses

    import vgt7sim.analysis.bound as B
    from vgt7sim.analysis.bound_inputs import budget_squared

    spec = RunSpec(case=2, controller="dob-hw", forces=True, hardware=hw)
    stats, info, plan, model = B.statistics_of(spec), hw.info(), B.shared_plan(spec), B.plant_model(spec)
    inst = [dataclasses.replace(B.instant_at(model, plan, k, stats, info, PERIOD, SUBSTEPS), weight=w)
            for k, w in B.instants_of(plan, stats, 2)]
    nominal = np.abs(model.inverse(plan.q, plan.qd, plan.qdd, check=False)).max(axis=0)
    return inst, budget_squared(None, np.asarray(info.force_limit, dtype=float), nominal)


def test_a_users_second_lag_raises_the_bound_as_the_hand_cascade_does() -> None:
    """The bound's dual at a force weight where both plants' Riccati equations are solved: the same value with the
    user's stage as with the hand cascade (the bound itself is the largest dual over the weights whose equations
    solve, and which do near the cheap-control edge moves with the last bits: compared here at one weight)."""
    from vgt7sim.analysis.bound import _dual

    user, hand = _hand_hardware()
    (iu, budget), (ih, _) = _instants(user), _instants(hand)
    for part in ("lag", "delay", "sensor"):
        got, want = _dual(iu, part, budget, 1e-12), _dual(ih, part, budget, 1e-12)
        assert got[1] == pytest.approx(want[1], rel=1e-8), part  # the tip variance
        # the force use, from the Riccati gain near cheap control, is ill conditioned: to 3e-4 with the delay
        assert got[2] == pytest.approx(want[2], rel=1e-3), part
    plain, _ = _instants(load_hardware("industrial"))
    assert _dual(iu, "sampling", budget, 1e-12) == _dual(plain, "sampling", budget, 1e-12)  # no stage: one plant
    # the second lag raises the lag part's tip variance at this weight by more than half
    assert _dual(iu, "lag", budget, 1e-12)[1] > 1.5 * _dual(plain, "lag", budget, 1e-12)[1]


def test_the_identifications_applied_force_runs_the_users_stage_as_the_plant_does() -> None:
    """The force the identification takes the actuator to apply (its stages' linear models, the user's current
    loop among them) against the force the plant records, with the limit binding."""
    from conftest import loud_commands

    from vgt7sim.calibration.drive_fit import applied_force

    hw = load_hardware(CURRENT_LOOP)
    commands, applied, substeps = loud_commands(hw)
    info = hw.info()
    model = applied_force(commands, hardware_model(info, 1e-3, substeps), substeps=substeps, limit=info.force_limit)
    centred = 0.5 * (applied[:-1] + applied[1:])
    assert (np.abs(applied[:, :6]) >= 199.999).any()  # the limit binds
    np.testing.assert_allclose(model[1:], centred, rtol=0, atol=1e-9)
    # the stage left out, the force is another: the identification would take the difference for the drive
    without = applied_force(commands, hardware_model(load_hardware("industrial").info(), 1e-3, substeps),
                            substeps=substeps, limit=info.force_limit)
    assert np.abs(without[1:] - centred).max() > 1.0


@dataclass(frozen=True)
class LaggedReadingInfo(PartInfo):
    """A sensor whose position reading lags the joint by one period: a linear model the bound cannot take."""

    kind: ClassVar[str] = "lagged-reading"
    role: ClassVar[str] = "sensor"

    def linearize(self, period: float, substeps: int):
        sys = LinearJoint(np.zeros((1, 1)), np.array([[1.0, 0.0]]), np.array([[1.0], [0.0]]),
                          np.array([[0.0, 0.0], [0.0, 1.0]]))
        return (sys,) * 7


class LaggedReading(Sensor):
    def measure(self, t, q, qd):
        return q, qd

    def describe(self) -> LaggedReadingInfo:
        return LaggedReadingInfo()


def test_the_bound_refuses_a_sensor_whose_position_reading_has_dynamics() -> None:
    """The bound takes the encoders' position with white noise only; a sensor with its own dynamics in the position
    it reads would be taken for exact: refused by name (``analyze`` composes it)."""
    from vgt7sim.errors import ParameterError

    hw = Hardware(name="lagged", sensor=LaggedReading(), actuator=load_hardware("industrial").actuator)
    with pytest.raises(ParameterError, match="sensor lagged-reading does not read the joints' positions as they are"):
        bound(RunSpec(case=2, controller="dob-hw", forces=True, hardware=hw), points=2)
    assert analyze(RunSpec(case=2, controller="cfc", forces=True, hardware=hw)).joints  # the analysis takes it
