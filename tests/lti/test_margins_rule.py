"""The peak sensitivity against a loop whose peak is known, the margins it guarantees, and dob-hw's margin rule:
``margins = "convention"`` makes analyze certify each joint's loop at a peak sensitivity of at most 2 where dob-hw's
own rule does not, and says where the convention cannot be met."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vgt7sim import RunSpec
from vgt7sim.analysis.stability import analyze
from vgt7sim.errors import ParameterError
from vgt7sim.lti import CONVENTION_MS, LinearJoint, convention_margins, margins, peak_sensitivity


@pytest.mark.parametrize("k", [0.3, 0.5, 1.2])
def test_the_peak_sensitivity_of_a_sampled_integrator_is_two_over_two_less_its_gain(k: float) -> None:
    # L(z) = k / (z - 1) (G = -L closes onto its input): S = (z - 1) / (z - 1 + k), largest at z = -1: 2 / (2 - k)
    loop = LinearJoint(A=np.array([[1.0]]), B=np.array([[1.0]]), C=np.array([[-k]]), D=np.array([[0.0]]))
    assert peak_sensitivity(loop, 1e-3) == pytest.approx(2.0 / (2.0 - k), rel=1e-6)
    gm, pm, _ = margins(loop, 1e-3)
    ms = peak_sensitivity(loop, 1e-3)
    # a peak sensitivity bounds both margins from below
    assert gm >= 20 * math.log10(ms / (ms - 1)) - 1e-6 and pm >= math.degrees(2 * math.asin(1 / (2 * ms))) - 1e-6


def test_the_conventions_margins() -> None:
    gm, pm = convention_margins()
    assert CONVENTION_MS == 2.0 and gm == pytest.approx(6.02, abs=0.01) and pm == pytest.approx(28.96, abs=0.01)


def test_the_convention_rule_is_certified_by_analyze_where_dob_hws_own_is_not() -> None:
    own = analyze(RunSpec(case=2, controller="dob-hw", hardware="industrial"))
    conv = analyze(RunSpec(case=2, controller="dob-hw", hardware="industrial",
                           controller_options={"margins": "convention"}))
    assert own.stable and not own.meets_convention and own.peak_sensitivity > 3.0
    assert conv.stable and conv.meets_convention
    assert all(j.peak_sensitivity <= CONVENTION_MS for j in conv.joints)
    assert min(j.gain_margin_db for j in conv.joints) >= 6.0 and min(j.phase_margin_deg for j in conv.joints) >= 29.0


def test_where_the_convention_cannot_be_met_the_design_says_which_joints() -> None:
    from vgt7sim.control import hdob

    hdob._DESIGNS.clear()
    with pytest.warns(UserWarning, match=r"keeps the convention .* on joints \[6\] of budget"):
        report = analyze(RunSpec(case=2, controller="dob-hw", hardware="budget",
                                 controller_options={"margins": "convention"}))
    assert not report.meets_convention and all(j.peak_sensitivity <= CONVENTION_MS for j in report.joints[:6])
    with pytest.raises(ParameterError, match="margins"):
        RunSpec(case=2, controller="dob-hw", controller_options={"margins": "loose"}).validate()


def test_a_reports_least_margins_are_its_joints_least() -> None:
    from vgt7sim.analysis.stability import StabilityReport

    rep = analyze(RunSpec(case=2, controller="dob-hw", hardware="industrial"))
    assert rep.gain_margin_db == min(j.gain_margin_db for j in rep.joints)
    assert rep.phase_margin_deg == min(j.phase_margin_deg for j in rep.joints)
    empty = StabilityReport(controller="x", hardware="ideal", period=1e-3, joints=())
    assert np.isnan(empty.gain_margin_db) and np.isnan(empty.phase_margin_deg)
