"""What several subcommands share: the numba kernels warmed up, the plant's settings, controller options from
the command line, the stability warnings before a run, and help texts built from the registries."""

from __future__ import annotations

import argparse
import sys

from vgt7sim.errors import ParameterError, status


def warm_up(*, background: bool = False) -> None:
    """Compile (first run) or load the numba kernels before any work, saying so when it is a compile (with
    ``background``, the compiled period's kernel in another process, beside the planning: the caller's runs wait
    for it, :func:`vgt7sim.sim.rollout.wait_compiled`)."""
    from vgt7sim.kernels import warm_up as load

    seconds = load(notify=status, background=background)
    if seconds > 1.0:
        status(f"kernels ready in {seconds:.0f} s")


def settings_from(args: argparse.Namespace):
    from vgt7sim.sim.settings import PlantSettings

    s = PlantSettings()
    if getattr(args, "timestep", None) is not None:
        s = s.replace(timestep=args.timestep, eq_timeconst=2 * args.timestep)
    return s


#: The command line's flags that set a controller option: flag (its argparse name) -> option. A flag, like each
#: ``--option NAME=VALUE``, applies to every run whose controller declares the option; it is an error when none does.
OPTION_FLAGS = {"ga_latency": "latency", "ga_horizon": "horizon"}


def option_value(text: str) -> tuple[str, object]:
    """``NAME=VALUE`` of ``--option``, the value read as a TOML value (``8``, ``2.5``, ``true``, ``"text"``; a bare
    word is a string)."""
    from vgt7sim.files import toml_value

    name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or not name.isidentifier():
        raise ParameterError(f"--option {text!r} must look like NAME=VALUE (e.g. --option bandwidth_hz=50)")
    return name, toml_value(raw)


def with_options(specs: list, args: argparse.Namespace) -> list:
    """The runs with the controller options the command line gives (:data:`OPTION_FLAGS`, ``--option``) set on the
    controllers that declare them."""
    from vgt7sim.sim.spec import with_options

    given = [(f"--{flag.replace('_', '-')}", option, getattr(args, flag)) for flag, option in OPTION_FLAGS.items()
             if getattr(args, flag, None) is not None]
    given += [(f"--option {text}", *option_value(text)) for text in getattr(args, "option", None) or ()]
    return with_options(specs, given)


def warn_unstable(specs: list) -> None:
    """One line before the runs for each controller and hardware that the linear analysis calls unstable."""
    from vgt7sim.analysis.report import unstable_warnings

    for line in unstable_warnings(specs):
        print(line, file=sys.stderr, flush=True)


def profile_names() -> list[str]:
    """The shipped hardware profiles' names, in their order (for the help texts)."""
    from vgt7sim.hardware.files import PROFILES

    return list(PROFILES)


def controller_names() -> list[str]:
    """The shipped controllers' names (for the help texts)."""
    from vgt7sim.control.registry import CONTROLLERS

    return list(CONTROLLERS)


def hardware_help(what: str = "the hardware between plant and controller") -> str:
    """``--hardware``'s help: the shipped profiles by name, from their registry."""
    return f"{what}: {', '.join(profile_names())}, or a .toml hardware file (default ideal)"
