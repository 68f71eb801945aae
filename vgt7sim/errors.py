"""Exceptions of vgt7sim: one root, :class:`Vgt7Error`, and a class per kind of failure.

Every message names the offending value and what was expected.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable

import numpy as np


class Vgt7Error(Exception):
    """Root of every error raised on purpose by vgt7sim.

    Every one pickles and crosses a process boundary intact (a worker's error is the same one line in the parent):
    a subclass whose constructor takes other arguments than the message keeps them in ``_init`` for
    :meth:`__reduce__`.
    """

    _init: tuple = ()
    _init_kw: dict | None = None

    def __reduce__(self):
        if self._init or self._init_kw:
            return (_rebuild, (type(self), self._init, self._init_kw or {}))
        return (type(self), self.args)


class Vgt7Warning(UserWarning):
    """A run or an analysis that goes ahead with something the user should know (a plant step too coarse for a
    part's dynamics, a plan beyond the hardware): one line, naming the value and the fix. The command line prints it
    as ``vgt7sim: warning: ...``; from Python, :mod:`warnings` filters it like any other."""


class ParameterError(Vgt7Error, ValueError):
    """A parameter, gain or setting has an invalid value (non-finite, negative, wrong shape)."""


class LinAlgError(Vgt7Error, np.linalg.LinAlgError):
    """A matrix that :mod:`vgt7sim.linalg` cannot factor or decompose (singular, not finite, not converged); it is a
    :class:`numpy.linalg.LinAlgError` too, so code that catches numpy's catches it."""


class UnknownNameError(Vgt7Error, KeyError):
    """A name (case, controller, factor, camera, body set ...) is not one of the valid ones."""

    def __init__(self, kind: str, name: object, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = tuple(valid)
        self._init = (kind, name, self.valid)
        super().__init__(f"unknown {kind} {name!r}; valid: {', '.join(map(str, self.valid))}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class JointLimitError(Vgt7Error, ValueError):
    """An actuated coordinate lies outside its joint limits."""

    def __init__(self, joint: str, value: float, lower: float, upper: float) -> None:
        self.joint, self.value, self.lower, self.upper = joint, value, lower, upper
        self._init = (joint, value, lower, upper)
        super().__init__(f"joint {joint} = {value:.9g} is outside its limits [{lower:.9g}, {upper:.9g}]")


class AssemblyError(Vgt7Error, ValueError):
    """A leg triple cannot be assembled: one of the module's triangles does not exist."""


class UnreachableError(Vgt7Error, ValueError):
    """A tip position cannot be reached within the joint limits."""


class DivergenceError(Vgt7Error, RuntimeError):
    """A simulation diverged (non-finite state or a MuJoCo instability warning)."""

    def __init__(self, message: str, *, time: float) -> None:
        self.time = time
        self._init, self._init_kw = (message,), {"time": time}
        super().__init__(f"simulation diverged at t = {time:.6f} s: {message}")


class StudyFileError(Vgt7Error, ValueError):
    """A study description (TOML file or command line) is malformed."""


class PathFileError(Vgt7Error, ValueError):
    """A tip path read from a user's file (CSV or TOML) is malformed, or its velocity jumps."""


class TaskFileError(Vgt7Error, ValueError):
    """A task file (TOML) is unreadable or malformed."""


class TaskError(Vgt7Error, RuntimeError):
    """A task's own code raised, or its force model returned something other than a finite force (3,) [N]."""


class HardwareFileError(Vgt7Error, ValueError):
    """A hardware file (TOML) is unreadable or malformed."""


class FeasibilityError(Vgt7Error, ValueError):
    """A plan asks more of its drives than the hardware gives (``--strict``); the message names where and the fix."""


class HardwareError(Vgt7Error, RuntimeError):
    """A hardware part's own code raised, or it returned something other than what its role returns."""


class ControllerError(Vgt7Error, ValueError):
    """A user's controller cannot be loaded, does not follow the interface, or returned a malformed action."""


class RunDirectoryError(Vgt7Error, ValueError):
    """A run directory is missing a file, holds a damaged one, or was written in another format version."""


class OutputPathError(Vgt7Error, ValueError):
    """An output path cannot be written (a file where a directory is expected, no permission, a wrong suffix)."""


class CalibrationError(Vgt7Error, ValueError):
    """A calibration cannot be done or means nothing: too few poses for the parameters, a pose out of reach, a
    tracker too noisy for the poses (the condition number says so), a calibrated parameter file of another format."""


class ViewerError(Vgt7Error, RuntimeError):
    """MuJoCo's interactive viewer cannot open: no display, or an offscreen-only GL back end."""


class RenderError(Vgt7Error, RuntimeError):
    """Offscreen rendering is not possible (no working GL back end, no ffmpeg)."""


def interruption(exc: BaseException) -> BaseException | None:
    """The Ctrl-C (KeyboardInterrupt) or other signal-raised BaseException (not an Exception, not SystemExit) that
    ``exc`` is or was raised while handling, or None. A signal that arrives inside compiled code surfaces as a
    SystemError of the call it interrupted, with the KeyboardInterrupt as its context: user code wrappers re-raise
    the interruption instead of reporting the SystemError as the code's fault."""
    for _ in range(8):
        if exc is None:
            return None
        if not isinstance(exc, Exception | SystemExit):
            return exc
        exc = exc.__cause__ or exc.__context__
    return None


class Interrupts:
    """Ctrl-C as the command line sees it: :meth:`handler` (its SIGINT handler) raises KeyboardInterrupt and also
    remembers it, so that an interrupt raised where it is swallowed (inside a compiled library's callback, which
    prints "Exception ignored" and carries on) still ends the command: :meth:`check` raises it again at the next
    progress line and before any result is written."""

    seen = False

    @classmethod
    def handler(cls, signum, frame) -> None:
        cls.seen = True
        raise KeyboardInterrupt

    @classmethod
    def check(cls) -> None:
        """Raise KeyboardInterrupt if Ctrl-C came since :meth:`clear` (and was swallowed)."""
        if cls.seen:
            raise KeyboardInterrupt

    @classmethod
    def clear(cls) -> None:
        cls.seen = False


def status(msg: str) -> None:
    """A command's status line on stderr, after honouring a Ctrl-C that a compiled library swallowed
    (:meth:`Interrupts.check`): the progress callback of every long command."""
    Interrupts.check()
    print(msg, file=sys.stderr, flush=True)


class Terminated(BaseException):
    """SIGTERM reached the command (raised in the main thread by its handler, like KeyboardInterrupt for SIGINT)."""

    @staticmethod
    def raise_it(signum, frame) -> None:
        """A SIGTERM handler: raise :class:`Terminated` in the main thread."""
        raise Terminated


def stopped_by(exc: BaseException) -> str | None:
    """``interrupted`` or ``terminated`` when ``exc`` is, or was raised while handling, Ctrl-C or SIGTERM (a signal
    that arrives inside compiled code can surface as the SystemError of the call it interrupted)."""
    stop = interruption(exc)
    if isinstance(stop, KeyboardInterrupt):
        return "interrupted"
    if isinstance(stop, Terminated):
        return "terminated"
    return None


class guarded:
    """Users' code held at arm's length: inside the block, an exception that is not a vgt7sim error (SystemExit
    included) becomes one line of ``error``, ``"{who()} raised {Type}{where()}: {message}"``, chained to it for
    ``--debug``; a vgt7sim error passes as it is, and Ctrl-C or SIGTERM (:func:`interruption`) is re-raised.

    Args:
        error: the vgt7sim error to raise.
        who: names the code, evaluated only on a failure (``lambda: f"controller {name}"``).
        where: where it was, the same way (``lambda: f" at t = {t:.6f} s"``; nothing if None).
    """

    __slots__ = ("error", "where", "who")

    def __init__(self, error: type[Vgt7Error], who: Callable[[], str], where: Callable[[], str] | None = None) -> None:
        self.error, self.who, self.where = error, who, where

    def __enter__(self) -> None:
        return None

    def __exit__(self, kind, exc, tb) -> bool:
        if exc is None or isinstance(exc, Vgt7Error) or not isinstance(exc, Exception | SystemExit):
            return False
        stop = interruption(exc)
        if stop is not None:
            raise stop from None
        where = self.where() if self.where is not None else ""
        raise self.error(f"{self.who()} raised {type(exc).__name__}{where}: {exc}") from exc


def _rebuild(cls: type, args: tuple, kwargs: dict) -> Vgt7Error:
    """Unpickle an error whose constructor takes more than its message (:meth:`Vgt7Error.__reduce__`)."""
    return cls(*args, **kwargs)


def check_finite_array(name: str, value: object, shape: tuple[int, ...] | None = None):
    """Return ``value`` as a float array, or raise :class:`ParameterError` naming it.

    Args:
        name: what the value is called in the message.
        value: anything ``numpy.asarray`` accepts.
        shape: the required shape, or None for any.
    """
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in "iufO":  # complex, boolean or text: a cast would drop or guess
            raise TypeError(raw.dtype)
        arr = raw.astype(float, copy=False)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be real numbers, got {value!r}") from exc
    if shape is not None and arr.shape != shape:
        raise ParameterError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ParameterError(f"{name} must be finite, got {arr[tuple(bad)]!r} at index {tuple(int(i) for i in bad)}")
    return arr


def check_fields(kind: str, changes: Iterable[str], valid: Iterable[str]) -> None:
    """Raise :class:`ParameterError` for a field name that is not one of ``valid``, listing them."""
    valid = tuple(valid)
    bad = sorted(set(changes) - set(valid))
    if bad:
        raise ParameterError(f"{kind} has no field {bad[0]!r}; valid: {', '.join(valid)}")


def check_seed(seed: object, name: str = "seed") -> int:
    """``seed`` as an int, or :class:`ParameterError` unless it is a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"{name} must be a non-negative integer, got {seed!r}")
    return int(seed)
