"""Users' own parts, loaded from ``path/to/file.py:ClassName`` or ``package.module:ClassName``: the one loader of
users' controllers, tasks and hardware (each part's registry checks the class against its own interface)."""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from pathlib import Path

from vgt7sim.errors import Vgt7Error


def is_reference(name: object) -> bool:
    """Whether ``name`` refers to a user's class (``FILE.py:Class`` or ``module:Class``) rather than a shipped name."""
    return isinstance(name, str) and ":" in name and not name.lower().endswith((".toml", ".csv"))


def _load_module(where: str, what: str, error: type[Vgt7Error]):
    if not where.endswith(".py") and ("/" in where or "\\" in where):  # a path, but not to a Python file
        raise error(f"{what} file {where!r} must be a Python file (.py), as in path/to/file.py:ClassName")
    if where.endswith(".py"):
        path = Path(where).expanduser().resolve()
        if not path.is_file():
            raise error(f"{what} file {where!r} does not exist")
        key = "vgt7sim_user_" + hashlib.sha1(str(path).encode()).hexdigest()[:12]
        if key in sys.modules:
            return sys.modules[key]
        spec = importlib.util.spec_from_file_location(key, path)
        module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
        sys.modules[key] = module
        folder = str(path.parent)
        added = folder not in sys.path
        if added:  # the modules beside the file import while it loads (here and in every worker that loads it)
            sys.path.insert(0, folder)
        try:
            spec.loader.exec_module(module)  # type: ignore[union-attr]
        except BaseException as exc:
            del sys.modules[key]
            if isinstance(exc, KeyboardInterrupt):
                raise
            raise error(f"{what} file {where!r} failed to import: {type(exc).__name__}: {exc}") from None
        finally:
            if added and folder in sys.path:
                sys.path.remove(folder)
        return module
    try:
        return importlib.import_module(where)
    except Exception as exc:  # noqa: BLE001 - ImportError, or whatever the user's module raises at import
        raise error(f"{what} module {where!r} cannot be imported: {type(exc).__name__}: {exc}") from None


def load_class(reference: str, *, what: str, error: type[Vgt7Error]) -> type:
    """The class named by ``FILE.py:Class`` or ``package.module:Class``.

    Args:
        reference: the reference.
        what: what the class is (``controller``, ``task``), for the messages.
        error: the exception class of the part's kind.

    Raises:
        ``error``: a malformed reference, a missing file or module, one that fails to import, no such class.
    """
    where, _, cls_name = reference.rpartition(":")
    if not where or not cls_name:
        raise error(f"{what} reference {reference!r} must look like path/to/file.py:ClassName "
                    "or package.module:ClassName")
    module = _load_module(where, what, error)
    cls = getattr(module, cls_name, None)
    if cls is None:
        found = sorted(n for n, v in vars(module).items() if isinstance(v, type) and not n.startswith("_"))
        raise error(f"{where!r} has no class {cls_name!r}; classes there: {', '.join(found) or 'none'}")
    if not isinstance(cls, type):
        raise error(f"{reference} must be a class, got {type(cls).__name__}")
    return cls


def check_signature(func, args: tuple, *, label: str, expected: str, error: type[Vgt7Error]) -> None:
    """Raise ``error`` naming ``expected`` unless ``func`` can be called with ``args`` (positionally).

    A callable whose signature cannot be read (a builtin) passes: the call itself will tell.
    """
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return
    try:
        sig.bind(*args)
    except TypeError:
        bare = sig.replace(parameters=[q.replace(annotation=q.empty, default=q.default) for q in sig.parameters.values()],
                           return_annotation=sig.empty)
        raise error(f"{label}{bare} does not fit: expected {expected}") from None
