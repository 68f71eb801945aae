"""vgt7sim.libm: libm's bits (Python's math module calls the same library), numpy's values to rounding, numpy's
shapes and its answers outside the domains."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vgt7sim import libm

RNG = np.random.default_rng(7)
X = RNG.uniform(-1.0, 1.0, 2000)
Y = RNG.normal(0.0, 3.0, 2000)


@pytest.mark.parametrize(("ours", "theirs", "scalar", "x"), [
    (libm.arccos, np.arccos, math.acos, X), (libm.arcsin, np.arcsin, math.asin, X),
    (libm.exp, np.exp, math.exp, Y), (libm.tanh, np.tanh, math.tanh, Y), (libm.log, np.log, math.log, np.abs(Y) + 1e-3),
])
def test_unary_is_libms_bits_and_numpys_values(ours, theirs, scalar, x) -> None:
    got = ours(x)
    assert got.shape == x.shape and got.dtype == np.float64
    assert all(got[i] == scalar(float(x[i])) for i in range(0, x.size, 7))  # the C library's, bit for bit
    np.testing.assert_allclose(got, theirs(x), rtol=4e-16, atol=1e-300)
    assert isinstance(ours(float(x[3])), float) and ours(x[:6].reshape(2, 3)).shape == (2, 3)


def test_binary_broadcast_and_bits() -> None:
    got = libm.arctan2(Y[:, None], X[None, :50])
    assert got.shape == (2000, 50)
    assert got[5, 7] == math.atan2(float(Y[5]), float(X[7]))
    np.testing.assert_allclose(got, np.arctan2(Y[:, None], X[None, :50]), rtol=4e-16)
    p = libm.power(np.abs(X), 3.0)
    assert p[11] == math.pow(abs(float(X[11])), 3.0)
    np.testing.assert_allclose(p, np.abs(X) ** 3, rtol=4e-16)
    assert libm.power(2.0, 3.0) == 8.0 and libm.arctan2(0.0, -1.0) == math.pi


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's own warnings for NaN and inf, as np.arccos gives
def test_outside_the_domain_as_numpy() -> None:
    assert math.isnan(libm.arccos(1.5)) and math.isnan(libm.arcsin(-1.01))
    assert libm.log(0.0) == -math.inf and math.isnan(libm.log(-1.0)) and math.isnan(libm.log(math.nan))
    assert libm.exp(-1000.0) == 0.0 and libm.exp(1000.0) == math.inf
    with pytest.raises(TypeError):
        libm.exp(np.array([1j]))
    assert math.isnan(float(libm.arccos(np.array([1.5]))[0])) and float(libm.log(np.array([0.0]))[0]) == -math.inf
