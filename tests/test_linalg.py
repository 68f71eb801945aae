"""vgt7sim.linalg: numpy's results to rounding, and sums in index order (the same bits on every CPU)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import vgt7sim.linalg as la
from vgt7sim.errors import LinAlgError, ParameterError, Vgt7Error

SHAPES = [((3, 4), (4, 5)), ((4,), (4,)), ((3, 4), (4,)), ((4,), (4, 2)), ((5, 3, 4), (4, 2)), ((5, 3, 4), (4,)),
          ((2, 1, 3, 4), (5, 4, 2)), ((6, 7, 7), (6, 7, 1))]


@pytest.mark.parametrize(("sa", "sb"), SHAPES)
def test_matmul_has_numpys_shapes_and_values(sa, sb) -> None:
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal(sa), rng.standard_normal(sb)
    got, ref = la.matmul(a, b), a @ b
    assert np.shape(got) == np.shape(ref)
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-14)


def test_matmul_sums_in_index_order() -> None:
    """Each entry is the plain left-to-right sum: the bits are fixed by the inputs alone."""
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal((5, 9)) * 10.0 ** rng.integers(-8, 8, (5, 9)), rng.standard_normal((9, 3))
    got = la.matmul(a, b)
    for i in range(5):
        for j in range(3):
            s = 0.0
            for k in range(9):
                s += float(a[i, k]) * float(b[k, j])
            assert got[i, j] == s
    x = rng.standard_normal(9) * 10.0 ** rng.integers(-8, 8, 9)
    s = 0.0
    for v in x:
        s += float(v) * float(v)
    assert la.dot(x, x) == s and la.norm(x) == np.sqrt(s)


def test_matmul_rejects_what_numpy_rejects() -> None:
    with pytest.raises(ValueError, match="do not align"):
        la.matmul(np.ones((3, 4)), np.ones(3))
    with pytest.raises(ParameterError, match="complex"):
        la.matmul(np.ones((2, 2)) * 1j, np.ones(2))


def test_solve_inverse_and_power_agree_with_numpy() -> None:
    rng = np.random.default_rng(2)
    a, b = rng.standard_normal((6, 7, 7)), rng.standard_normal((6, 7, 3))
    np.testing.assert_allclose(la.solve(a, b), np.linalg.solve(a, b), rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(la.solve(a[0], b[0, :, 0]), np.linalg.solve(a[0], b[0, :, 0]), rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(la.matmul(a, la.inv(a)), np.broadcast_to(np.eye(7), a.shape), atol=1e-10)
    for k in (0, 1, 2, 7):
        np.testing.assert_allclose(la.matrix_power(a[1], k), np.linalg.matrix_power(a[1], k), rtol=1e-11, atol=1e-11)


def test_solve_pivots_and_names_a_singular_matrix() -> None:
    a = np.array([[0.0, 1.0], [1.0, 0.0]])  # no solve without a row exchange
    np.testing.assert_array_equal(la.solve(a, np.array([2.0, 3.0])), [3.0, 2.0])
    with pytest.raises(np.linalg.LinAlgError, match="Singular"):
        la.solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2))


@pytest.mark.parametrize("scale", [1e-3, 1.0, 40.0])
def test_expm_agrees_with_scipy(scale) -> None:
    m = np.random.default_rng(3).standard_normal((6, 6)) * scale
    ref = scipy.linalg.expm(m)
    size = max(1.0, float(np.abs(m).sum(axis=0).max()))  # the squarings' rounding grows with the norm
    assert np.abs(la.expm(m) - ref).max() <= 2e-14 * size * np.abs(ref).max()


def test_right_singular_vectors_agree_with_numpys_svd() -> None:
    rng = np.random.default_rng(4)
    x = rng.standard_normal((300, 6))
    x[:, 5] = 1e-3 * x[:, 0] + 1e-4 * x[:, 5]  # a small singular value
    sigma, rows = la.right_singular(x)
    _, ref_sigma, ref_rows = np.linalg.svd(x)
    np.testing.assert_allclose(sigma, ref_sigma, rtol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(rows * ref_rows, axis=1)), 1.0, atol=1e-11)  # the same up to sign
    assert all(r[np.argmax(np.abs(r))] > 0 for r in rows)
    np.testing.assert_allclose(rows @ rows.T, np.eye(6), atol=1e-13)


@pytest.mark.parametrize(("call", "error"), [
    (lambda: la.solve(np.zeros((3, 3)), np.ones(3)), LinAlgError),
    (lambda: la.matmul(np.ones((2, 3)), np.ones((2, 3))), ParameterError),
    (lambda: la.matmul([[1.0, 2.0]], [[1j], [2.0]]), ParameterError),
    (lambda: la.expm(np.full((2, 2), np.inf)), ParameterError),
    (lambda: la.matrix_power(np.eye(2), -1), ParameterError),
    (lambda: la.right_singular(np.full((3, 2), np.nan)), LinAlgError),
])
def test_bad_input_is_a_vgt7sim_error_and_numpys_kind(call, error) -> None:
    """Hostile round 5: these were numpy's and Python's own errors (a traceback in the CLI's terms)."""
    with pytest.raises(error) as e:
        call()
    assert isinstance(e.value, Vgt7Error)
    assert isinstance(e.value, np.linalg.LinAlgError if error is LinAlgError else ValueError)


def test_every_kernel_is_called_with_writable_c_arrays(monkeypatch) -> None:
    """A transpose, a broadcast stack or a read-only view (a shared plan's rows) reaches the kernels as a writable
    C-ordered copy: numba would compile each kernel again for each such form, in every fresh process."""
    import vgt7sim.linalg as la_module
    from vgt7sim import DynamicsModel, Params, Setup
    from vgt7sim.control.cfc import ComputedForceControl
    from vgt7sim.model import kernels

    seen: list[tuple[str, tuple]] = []

    def spy(module, name):
        real = getattr(module, name)
        monkeypatch.setattr(module, name, lambda *a: seen.append((name, a)) or real(*a))

    real_mm = la_module._mm  # _mm_batch's compiled code calls _mm too: spied for the two-dimensional products only
    la_module._mm = lambda *a: seen.append(("_mm", a)) or real_mm(*a)
    try:
        la_module.matmul(np.ones((7, 7)).T, np.ones((7, 7)))
        frozen = np.ones((7, 7))
        frozen.flags.writeable = False
        la_module.matmul(frozen, frozen[:, :3])
    finally:
        la_module._mm = real_mm
    for name in ("_mv", "_mm_batch", "_dot", "_solve_batch"):
        spy(la_module, name)
    rng = np.random.default_rng(0)
    a = rng.standard_normal((7, 7)) + 7 * np.eye(7)
    ro = a.copy()
    ro.flags.writeable = False
    stack = np.broadcast_to(a, (3, 7, 7))
    la_module.matmul(a.T, ro)
    la_module.matmul(ro, ro[0])
    la_module.matmul(stack, a.T)
    la_module.dot(ro[0], ro[:, 1])
    la_module.solve(stack, ro[0])
    params = Params.nominal()
    q = params.q_home.copy()
    q.flags.writeable = False
    with monkeypatch.context() as patch:  # computed_force's compiled code calls terms_kernel: spied here only
        for name in ("terms_kernel", "tip_kernel"):
            real_kernel = getattr(kernels, name)
            patch.setattr(kernels, name, lambda *a, n=name, f=real_kernel: seen.append((n, a)) or f(*a))
        kernels.lumped_terms(q, np.zeros(7), params, *DynamicsModel(params)._kernel)
        kernels.tip_jets_scalar(q, np.zeros(7), params)
    import vgt7sim.control.cfc as cfc_module

    spy(cfc_module, "computed_force_kernel")
    setup = Setup(kp=400.0 * np.eye(7), kv=40.0 * np.eye(7), kp_bounds=(0.0, 5000.0), kv_bounds=(0.0, 300.0),
                  threshold=1e-12, rng=np.random.default_rng(0))
    law = ComputedForceControl(DynamicsModel(params), 1e-3, setup)
    law.law(q, np.zeros(7), q, np.zeros(7), np.zeros(7), ro, ro.T)  # the plan's read-only rows, a gain's transpose
    assert {name for name, _ in seen} == {"_mm", "_mv", "_mm_batch", "_dot", "_solve_batch", "terms_kernel",
                                          "tip_kernel", "computed_force_kernel"}
    state = {"terms_kernel": 2, "tip_kernel": 2, "computed_force_kernel": 7}  # the model's geometry: read-only, always
    for name, args in seen:
        for x in args[:state.get(name)]:
            if isinstance(x, np.ndarray) and x.ndim:
                assert x.flags.writeable and x.flags.c_contiguous, (name, x.flags)
