"""The shipped controllers by name, and users' own controllers loaded from ``FILE.py:Class`` or ``package.module:Class``.

A controller is named in a :class:`~vgt7sim.RunSpec`, on the command line (``--controller``) or in a study file by
one of :data:`CONTROLLERS`, by a reference to a class of the user's (``path/to/file.py:ClassName`` or
``package.module:ClassName``), or (from Python) by the class itself. Every one, shipped or the user's, is a class
that follows :class:`~vgt7sim.control.base.Controller`: it is built as ``cls(model, period, setup)``, declares its
``options`` and ``diagnostics``, and has ``reset()`` and ``step(observation) -> Action``.
"""

from __future__ import annotations

from collections.abc import Mapping

from vgt7sim.control.base import Diagnostic
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.dob import DisturbanceObserverControl
from vgt7sim.control.hdob import HardwareObserverControl
from vgt7sim.control.kf import TaskNoiseObserverControl
from vgt7sim.control.scm import SmoothSwitchingControl, SwitchingControl
from vgt7sim.errors import ControllerError, ParameterError, UnknownNameError
from vgt7sim.files import check_name
from vgt7sim.options import Option, resolve_options
from vgt7sim.plugins import check_signature, is_reference, load_class

#: The shipped controllers: name -> class.
SHIPPED: dict[str, type] = {
    "cfc": ComputedForceControl,
    "scm": SwitchingControl,
    "dob": DisturbanceObserverControl,
    "scm-smooth": SmoothSwitchingControl,
    "dob-hw": HardwareObserverControl,
    "dob-kf": TaskNoiseObserverControl,
}
CONTROLLERS = tuple(SHIPPED)
#: The constructor every controller has.
CONSTRUCTOR = "__init__(self, model, period, setup)"
#: The step every controller has.
STEP = "step(self, observation) -> Action"


def check_class(cls: object, label: str | None = None) -> type:
    """``cls`` if it follows the interface; else :class:`ControllerError` naming what does not fit.

    Checks: a class, with ``step`` and ``reset``, a constructor that takes ``(model, period, setup)`` and a
    ``step`` that takes ``(observation)``, ``diagnostics`` mapping names to :class:`Diagnostic` and ``options``
    mapping names to :class:`Option`.
    """
    label = label or getattr(cls, "__name__", repr(cls))
    if not isinstance(cls, type):
        raise ControllerError(f"controller {label} must be a class, got {type(cls).__name__}")
    missing = [m for m in ("step", "reset") if not callable(getattr(cls, m, None))]
    if missing:
        raise ControllerError(f"controller class {label} lacks the method(s) {', '.join(missing)} of the "
                              "interface (reset(), step(observation) -> Action)")
    check_signature(cls, (None, None, None), label=f"controller class {label}: its constructor ",
                    expected=CONSTRUCTOR, error=ControllerError)
    check_signature(cls.step, (None, None), label=f"controller class {label}: its step",  # type: ignore[attr-defined]
                    expected=STEP, error=ControllerError)
    check_signature(cls.reset, (None,), label=f"controller class {label}: its reset",  # type: ignore[attr-defined]
                    expected="reset(self)", error=ControllerError)
    diags = getattr(cls, "diagnostics", {})
    if not isinstance(diags, Mapping) or not all(isinstance(k, str) and isinstance(v, Diagnostic) for k, v in diags.items()):
        raise ControllerError(f"controller class {label}: diagnostics must map names to vgt7sim.Diagnostic")
    for key, d in diags.items():
        if not (isinstance(d.shape, tuple) and all(isinstance(n, int) and n >= 1 for n in d.shape)) or d.dtype not in (
                "float64", "int64", "bool"):
            raise ControllerError(f"controller class {label}: diagnostic {key!r} must have a shape of positive "
                                  f"integers and a dtype of float64, int64 or bool, got shape {d.shape!r}, "
                                  f"dtype {d.dtype!r}")
    opts = getattr(cls, "options", {})
    if not isinstance(opts, Mapping) or not all(isinstance(k, str) and isinstance(v, Option) for k, v in opts.items()):
        raise ControllerError(f"controller class {label}: options must map names to vgt7sim.Option")
    for key, o in opts.items():  # each default must be a value the option itself accepts
        try:
            o.convert(f"controller class {label}", key, o.default)
        except ParameterError as exc:
            raise ControllerError(f"{exc} (its declared default)") from None
    return cls


def controller_class(controller: str | type) -> type:
    """The class of a controller given by name, reference or class, checked against the interface.

    Raises:
        UnknownNameError: an unknown shipped name (the message lists them and the reference forms).
        ControllerError: a reference or class that does not follow the interface.
    """
    if isinstance(controller, type):
        return check_class(controller)
    if not isinstance(controller, str):
        raise ControllerError(f"controller must be a name, a FILE.py:Class reference or a class, got {controller!r}")
    if is_reference(controller):
        return check_class(load_class(controller, what="controller", error=ControllerError), controller)
    if controller not in SHIPPED:
        raise UnknownNameError("controller", controller, [*CONTROLLERS, "FILE.py:Class", "package.module:Class"])
    return SHIPPED[controller]


def controller_name(controller: str | type) -> str:
    """The short name of a controller for labels and tables (a class's ``name`` or its class name, lower case)."""
    if isinstance(controller, str) and not is_reference(controller):
        return controller
    cls = controller_class(controller)
    name = getattr(cls, "name", None) or cls.__name__
    if not isinstance(name, str):
        raise ControllerError(f"controller class {cls.__name__}: name must be a string, got {name!r}")
    return check_name("controller", name.lower(), error=ControllerError)


def check_options(controller: str | type, options: Mapping[str, object]) -> dict[str, object]:
    """The controller's options resolved (:func:`~vgt7sim.control.base.resolve_options`): a named error for an
    unknown or ill-typed one, before anything runs."""
    cls = controller_class(controller)
    return resolve_options(f"controller {controller_name(controller)}", getattr(cls, "options", {}), options)


def declares(controller: str | type, option: str) -> bool:
    """Whether the controller declares the option ``option``."""
    return option in getattr(controller_class(controller), "options", {})
