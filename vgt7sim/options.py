"""Typed options: what a controller, a task or a hardware part declares that a user may set (``RunSpec``'s
``controller_options``, a hardware file's keys), each checked once with a message that names the value."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from vgt7sim.errors import ParameterError

__all__ = ["Option", "declared_options", "option", "resolve_options", "within"]


@dataclass(frozen=True)
class Option:
    """An option a controller declares: what ``RunSpec.controller_options`` (or ``Setup.options``) may set.

    Attributes:
        default: its value when not given.
        types: the accepted types (an int is accepted where a float is, a bool never is where a number is).
        unit: its unit, for the messages and the docs.
        doc: what it does.
        choices: the accepted values, if only some are.
        nullable: None is accepted too.
        check: a further test of the value, returning a message when it fails (None when it passes).
    """

    default: object
    types: tuple[type, ...]
    unit: str = ""
    doc: str = ""
    choices: tuple | None = None
    nullable: bool = False
    check: Callable[[object], str | None] | None = None

    def describe(self) -> str:
        kinds = " or ".join(t.__name__ for t in self.types) + (" or None" if self.nullable else "")
        return kinds + (f" [{self.unit}]" if self.unit else "")

    def convert(self, owner: str, name: str, value: object) -> object:
        """``value`` checked (and an int taken as a float where a float is asked)."""
        from_int = float in self.types and isinstance(value, int | np.integer) and not isinstance(value, bool)
        if value is None and self.nullable:
            return None
        if from_int:
            value = float(value)
        numeric = any(t in (int, float) for t in self.types)
        if not isinstance(value, self.types) or (numeric and bool not in self.types and isinstance(value, bool)):
            raise ParameterError(f"{owner}: option {name} must be {self.describe()}, got {value!r} "
                                 f"({type(value).__name__})")
        if isinstance(value, float) and not math.isfinite(value):
            raise ParameterError(f"{owner}: option {name} must be finite, got {value!r}")
        if self.choices is not None and value not in self.choices:
            raise ParameterError(f"{owner}: option {name} = {value!r} is not one of {', '.join(map(str, self.choices))}")
        if self.check is not None:
            message = self.check(value)
            if message:
                raise ParameterError(f"{owner}: option {name} {message}, got {value!r}")
        return value


def resolve_options(owner: str, declared: Mapping[str, Option], given: Mapping[str, object]) -> dict[str, object]:
    """Every declared option's value: the given ones checked, the others at their defaults.

    Args:
        owner: who declares them (``controller scm``), for the messages.
        declared: name -> :class:`Option`.
        given: the options set.

    Raises:
        ParameterError: an unknown option (listing the valid ones with their types) or an ill-typed value.
    """
    if not isinstance(given, Mapping):
        raise ParameterError(f"{owner}: options must be a mapping of names to values, got {given!r}")
    unknown = sorted(set(given) - set(declared))
    if unknown:
        valid = ", ".join(f"{k} ({o.describe()})" for k, o in declared.items()) or "none (it declares no options)"
        raise ParameterError(f"{owner} has no option {unknown[0]!r}; valid: {valid}")
    return {k: o.convert(owner, k, given[k]) if k in given else o.default for k, o in declared.items()}


def within(low: float, high: float) -> Callable[[object], str | None]:
    """An :class:`Option`'s ``check``: ``low <= x <= high``."""
    return lambda x: None if low <= x <= high else f"must be in [{low:g}, {high:g}]"


def option(default: object, unit: str = "", doc: str = "", *, types: tuple[type, ...] | None = None,
           check: Callable[[object], str | None] | None = None, choices: tuple | None = None):
    """A dataclass field that is also an :class:`Option`: a part (or any class read by :func:`declared_options`)
    declares a setting once, as ``bandwidth_hz: float = option(500.0, "Hz", "the loop's bandwidth", check=...)``;
    its type is the default's unless ``types`` says."""
    kinds = types if types is not None else ((float,) if isinstance(default, float) else (type(default),))
    spec = Option(default, kinds, unit, doc, choices=choices, check=check)
    return dataclasses.field(default=default, metadata={"option": spec})


def declared_options(cls: type) -> dict[str, Option]:
    """The options a class declares: its ``options`` mapping, and every dataclass field made by :func:`option`."""
    out = dict(getattr(cls, "options", None) or {})
    if dataclasses.is_dataclass(cls):
        for f in dataclasses.fields(cls):
            if "option" in f.metadata:
                out.setdefault(f.name, f.metadata["option"])
    return out

