"""Params: the spec's numbers, validation, perturbed copies."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vgt7sim import ParameterError, Params
from vgt7sim.params import Payload


def test_nominal_values_are_the_spec(params: Params) -> None:
    assert (params.module1.b, params.module1.d, params.h1) == (0.100, 0.075, 0.100)
    assert params.module2 == params.module1
    np.testing.assert_array_equal(params.q_home, [0.26, 0.26, 0.325, 0.26, 0.26, 0.325, 0.0])
    assert params.platform1.mass == params.platform2.mass == 2.75
    assert params.end_effector.mass == 0.75
    assert params.platform2.inertia[3] == -0.09e-3
    assert params.friction == 200.0 and params.gravity == 9.81
    assert params.q_min[6] == -math.pi and params.q_max[6] == math.pi


def test_replace_makes_a_validated_copy(params: Params) -> None:
    heavy = params.replace(platform1=params.platform1.scaled(1.2))
    assert heavy.platform1.mass == pytest.approx(3.3)
    assert params.platform1.mass == 2.75
    with pytest.raises(ParameterError, match="friction"):
        params.replace(friction=-1.0)
    with pytest.raises(ParameterError, match="h1"):
        params.replace(h1=float("nan"))
    with pytest.raises(ParameterError, match="limits of p1"):
        params.replace(q_min=(0.2, 0.2, 0.5, 0.2, 0.2, 0.25, -3.0))


def test_payload_merges_by_parallel_axis(params: Params) -> None:
    p = params.replace(payload=Payload(mass=0.5, offset=(0.0, 0.0, 0.1)))
    ee = p.end_effector_total()
    assert ee.mass == pytest.approx(1.25)
    assert ee.com[2] == pytest.approx((0.75 * 0.05 + 0.5 * 0.1) / 1.25)
    # Ixx grows by the two point-mass terms about the new COM.
    c = ee.com[2]
    expected = 0.654e-3 + 0.75 * (0.05 - c) ** 2 + 0.5 * (0.1 - c) ** 2
    assert ee.inertia[0] == pytest.approx(expected, rel=1e-12)
    assert ee.inertia[2] == pytest.approx(0.884e-3, rel=1e-12)
