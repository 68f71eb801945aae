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


def _unary(ufunc, fn, name: str, doc: str):
    def f(x):
        return _scalar(fn, float(x)) if isinstance(x, _SCALARS) else ufunc(x)

    f.__name__ = f.__qualname__ = name
    f.__doc__ = doc
    return f


def _binary(ufunc, fn, name: str, doc: str):
    def f(x, y):
        return _scalar(fn, float(x), float(y)) if isinstance(x, _SCALARS) and isinstance(y, _SCALARS) else ufunc(x, y)

    f.__name__ = f.__qualname__ = name
    f.__doc__ = doc
    return f


arccos = _unary(_acos, math.acos, "arccos", "``arccos`` [rad] (NaN outside [-1, 1]).")
arcsin = _unary(_asin, math.asin, "arcsin", "``arcsin`` [rad] (NaN outside [-1, 1]).")
exp = _unary(_exp, math.exp, "exp", "``exp``.")
log = _unary(_log, math.log, "log", "The natural logarithm (``-inf`` at 0, NaN below).")
tanh = _unary(_tanh, math.tanh, "tanh", "``tanh``.")
arctan2 = _binary(_atan2, math.atan2, "arctan2", "``arctan2(y, x)`` [rad], broadcast as numpy's.")
power = _binary(_pow, math.pow, "power", "``x ** p``, broadcast as numpy's (numpy's array ``**`` beyond a square, a "
                "square root or a reciprocal is its dispatched ``power``; a Python float's ``**`` is libm's already).")
