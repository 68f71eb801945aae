"""Ackermann's pole placement (dob-hw's observer gains) against scipy's ``place_poles``: one input, so the gain is
unique and both must give it."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from vgt7sim.lti import place_siso


@pytest.mark.parametrize("seed", range(4))
def test_ackermann_places_the_poles_and_equals_scipys_gain(seed) -> None:
    rng = np.random.default_rng(seed)
    n = 4 + seed % 2
    a = rng.standard_normal((n, n)) * 0.5
    b = rng.standard_normal((n, 1))
    poles = [0.5, 0.3 + 0.2j, 0.3 - 0.2j, -0.1, 0.7][:n]
    k = place_siso(a, b, poles)
    got = np.sort_complex(np.linalg.eigvals(a - b @ k.reshape(1, -1)))
    np.testing.assert_allclose(got, np.sort_complex(np.array(poles)), atol=1e-9)
    ref = scipy.signal.place_poles(a, b, poles).gain_matrix.ravel()
    np.testing.assert_allclose(k.ravel(), ref, rtol=1e-8, atol=1e-10)


def test_an_uncontrollable_pair_is_refused() -> None:
    a = np.diag([0.5, 0.2])
    b = np.array([[1.0], [0.0]])
    with pytest.raises(np.linalg.LinAlgError):
        place_siso(a, b, [0.1, 0.2])
