"""Writing files atomically: text, bytes, JSON with numpy values and .npz archives (the one way results are written).

Every file is written to a temporary name in the same directory and then renamed over the
target (``os.replace``), so a reader never sees a half-written file and an interrupted run
leaves either the old file or the new one.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vgt7sim.errors import OutputPathError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic(path: Path | str, write: Callable[[Any], None], mode: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are ordinary files
    try:
        with os.fdopen(fd, mode) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def make_temp_dir(parent: Path, name: str) -> Path:
    """A fresh hidden directory next to ``parent / name`` with ordinary permissions."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=parent))
    os.chmod(tmp, 0o777 & ~_umask())
    return tmp


def atomic_write_text(path: Path | str, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return _atomic(path, lambda fh: fh.write(text), "w")


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return _atomic(path, lambda fh: fh.write(data), "wb")


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    return x


def atomic_write_json(path: Path | str, obj: Any) -> Path:
    """Write ``obj`` (numpy values allowed) as indented, key-sorted JSON, atomically."""
    return atomic_write_text(path, json.dumps(_jsonable(obj), indent=2, sort_keys=True) + "\n")


def atomic_write_npz(path: Path | str, **arrays: np.ndarray) -> Path:
    """Write arrays to an uncompressed ``.npz`` atomically (byte-for-byte reproducible)."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def check_writable_dir(path: Path | str) -> Path:
    """Make sure results can be written into the directory ``path`` (created if missing), before any work.

    Raises:
        OutputPathError: ``path`` is a file, or the directory cannot be created or written, naming why.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"cannot write results to {p}: it is a file, expected a directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        raise OutputPathError(f"cannot write results to {p}: {exc.strerror or exc}") from None
    return p


def check_writable_file(path: Path | str, *, suffix: str | None = None) -> Path:
    """Make sure the file ``path`` can be written (its directory writable, ``suffix`` matching), before any work.

    Raises:
        OutputPathError: ``path`` is a directory, has another suffix than ``suffix``, or cannot be written.
    """
    p = Path(path)
    if p.is_dir():
        raise OutputPathError(f"cannot write {p}: it is a directory, expected a file name")
    if suffix is not None and p.suffix.lower() != suffix:
        raise OutputPathError(f"cannot write {p}: expected a {suffix} file name, got suffix {p.suffix or '(none)'!r}")
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputPathError(f"cannot write {p}: permission denied")
    check_writable_dir(p.parent if str(p.parent) else Path("."))
    return p
