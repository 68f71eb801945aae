"""The shipped controllers by name, and users' own controllers loaded from ``FILE.py:Class`` or ``package.module:Class``.

A controller is named in a :class:`~vgt7sim.sim.loop.RunSpec`, on the command line (``--controller``) or in a
study file by one of :data:`CONTROLLERS`, by a reference to a class of the user's (``path/to/file.py:ClassName``
or ``package.module:ClassName``), or (from Python) by the class itself. The class follows
:class:`~vgt7sim.control.base.Controller`: it is built as ``cls(model, period, setup)`` and has ``reset()``
and ``step(observation) -> Action``.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path

from vgt7sim.control.base import Controller, Diagnostic, Setup
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.dob import DisturbanceObserverControl
from vgt7sim.control.scm import SmoothSwitchingControl, SwitchingControl
from vgt7sim.errors import ControllerError, UnknownNameError
from vgt7sim.model.dynamics import DynamicsModel

Factory = Callable[[DynamicsModel, float, Setup], Controller]

#: The shipped controllers: name -> factory ``(model, period, setup) -> controller``.
SHIPPED: dict[str, Factory] = {
    "cfc": ComputedForceControl.from_setup,
    "scm": SwitchingControl.from_setup,
    "dob": DisturbanceObserverControl.from_setup,
    "scm-smooth": SmoothSwitchingControl.from_setup,
}
CONTROLLERS = tuple(SHIPPED)


def is_reference(name: str) -> bool:
    """Whether ``name`` refers to a user's class (``FILE.py:Class`` or ``module:Class``) rather than a shipped name."""
    return isinstance(name, str) and ":" in name


def _load_module(where: str):
    if where.endswith(".py"):
        path = Path(where).expanduser().resolve()
        if not path.is_file():
            raise ControllerError(f"controller file {where!r} does not exist")
        key = "vgt7sim_user_" + hashlib.sha1(str(path).encode()).hexdigest()[:12]
        if key in sys.modules:
            return sys.modules[key]
        spec = importlib.util.spec_from_file_location(key, path)
        module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
        sys.modules[key] = module
        try:
            spec.loader.exec_module(module)  # type: ignore[union-attr]
        except Exception as exc:
            del sys.modules[key]
            raise ControllerError(f"controller file {where!r} failed to import: {type(exc).__name__}: {exc}") from exc
        return module
    try:
        return importlib.import_module(where)
    except ImportError as exc:
        raise ControllerError(f"controller module {where!r} cannot be imported: {exc}") from exc


def load_class(reference: str) -> type:
    """The class named by ``FILE.py:Class`` or ``package.module:Class``, checked against the interface.

    Raises:
        ControllerError: the file, module or class is missing, or the class lacks ``step``/``reset`` or
            declares malformed diagnostics.
    """
    where, _, cls_name = reference.rpartition(":")
    if not where or not cls_name:
        raise ControllerError(f"controller reference {reference!r} must look like path/to/file.py:ClassName "
                              "or package.module:ClassName")
    module = _load_module(where)
    cls = getattr(module, cls_name, None)
    if cls is None:
        found = sorted(n for n, v in vars(module).items() if isinstance(v, type) and not n.startswith("_"))
        raise ControllerError(f"{where!r} has no class {cls_name!r}; classes there: {', '.join(found) or 'none'}")
    check_class(cls, reference)
    return cls


def check_class(cls: type, label: str | None = None) -> None:
    """Raise :class:`ControllerError` unless ``cls`` has the methods and attributes of the interface."""
    label = label or getattr(cls, "__name__", repr(cls))
    if not isinstance(cls, type):
        raise ControllerError(f"controller {label} must be a class, got {type(cls).__name__}")
    missing = [m for m in ("step", "reset") if not callable(getattr(cls, m, None))]
    if missing:
        raise ControllerError(f"controller class {label} lacks the method(s) {', '.join(missing)} of the "
                              "interface (reset(), step(observation) -> Action)")
    diags = getattr(cls, "diagnostics", {})
    if not isinstance(diags, dict) or not all(isinstance(k, str) and isinstance(v, Diagnostic) for k, v in diags.items()):
        raise ControllerError(f"controller class {label}: diagnostics must map names to vgt7sim.control.base.Diagnostic")


def controller_name(controller: str | type) -> str:
    """The short name of a controller for labels and tables (a class's ``name`` or its class name, lower case)."""
    if isinstance(controller, str) and not is_reference(controller):
        return controller
    cls = load_class(controller) if isinstance(controller, str) else controller
    return str(getattr(cls, "name", None) or cls.__name__).lower()


def factory(controller: str | type) -> Factory:
    """The factory of a controller given by name, reference or class.

    Raises:
        UnknownNameError: an unknown shipped name (the message lists them and the reference forms).
        ControllerError: a reference or class that does not follow the interface.
    """
    if isinstance(controller, type):
        check_class(controller)
        return controller  # type: ignore[return-value]
    if not isinstance(controller, str):
        raise ControllerError(f"controller must be a name, a FILE.py:Class reference or a class, got {controller!r}")
    if is_reference(controller):
        return load_class(controller)  # type: ignore[return-value]
    if controller not in SHIPPED:
        raise UnknownNameError("controller", controller, [*CONTROLLERS, "FILE.py:Class", "package.module:Class"])
    return SHIPPED[controller]
