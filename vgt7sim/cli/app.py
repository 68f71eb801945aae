"""The ``vgt7sim`` command: its parser, built from the subcommands' modules (:data:`COMMANDS`), and its one-line
errors and exit codes (:func:`main`)."""

# Each subcommand imports what it needs inside its function, on purpose (not to hide a cycle): `vgt7sim --help` or
# `vgt7sim mismatch --list-factors` should not pay for MuJoCo, matplotlib, scipy and Dask (the import test counts them).

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Sequence

from vgt7sim import gl
from vgt7sim.errors import Interrupts, Terminated, Vgt7Error, Vgt7Warning, stopped_by


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (the usage is one ``--help`` away), like every other error of the CLI."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


#: The subcommands, in the order ``vgt7sim --help`` lists them: each a module of this package (``vgt7sim.cli.run``
#: ...) with ``register(sub)``, which adds its parser with ``func`` its command. A new subcommand is one module and
#: its name here.
COMMANDS = ("analyze", "info", "mjcf", "crosscheck", "run", "identify", "calibrate", "view", "export", "render",
            "mismatch")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="vgt7sim", description="Simulator of the VGT-7 hybrid redundant manipulator.")
    ap.add_argument("--debug", action="store_true",
                    help="show the traceback of an error instead of one line (or set VGT7SIM_DEBUG=1)")
    sub = ap.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"vgt7sim.cli.{name}").register(sub)
    return ap


def debug_requested(flag: bool = False) -> bool:
    """``--debug``, or ``VGT7SIM_DEBUG`` set to 1, true, yes or on (0, false, no, off and empty leave it off)."""
    value = os.environ.get("VGT7SIM_DEBUG", "").strip().lower()
    if value not in ("", "0", "false", "no", "off", "1", "true", "yes", "on"):
        print(f"vgt7sim: note: VGT7SIM_DEBUG={value!r} is not one of 1, true, yes, on, 0, false, no, off; taken as off",
              file=sys.stderr)
    return flag or value in ("1", "true", "yes", "on")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A vgt7sim warning as one line on stderr (``vgt7sim: warning: ...``); others as Python shows them."""
    if issubclass(category, Vgt7Warning):
        print(f"vgt7sim: warning: {message}", file=sys.stderr if file is None else file)
    else:
        _PYTHON_SHOW(message, category, filename, lineno, file, line)


_PYTHON_SHOW = warnings.showwarning


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vgt7sim`` console script.

    Every expected failure (a vgt7sim error: bad input, an unreachable path, a diverging simulation, a damaged
    input file, a user's controller or task that raised; an OS error on a path the user gave) ends in one line on
    stderr and exit code 2. Ctrl-C ends it with one line and exit code 130, SIGTERM with exit code 143, the worker
    processes gone and nothing half-written. ``--debug`` (or ``VGT7SIM_DEBUG=1``) shows the traceback instead; an
    unexpected error always shows its own.
    """
    args = build_parser().parse_args(argv)
    debug = debug_requested(args.debug)
    warnings.showwarning = _show_warning
    bad_gl = gl.check()
    if bad_gl:  # MuJoCo itself would refuse it with a traceback at its first import
        print(f"vgt7sim: error: {bad_gl}", file=sys.stderr)
        return 2
    import signal
    import threading

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, Terminated.raise_it) if main_thread else None
    previous_int = signal.signal(signal.SIGINT, Interrupts.handler) if main_thread else None
    Interrupts.clear()
    try:
        code = int(args.func(args) or 0)
        return Interrupts.check() or code  # a Ctrl-C swallowed on the way (in a compiled library's callback) counts
    except (Vgt7Error, OSError) as exc:
        if debug:
            raise
        print(f"vgt7sim: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except BaseException as exc:
        how = stopped_by(exc)
        if how is None or debug:
            raise
        print(f"vgt7sim: {how}", file=sys.stderr)
        return 130 if how == "interrupted" else 143
    finally:
        Interrupts.clear()
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and not isinstance(exc, Vgt7Error):
        where = f": {exc.filename}" if exc.filename else ""
        return f"{exc.strerror or type(exc).__name__}{where}"
    return " ".join(str(exc).split())
