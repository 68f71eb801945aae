"""Dense linear algebra whose order of operations is ours: the same bits on every x86-64 CPU.

numpy's ``@``, ``dot``, ``linalg.norm`` of a vector and every ``np.linalg`` / ``scipy.linalg`` routine go through
BLAS and LAPACK, whose kernels (OpenBLAS picks one per CPU at load time: Haswell, SkylakeX, Zen, Sandybridge ...)
block and vectorise their sums differently, so that the last bit of a product depends on the machine. In a loop
whose encoders count, a last bit flips a count and the run takes another trajectory. Everything that reaches a
run's bits (the plan, the controllers' designs and their per-period algebra, the plant's set-up) uses these
functions instead: compiled loops (numba, ``fastmath`` off, so LLVM neither reorders a sum nor fuses a multiply and
an add) that sum in index order.

Shapes follow numpy's: :func:`matmul` broadcasts stacks of matrices like ``@``; :func:`solve` takes ``b`` as a
vector when it is one-dimensional, else as ``(..., n, k)``. Results agree with numpy's to rounding (tested), not bit
for bit: the point is that they are the same on every machine. float64 only. Bad input raises
:class:`~vgt7sim.errors.ParameterError` (a ``ValueError``: complex values, shapes that do not fit), a matrix that
cannot be factored :class:`~vgt7sim.errors.LinAlgError` (a :class:`numpy.linalg.LinAlgError` too).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vgt7sim.errors import LinAlgError, ParameterError

_OPTS = {"cache": True, "nogil": True, "error_model": "numpy"}


# ----------------------------------------------------------------------------------------------------- kernels
@njit(**_OPTS)
def _mm(a, b, out):  # pragma: no cover - compiled
    """out (n, m) = a (n, k) b (k, m), each entry summed over k in order."""
    n, k = a.shape
    m = b.shape[1]
    for i in range(n):
        for j in range(m):
            s = 0.0
            for l in range(k):
                s += a[i, l] * b[l, j]
            out[i, j] = s


@njit(**_OPTS)
def _mm_batch(a, b, out):  # pragma: no cover - compiled
    for p in range(a.shape[0]):
        _mm(a[p], b[p], out[p])


@njit(**_OPTS)
def _mv(a, x, out):  # pragma: no cover - compiled
    n, k = a.shape
    for i in range(n):
        s = 0.0
        for l in range(k):
            s += a[i, l] * x[l]
        out[i] = s


@njit(**_OPTS)
def _dot(x, y):  # pragma: no cover - compiled
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * y[i]
    return s


@njit(**_OPTS)
def _lu_solve(a, b, work, out):  # pragma: no cover - compiled
    """Solve a (n, n) x = b (n, m) into out by Gaussian elimination with partial pivoting (the first largest
    pivot, as LAPACK's ``idamax``); ``work`` (n, n) is overwritten. Returns False for an exactly zero pivot."""
    n = a.shape[0]
    m = b.shape[1]
    for i in range(n):
        for j in range(n):
            work[i, j] = a[i, j]
        for j in range(m):
            out[i, j] = b[i, j]
    for c in range(n):
        p = c
        big = abs(work[c, c])
        for i in range(c + 1, n):
            v = abs(work[i, c])
            if v > big:
                big, p = v, i
        if big == 0.0:
            return False
        if p != c:
            for j in range(n):
                work[c, j], work[p, j] = work[p, j], work[c, j]
            for j in range(m):
                out[c, j], out[p, j] = out[p, j], out[c, j]
        piv = work[c, c]
        for i in range(c + 1, n):
            f = work[i, c] / piv
            if f != 0.0:
                for j in range(c + 1, n):
                    work[i, j] -= f * work[c, j]
                for j in range(m):
                    out[i, j] -= f * out[c, j]
    for c in range(n - 1, -1, -1):
        piv = work[c, c]
        for j in range(m):
            s = out[c, j]
            for l in range(c + 1, n):
                s -= work[c, l] * out[l, j]
            out[c, j] = s / piv
    return True


@njit(**_OPTS)
def _solve_batch(a, b, out):  # pragma: no cover - compiled
    """Every system of the stack; the index of the first singular one, or -1."""
    work = np.empty((a.shape[1], a.shape[2]))
    bad = -1
    for p in range(a.shape[0]):
        if not _lu_solve(a[p], b[p], work, out[p]) and bad < 0:
            bad = p
    return bad


@njit(**_OPTS)
def _jacobi_svd(a, v, sigma):  # pragma: no cover - compiled
    """One-sided Jacobi (Hestenes) on the columns of ``a`` (M, n), overwritten by ``U diag(sigma)``; ``v`` (n, n)
    receives the right-singular vectors as columns, ``sigma`` (n,) the singular values (unsorted). Returns the
    sweeps it took (0 if it did not converge in 60)."""
    m, n = a.shape
    for i in range(n):
        for j in range(n):
            v[i, j] = 1.0 if i == j else 0.0
    for sweep in range(1, 61):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(m):
                    alpha += a[i, p] * a[i, p]
                    beta += a[i, q] * a[i, q]
                    gamma += a[i, p] * a[i, q]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(m):
                    x, y = a[i, p], a[i, q]
                    a[i, p] = c * x - s * y
                    a[i, q] = s * x + c * y
                for i in range(n):
                    x, y = v[i, p], v[i, q]
                    v[i, p] = c * x - s * y
                    v[i, q] = s * x + c * y
        if not rotated:
            for j in range(n):
                s2 = 0.0
                for i in range(m):
                    s2 += a[i, j] * a[i, j]
                sigma[j] = math.sqrt(s2)
            return sweep
    return 0


@njit(**_OPTS)
def _lsim(a, b, c, d, u, x0, y):  # pragma: no cover - compiled
    """y[k] = c x + d u[k], then x = a x + b u[k], for a single-input single-output system; each sum in order."""
    n = a.shape[0]
    x = x0.copy()
    nx = np.empty(n)
    for k in range(u.shape[0]):
        s = 0.0
        for j in range(n):
            s += c[0, j] * x[j]
        y[k] = s + d[0, 0] * u[k]
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += a[i, j] * x[j]
            nx[i] = s + b[i, 0] * u[k]
        for i in range(n):
            x[i] = nx[i]


# ---------------------------------------------------------------------------------------------------- wrappers
def _real(x) -> np.ndarray:
    a = np.asarray(x)
    if a.dtype.kind == "c":
        raise ParameterError("vgt7sim.linalg works on real float64 arrays, got a complex one")
    return a if a.dtype == np.float64 else a.astype(np.float64)


def kernel_array(a: np.ndarray) -> np.ndarray:
    """``a`` as the project's numba kernels are called with it from Python: a writable C-ordered float64 array
    (else a copy). numba compiles a kernel again for each layout and read-only flag it meets (a transpose, a
    broadcast, a shared plan's rows): one form keeps a fresh install from compiling each kernel several times in
    every process."""
    if a.dtype == np.float64 and a.flags.writeable and a.flags.c_contiguous:
        return a
    return np.array(a, dtype=np.float64, order="C")


_c = kernel_array


def matmul(a, b) -> np.ndarray:
    """``a @ b`` with numpy's shapes (vectors, stacks broadcast), summed in index order."""
    a, b = _real(a), _real(b)
    if a.ndim == 0 or b.ndim == 0:
        raise ParameterError("matmul: an operand is a scalar (use *)")
    if a.ndim == 1 and b.ndim == 1:
        if a.shape != b.shape:
            raise ParameterError(f"matmul: shapes {a.shape} and {b.shape} do not align")
        return np.float64(_dot(_c(a), _c(b)))
    if a.ndim == 2 and b.ndim == 1:
        if a.shape[1] != b.shape[0]:
            raise ParameterError(f"matmul: shapes {a.shape} and {b.shape} do not align")
        out = np.empty(a.shape[0])
        _mv(_c(a), _c(b), out)
        return out
    va, vb = a.ndim == 1, b.ndim == 1
    a2 = a[None, :] if va else a
    b2 = b[:, None] if vb else b
    if a2.shape[-1] != b2.shape[-2]:
        raise ParameterError(f"matmul: shapes {a.shape} and {b.shape} do not align")
    if a2.ndim == 2 and b2.ndim == 2:
        out = np.empty((a2.shape[0], b2.shape[1]))
        _mm(_c(a2), _c(b2), out)
    else:
        batch = np.broadcast_shapes(a2.shape[:-2], b2.shape[:-2])
        aa = np.broadcast_to(a2, (*batch, *a2.shape[-2:])).reshape(-1, *a2.shape[-2:])
        bb = np.broadcast_to(b2, (*batch, *b2.shape[-2:])).reshape(-1, *b2.shape[-2:])
        out = np.empty((aa.shape[0], a2.shape[-2], b2.shape[-1]))
        _mm_batch(_c(aa), _c(bb), out)
        out = out.reshape(*batch, a2.shape[-2], b2.shape[-1])
    if va:
        out = out[..., 0, :]
    if vb:
        out = out[..., 0]
    return out


def dot(x, y) -> float:
    """The dot product of two vectors (n,), summed in index order."""
    x, y = _real(x), _real(y)
    if x.ndim != 1 or x.shape != y.shape:
        raise ParameterError(f"dot: two vectors of one length expected, got {x.shape} and {y.shape}")
    return float(_dot(_c(x), _c(y)))


def norm(x) -> float:
    """The 2-norm of a vector, or the Frobenius norm of an array (every entry, in C order)."""
    x = _c(np.ascontiguousarray(_real(x)).ravel())
    return math.sqrt(_dot(x, x))


def solve(a, b) -> np.ndarray:
    """``x`` with ``a x = b``: ``a`` (..., n, n), ``b`` (n,) or (..., n, k) (numpy's rules), by Gaussian
    elimination with partial pivoting.

    Raises:
        np.linalg.LinAlgError: a matrix of the stack is singular (an exactly zero pivot), as numpy says.
    """
    a, b = _real(a), _real(b)
    if a.ndim < 2 or a.shape[-1] != a.shape[-2]:
        raise LinAlgError(f"solve: a must be square (..., n, n), got {a.shape}")
    vec = b.ndim == 1
    b2 = b[:, None] if vec else b
    if b2.shape[-2] != a.shape[-1]:
        raise ParameterError(f"solve: b of shape {b.shape} does not fit a of shape {a.shape}")
    batch = np.broadcast_shapes(a.shape[:-2], b2.shape[:-2])
    aa = np.broadcast_to(a, (*batch, *a.shape[-2:])).reshape(-1, *a.shape[-2:])
    bb = np.broadcast_to(b2, (*batch, *b2.shape[-2:])).reshape(-1, *b2.shape[-2:])
    out = np.empty(bb.shape)
    if _solve_batch(_c(aa), _c(bb), out) >= 0:
        raise LinAlgError("Singular matrix")
    out = out.reshape(*batch, *b2.shape[-2:])
    return out[..., 0] if vec else out


def inv(a) -> np.ndarray:
    """The inverse of ``a`` (..., n, n)."""
    a = _real(a)
    return solve(a, np.broadcast_to(np.eye(a.shape[-1]), a.shape))


def step_to_bounds(x: np.ndarray, dx: np.ndarray, lo: np.ndarray, hi: np.ndarray, indices) -> tuple[float, int]:
    """The ratio test of an active-set step: ``(alpha, block)``, the longest ``alpha <= 1`` that keeps ``x + alpha
    dx`` within ``[lo, hi]`` on ``indices`` and the index whose bound it meets first (-1: the full step fits)."""
    alpha, block = 1.0, -1
    for i in indices:
        if dx[i] > 0 and x[i] + dx[i] > hi[i]:
            a = (hi[i] - x[i]) / dx[i]
        elif dx[i] < 0 and x[i] + dx[i] < lo[i]:
            a = (lo[i] - x[i]) / dx[i]
        else:
            continue
        if a < alpha:
            alpha, block = a, i
    return alpha, block


def matrix_power(a, k: int) -> np.ndarray:
    """``a`` (n, n) to the integer power ``k >= 0``, by repeated squaring (the identity for 0)."""
    a = _real(a)
    if int(k) != k or k < 0:
        raise ParameterError(f"matrix_power: k must be an integer >= 0, got {k!r}")
    out, base, k = np.eye(a.shape[0]), a, int(k)
    first = True
    while k:
        if k & 1:
            out = base.copy() if first else matmul(out, base)
            first = False
        k >>= 1
        if k:
            base = matmul(base, base)
    return out


def expm(a) -> np.ndarray:
    """The matrix exponential of ``a`` (n, n): scaling and squaring of an 18-term Taylor series, the scaled matrix's
    1-norm at most 1/2 (a truncation below 1e-22 of the scaled exponential)."""
    a = _real(a)
    n = a.shape[0]
    size = float(np.max(np.sum(np.abs(a), axis=0))) if n else 0.0
    if not math.isfinite(size):
        raise ParameterError("expm: the matrix is not finite")
    squarings = max(0, math.ceil(math.log2(size / 0.5))) if size > 0.5 else 0
    x = a / 2.0**squarings
    term, out = np.eye(n), np.eye(n)
    for i in range(1, 19):
        term = matmul(term, x) / i
        out = out + term
    for _ in range(squarings):
        out = matmul(out, out)
    return out


def right_singular(a) -> tuple[np.ndarray, np.ndarray]:
    """The singular values (n,), largest first, and the right-singular vectors as rows (n, n) of ``a`` (M, n), by
    one-sided Jacobi; each vector's largest entry (the first of equal ones) is positive.

    Raises:
        np.linalg.LinAlgError: the rotations do not converge (60 sweeps) or ``a`` is not finite.
    """
    work = np.array(_real(a), dtype=np.float64, order="C")
    if work.ndim != 2 or not np.isfinite(work).all():
        raise LinAlgError(f"right_singular: a finite (M, n) matrix expected, got shape {work.shape}")
    n = work.shape[1]
    v, sigma = np.empty((n, n)), np.empty(n)
    if not _jacobi_svd(work, v, sigma):
        raise LinAlgError("right_singular: the Jacobi rotations did not converge")
    order = np.argsort(-sigma, kind="stable")
    rows = v[:, order].T.copy()
    for r in rows:
        if r[int(np.argmax(np.abs(r)))] < 0:
            r *= -1.0
    return sigma[order], rows


def lsim(a, b, c, d, u, x0) -> np.ndarray:
    """The response ``y`` (N,) of the discrete single-input single-output system ``x+ = a x + b u``, ``y = c x + d
    u`` to the input ``u`` (N,) from the state ``x0`` (n,): ``a`` (n, n), ``b`` (n, 1), ``c`` (1, n), ``d`` (1, 1)."""
    a, b, c, d = (np.ascontiguousarray(_real(m)) for m in (a, b, c, d))
    u, x0 = np.ascontiguousarray(_real(u)), np.ascontiguousarray(_real(x0))
    n = a.shape[0]
    if a.shape != (n, n) or b.shape != (n, 1) or c.shape != (1, n) or d.shape != (1, 1) or x0.shape != (n,) \
            or u.ndim != 1:
        raise ParameterError(f"lsim: shapes a {a.shape}, b {b.shape}, c {c.shape}, d {d.shape}, u {u.shape}, x0 "
                             f"{x0.shape} are not one system's (a (n, n), b (n, 1), c (1, n), d (1, 1), u (N,), x0 (n,))")
    y = np.empty(u.shape[0])
    _lsim(a, b, c, d, u, x0, y)
    return y

