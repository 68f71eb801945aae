"""Each hardware model against an independent reference: encoder counts, the velocity estimates' frequency response
against their transfer functions, MuJoCo's filtered actuator against the analytic first-order response at sub-step
resolution, the limits held and counted; the shipped profiles; the runaway guard."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from vgt7sim import Action, Encoders, ForceLag, ForceLimit, Hardware, PlantSettings, RunSpec, load_hardware, run, summarize
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.errors import DivergenceError, HardwareFileError, ParameterError
from vgt7sim.hardware import PROFILES
from vgt7sim.lti import LinearJoint, response
from vgt7sim.sim.plant import Plant

T = 1e-3


def test_encoders_quantize_to_whole_counts_and_count_every_step() -> None:
    res = np.array([1e-6] * 6 + [2 * math.pi / 4096])
    enc = Encoders(resolution=res)
    enc.reset(np.random.default_rng(0))
    ramp = np.linspace(0.2, 0.2 + 37.3e-6, 4001)  # 37.3 counts of a leg, finely sampled
    q = np.tile(ramp[:, None], (1, 7))
    q[:, 6] = np.linspace(0.0, 12.6 * res[6], 4001)
    meas = np.array([enc.position(x) for x in q])
    counts = meas / res
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)  # whole counts
    assert np.abs(meas - q).max() <= 0.5 * res.max() * (1 + 1e-9)
    assert (np.abs(meas - q) <= 0.5 * res * (1 + 1e-9)).all()
    # every count passed on the way is seen once: 37 or 38 levels on a leg, 13 or 14 on the twist
    first, last = (int(np.floor(x / 1e-6 + 0.5)) for x in (ramp[0], ramp[-1]))
    assert len(np.unique(np.round(counts[:, 0]))) == last - first + 1
    assert len(np.unique(np.round(counts[:, 6]))) == 14


@pytest.mark.parametrize(("velocity", "cutoff"), [("difference", None), ("filtered", 80.0), ("filtered", 250.0)])
def test_the_velocity_estimate_has_the_frequency_response_of_its_linear_model(velocity, cutoff) -> None:
    """The sensor's own linear model (EncoderInfo.linearize, what the analysis composes) against the sensor run."""
    enc = Encoders(velocity=velocity, cutoff_hz=cutoff)
    lin = enc.describe().linearize(T, 10)[0]
    from_q_to_v = LinearJoint(lin.A, lin.B[:, :1], lin.C[1:], lin.D[1:, :1])
    for f in (5.0, 37.0, 140.0, 400.0):
        enc.reset(np.random.default_rng(0))
        w = 2 * math.pi * f
        t = np.arange(3000) * T
        v = np.array([enc.measure(tk, np.full(7, math.sin(w * tk)), np.zeros(7))[1][0] for tk in t])
        tail = slice(2000, None)  # the filter's transient is over
        basis = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail])])
        (a, b), *_ = np.linalg.lstsq(basis, v[tail], rcond=None)
        measured = complex(a, b)  # a sin + b cos = Im((a + j b) e^{jwt}): the phasor of the response to sin
        h = response(from_q_to_v, np.array([np.exp(1j * w * T)]))[0]
        assert abs(measured - h) < 1e-9 * abs(h), (f, measured, h)


def test_encoder_noise_comes_from_the_runs_source() -> None:
    enc = Encoders(noise=np.array([2e-7] * 6 + [1e-6]))
    draws = []
    for seed in (3, 3, 4):
        enc.reset(np.random.default_rng(seed))
        draws.append(np.array([enc.position(np.zeros(7)) for _ in range(4000)]))
    np.testing.assert_array_equal(draws[0], draws[1])
    assert not np.array_equal(draws[0], draws[2])
    np.testing.assert_allclose(draws[0].std(axis=0), [2e-7] * 6 + [1e-6], rtol=0.05)


def test_mujocos_filtered_actuator_is_the_exact_first_order_step_response_at_each_sub_step() -> None:
    lag = ForceLag(np.array([300.0] * 6 + [100.0]))
    plant = Plant(actuators=lag.mjcf_attributes())
    m, d = plant.model, plant.data
    h, tau = m.opt.timestep, lag.time_constant
    d.ctrl[:] = 50.0
    n = np.arange(1, 31)
    act, force = [], []
    for _ in n:
        mujoco.mj_step(m, d)
        act.append(d.act.copy())
        force.append(d.actuator_force.copy())
    want = 50.0 * (1.0 - np.exp(-n[:, None] * h / tau[None, :]))
    np.testing.assert_allclose(act, want, rtol=0, atol=1e-9)
    # the force of sub-step n is the activation at its start: the continuous response half a sub-step late
    # at most (t = (n - 1) h against the mean over [(n - 1) h, n h])
    np.testing.assert_allclose(force[1:], want[:-1], rtol=0, atol=1e-9)
    cont = 50.0 * (1.0 - np.exp(-(n[:, None] - 0.5) * h / tau[None, :]))
    slope = 50.0 / tau
    assert (np.abs(np.array(force) - cont) <= 0.5 * h * slope[None, :]).all()


@pytest.mark.parametrize("drives", ["budget", "limits only", "lag on the legs only"])
def test_the_period_mean_and_limit_flags_match_stepping_one_sub_step_at_a_time(drives) -> None:
    attrs = {"budget": PROFILES["budget"].mjcf_attributes(),
             "limits only": ForceLimit(np.array([100.0] * 6 + [10.0])).mjcf_attributes(),
             "lag on the legs only": [{**a, **b} for a, b in zip(
                 ForceLimit(np.array([100.0] * 6 + [10.0])).mjcf_attributes(),
                 ForceLag(np.array([150.0] * 6 + [np.inf])).mjcf_attributes(), strict=True)]}[drives]
    a, b = Plant(actuators=attrs), Plant(actuators=attrs)
    rng = np.random.default_rng(1)
    for p in (a, b):
        p.prime(np.full(7, 5.0))
    hits = 0
    for _ in range(40):
        c = np.concatenate([rng.normal(0, 120, 6), rng.normal(0, 12, 1)])
        a.step(c)
        b.apply(c)
        total, hit = np.zeros(7), np.zeros(7, dtype=bool)
        for _ in range(b.settings.substeps):
            mujoco.mj_step(b.model, b.data)
            f = b.data.actuator_force.copy()
            assert (np.abs(f) <= b.force_limit + 1e-12).all()  # the limit holds inside every sub-step
            total += f
            hit |= np.abs(f) >= b.force_limit * (1 - 1e-12)
        b._refresh()
        np.testing.assert_allclose(a.applied_force, total / b.settings.substeps, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(a.at_limit, hit)
        hits += int(hit.sum())
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert hits > 20  # the commands were large enough to bind the limits often


def test_under_the_budget_profile_the_limits_hold_and_are_counted() -> None:
    r = run(RunSpec(case=2, controller="cfc", forces=True, hardware="budget", duration=0.6))
    s, summ = r.series, summarize(r)
    lim = np.array(PROFILES["budget"].info().force_limit)
    assert (np.abs(s["force"]) <= lim + 1e-9).all()  # the period means are within the limits too
    assert np.abs(s["force_cmd"][:, :6]).max() > lim[0]  # and CFC asked for more
    frac = s["at_limit"][:-1].mean(axis=0)
    np.testing.assert_allclose(summ["hardware"]["limit_fraction"], frac)
    assert summ["hardware"]["limit_fraction_any"] == pytest.approx(s["at_limit"][:-1].any(axis=1).mean())
    assert frac.max() > 0.01
    # a period at the limit: the command beyond it, or the drive's force reaching it within the period
    k = int(np.flatnonzero(s["at_limit"][:-1, :6].any(axis=1))[0])
    assert np.abs(s["force_cmd"][max(k - 3, 0): k + 1, :6]).max() >= lim[0]


def test_the_shipped_profiles_are_what_the_issue_describes() -> None:
    ind, bud = PROFILES["industrial"].info(), PROFILES["budget"].info()
    assert ind.resolution[:6] == (1e-7,) * 6 and bud.resolution[:6] == (1e-6,) * 6
    assert ind.resolution[6] == pytest.approx(2 * math.pi / 2**20)
    assert ind.velocity == bud.velocity == "difference"
    assert ind.delay_periods == bud.delay_periods == 1
    assert ind.force_limit[:6] == (200.0,) * 6 and bud.force_limit[:6] == (100.0,) * 6
    assert ind.lag_time_constant[0] == pytest.approx(1 / (2 * math.pi * 300))
    assert bud.lag_time_constant[0] == pytest.approx(1 / (2 * math.pi * 100))
    assert PROFILES["ideal"].info().ideal and not ind.ideal


def test_a_full_hardware_file(tmp_path) -> None:
    f = tmp_path / "rig.toml"
    f.write_text('[hardware]\nname = "rig"\n[sensor]\nleg_resolution_um = 0.5\ntwist_counts_per_rev = 4096\n'
                 'leg_noise_um = 0.1\nvelocity = "filtered"\nvelocity_cutoff_hz = 150.0\n'
                 '[actuator]\ndelay_periods = 2\nleg_force_limit_N = 150\nleg_lag_hz = 250\n')
    info = load_hardware(str(f)).info()
    assert info.resolution[0] == pytest.approx(5e-7) and info.resolution[6] == pytest.approx(2 * math.pi / 4096)
    assert info.noise[0] == pytest.approx(1e-7) and info.noise[6] == 0
    assert info.velocity == "filtered" and info.velocity_cutoff_hz == 150.0
    assert info.delay_periods == 2 and info.force_limit == (150.0,) * 6 + (math.inf,)
    assert info.lag_time_constant[6] == 0 and info.lag_time_constant[0] == pytest.approx(1 / (2 * math.pi * 250))


@pytest.mark.parametrize(("text", "match"), [
    ('[sensor]\nvelocity = "filtered"\n', "needs velocity_cutoff_hz"),
    ('[sensor]\nvelocity = "difference"\nvelocity_cutoff_hz = 100\n', "is for velocity = \"filtered\" only"),
    ('[sensor]\nvelocity = "psychic"\n', "'psychic' is not one of true, difference, filtered"),
    ("[sensor]\nleg_resolution_um = -1\n", r"leg_resolution_um must be a number in \[0.0, 10000.0\], got -1"),
    ("[actuator]\nleg_force_limit_N = 0\n", "leg_force_limit_N must be a number > 0, got 0"),
    ('[actuator]\nleg_lag_hz = "fast"\n', "leg_lag_hz must be a finite number, got 'fast'"),
    ('[sensor]\nkind = "ideal"\nleg_noise_um = 1\n', 'kind = "ideal" takes no leg_noise_um'),
])
def test_a_malformed_hardware_file_is_named(tmp_path, text, match) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(HardwareFileError, match=match):
        load_hardware(str(f))


def test_bad_parts_are_named() -> None:
    with pytest.raises(ParameterError, match=r"force limit\[2\] = -1.0 must be a finite number >= 0"):
        ForceLimit(np.array([1, 1, -1, 1, 1, 1, 1.0]))
    with pytest.raises(ParameterError, match="must be > 0"):
        ForceLag(0.0)
    with pytest.raises(ParameterError, match="needs cutoff_hz"):
        Encoders(velocity="filtered")


def test_a_runaway_is_a_divergence_naming_the_time() -> None:
    # SCM's GA tunes for a plant without delay: under the industrial profile it runs away
    with pytest.raises(DivergenceError, match=r"diverged at t = 0\.\d+ s: runaway: the tip is 5\d\.\d mm from its "
                                              r"path, beyond runaway_tip_error = 50 mm"):
        run(RunSpec(case=2, controller="scm", forces=True, hardware="industrial", duration=1.5))
    # a joint beyond its limits by more than the margin (the tip's bound set out of the way)
    settings = PlantSettings(runaway_tip_error=10.0, runaway_joint_margin=0.01)
    with pytest.raises(DivergenceError, match=r"diverged at t = 0\.\d+ s: runaway: joint \d at [0-9.]+ is beyond "
                                              r"its limits \[[0-9.]+, [0-9.]+\] by more than runaway_joint_margin = "
                                              "0.01 of its range"):
        run(RunSpec(case=1, controller=Pushes, duration=1.0, settings=settings, kp=0.0, kv=0.0))


class Pushes(ComputedForceControl):
    """CFC, and a steady 400 N more on leg 0: it drives the leg out of its range."""

    name = "pushes"

    def step(self, obs):
        action = super().step(obs)
        return Action(force=action.force + np.array([400.0, 0, 0, 0, 0, 0, 0]), diagnostics=action.diagnostics)


def test_an_encoder_offset_is_read_and_costs_the_tip_its_jacobian_times_the_offset(tmp_path) -> None:
    """A leg's encoder that reads 0.3 mm long: the measured joint is the true one plus the offset (differences cancel
    it), and CFC, tracking the measured joints, holds the true leg 0.3 mm short; the tip moves by J times that."""
    from vgt7sim import DynamicsModel, Params

    off = np.array([0.0, 3e-4, 0.0, 0.0, 0.0, 0.0, 0.0])
    enc = Encoders(offset=off, velocity="difference")
    enc.reset(np.random.default_rng(0))
    q0 = np.full(7, 0.25)
    qm, _ = enc.measure(0.0, q0, np.zeros(7))
    np.testing.assert_allclose(qm - q0, off, rtol=0, atol=1e-15)
    _, v = enc.measure(1e-3, q0 + 1e-6, np.zeros(7))
    np.testing.assert_allclose(v, 1e-3, rtol=1e-9)  # the offset cancels in the difference
    hw = Hardware(name="offset", sensor=Encoders(offset=off))
    r = run(RunSpec(case=2, controller="cfc", duration=0.5, hardware=hw))
    s = r.series
    np.testing.assert_allclose(s["q_meas"], s["q"] + off, rtol=0, atol=1e-15)
    nominal = run(RunSpec(case=2, controller="cfc", duration=0.5)).series
    k = len(s["t"]) - 1
    shift = s["q"][k] - nominal["q"][k]
    np.testing.assert_allclose(shift, -off, rtol=0, atol=2e-6)  # the true leg held 0.3 mm short, the rest as before
    jac = DynamicsModel(Params.nominal()).terms(s["q"][k], np.zeros(7), check=False).tip_jacobian
    np.testing.assert_allclose(s["r_tip"][k] - nominal["r_tip"][k], -jac @ off, rtol=0,
                               atol=0.05 * np.linalg.norm(jac @ off))  # the tip off by J times the offset
    f = tmp_path / "off.toml"
    f.write_text('[sensor]\nleg_offset_um = [0, 300, 0, 0, 0, 0]\ntwist_offset_urad = -50\n')
    assert load_hardware(str(f)).encoder_offset == pytest.approx((0, 3e-4, 0, 0, 0, 0, -5e-5))
    with pytest.raises(ParameterError, match=r"encoder offset\[0\] = 0.5 must be finite and within \+-0.1"):
        Encoders(offset=np.array([0.5] + [0.0] * 6))
