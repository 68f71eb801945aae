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

Each takes what numpy's does: a Python or numpy float goes through Python's ``math`` (the same C library), an array
through a numpy ufunc compiled by ``numba.vectorize`` (numpy's shapes and broadcasting); complex input is refused
(numpy's complex ``exp`` calls libm's ``sin`` and ``cos`` already). Outside a domain they answer as numpy's do (NaN,
``-inf`` for ``log(0)``, ``inf`` on overflow).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["arccos", "arcsin", "arctan2", "exp", "log", "power", "tanh"]

_UNARY = ["float64(float64)"]
_BINARY = ["float64(float64, float64)"]


@numba.vectorize(_UNARY, cache=True)
def _acos(x):  # pragma: no cover - compiled
    return math.acos(x)


@numba.vectorize(_UNARY, cache=True)
def _asin(x):  # pragma: no cover - compiled
    return math.asin(x)


@numba.vectorize(_UNARY, cache=True)
def _exp(x):  # pragma: no cover - compiled
    return math.exp(x)


@numba.vectorize(_UNARY, cache=True)
def _log(x):  # pragma: no cover - compiled
    return math.log(x)


@numba.vectorize(_UNARY, cache=True)
def _tanh(x):  # pragma: no cover - compiled
    return math.tanh(x)


@numba.vectorize(_BINARY, cache=True)
def _atan2(y, x):  # pragma: no cover - compiled
    return math.atan2(y, x)


@numba.vectorize(_BINARY, cache=True)
def _pow(x, p):  # pragma: no cover - compiled
    return math.pow(x, p)


_SCALARS = (float, int, np.floating, np.integer)


def _scalar(fn, *args) -> float:
    """Python's math function (the C library's), with numpy's answer where math raises: NaN outside the domain,
    ``-inf`` for ``log(0)``, ``inf`` on overflow."""
    try:
        return fn(*args)
    except ValueError:
        return -math.inf if fn is math.log and args[0] == 0.0 else math.nan
    except OverflowError:
        return math.inf


def arccos(x):
    """``arccos`` [rad] (NaN outside [-1, 1])."""
    return _scalar(math.acos, float(x)) if isinstance(x, _SCALARS) else _acos(x)


def arcsin(x):
    """``arcsin`` [rad] (NaN outside [-1, 1])."""
    return _scalar(math.asin, float(x)) if isinstance(x, _SCALARS) else _asin(x)


def exp(x):
    """``exp``."""
    return _scalar(math.exp, float(x)) if isinstance(x, _SCALARS) else _exp(x)


def log(x):
    """The natural logarithm (``-inf`` at 0, NaN below)."""
    return _scalar(math.log, float(x)) if isinstance(x, _SCALARS) else _log(x)


def tanh(x):
    """``tanh``."""
    return _scalar(math.tanh, float(x)) if isinstance(x, _SCALARS) else _tanh(x)


def arctan2(y, x):
    """``arctan2(y, x)`` [rad], broadcast as numpy's."""
    if isinstance(y, _SCALARS) and isinstance(x, _SCALARS):
        return _scalar(math.atan2, float(y), float(x))
    return _atan2(y, x)


def power(x, p):
    """``x ** p``, broadcast as numpy's (numpy's array ``**`` beyond a square, a square root or a reciprocal is its
    dispatched ``power``; a Python float's ``**`` is libm's already)."""
    if isinstance(x, _SCALARS) and isinstance(p, _SCALARS):
        return _scalar(math.pow, float(x), float(p))
    return _pow(x, p)
