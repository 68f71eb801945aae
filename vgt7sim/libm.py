"""Elementwise functions whose bits are the C library's: the same on every x86-64 CPU with AVX2 and FMA.

numpy dispatches its float64 ``exp``, ``log``, ``arccos``, ``arcsin``, ``arctan2``, ``power`` (an array's ``x**3``),
``tan``, ``tanh`` and others to
SIMD loops chosen at import for the CPU it finds (x86-64-v2, v3 with AVX2, v4 with AVX-512), and those loops round
differently: on this project's AVX-512 machine, masking numpy's AVX-512 loops
(``NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"``, what a CPU without AVX-512 runs) changed the bits of every
run, the plan first (its closed-form kinematics: ``arccos``, ``arctan2``). A quantised run then follows another
trajectory. The functions here call glibc's libm one element at a time from compiled loops (numba, ``fastmath``
off, no vector library): glibc picks one code for every CPU with FMA, so the same bits on any of them (tested under
numpy's masks by ``tests/test_bits.py``). Below AVX2 and FMA, glibc's own choice changes (docs/validation.md).

Each takes and returns what numpy's does for real input (a float for a scalar, an array of the broadcast shape
otherwise); complex input is refused (numpy's complex ``exp`` calls libm's ``sin`` and ``cos`` already).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vgt7sim.errors import ParameterError

__all__ = ["arccos", "arcsin", "arctan2", "exp", "log", "power", "tanh"]

_OPTS = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_OPTS)
def _acos(x, out):  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        v = x[i]
        out[i] = math.acos(v) if -1.0 <= v <= 1.0 else np.nan  # numpy's NaN outside [-1, 1] (math raises)


@njit(**_OPTS)
def _asin(x, out):  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        v = x[i]
        out[i] = math.asin(v) if -1.0 <= v <= 1.0 else np.nan


@njit(**_OPTS)
def _atan2(y, x, out):  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        out[i] = math.atan2(y[i], x[i])


@njit(**_OPTS)
def _exp(x, out):  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        out[i] = math.exp(x[i])


@njit(**_OPTS)
def _log(x, out):  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        v = x[i]
        if v > 0.0:
            out[i] = math.log(v)
        elif v == 0.0:
            out[i] = -np.inf
        else:
            out[i] = np.nan  # a negative number or NaN, as numpy


@njit(**_OPTS)
def _tanh(x, out):  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        out[i] = math.tanh(x[i])


@njit(**_OPTS)
def _pow(x, p, out):  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        out[i] = math.pow(x[i], p[i])


def _real(x) -> np.ndarray:
    a = np.asarray(x)
    if a.dtype.kind == "c":
        raise ParameterError("vgt7sim.libm works on real numbers, got a complex array")
    return a.astype(np.float64, copy=False)


def _flat(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).reshape(-1)


def _unary(kernel, x):
    a = _real(x)
    out = np.empty(a.size)
    kernel(_flat(a), out)
    return float(out[0]) if a.ndim == 0 else out.reshape(a.shape)


def arccos(x):
    """``arccos`` [rad] (NaN outside [-1, 1], as numpy's)."""
    return _unary(_acos, x)


def arcsin(x):
    """``arcsin`` [rad] (NaN outside [-1, 1])."""
    return _unary(_asin, x)


def exp(x):
    """``exp``."""
    return _unary(_exp, x)


def log(x):
    """The natural logarithm (``-inf`` at 0, NaN below, as numpy's)."""
    return _unary(_log, x)


def tanh(x):
    """``tanh``."""
    return _unary(_tanh, x)


def arctan2(y, x):
    """``arctan2(y, x)`` [rad], broadcast as numpy's."""
    b, a = (np.array(v, order="C") for v in np.broadcast_arrays(_real(y), _real(x)))  # copies: writable, contiguous
    out = np.empty(a.size)
    _atan2(_flat(b), _flat(a), out)
    return float(out[0]) if a.ndim == 0 else out.reshape(a.shape)


def power(x, p):
    """``x ** p`` elementwise, broadcast as numpy's (numpy's array ``**`` beyond a square, a square root or a
    reciprocal is its dispatched ``power``; a Python float's ``**`` is libm's already)."""
    b, a = (np.array(v, order="C") for v in np.broadcast_arrays(_real(x), _real(p)))
    out = np.empty(b.size)
    _pow(_flat(b), _flat(a), out)
    return float(out[0]) if b.ndim == 0 else out.reshape(b.shape)
