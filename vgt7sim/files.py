"""Files: results written atomically (text, bytes, JSON with numpy values, .npz archives: the one way results are
written), and users' text and TOML files read strictly (:func:`read_text`, :func:`read_toml`, :class:`TomlTable`: the one
reader of path, task, hardware and study files).

Every file is written to a temporary name in the same directory and then renamed over the
target (``os.replace``), so a reader never sees a half-written file and an interrupted run
leaves either the old file or the new one.
"""

from __future__ import annotations

import io
import json
import math
import os
import stat
import tempfile
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vgt7sim.errors import Interrupts, OutputPathError, ParameterError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic(path: Path | str, write: Callable[[Any], None], mode: str) -> Path:
    Interrupts.check()  # a Ctrl-C that a compiled library swallowed writes nothing more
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
    except OSError as exc:
        parent = next((a for a in p.absolute().parents if a.exists()), None)
        why = f"{parent} does not accept a new directory there" if parent is not None else "no parent exists"
        raise OutputPathError(f"cannot create the results directory {p}: {why} ({exc.strerror or exc})") from None
    try:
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
    parent = p.parent if str(p.parent) else Path(".")
    if parent.is_dir():
        check_writable_dir(parent)
        return p
    # the folder is made when the file is written: nothing is left behind by a command stopped before that
    existing = next((a for a in parent.absolute().parents if a.exists()), None)
    for a in [parent.absolute(), *parent.absolute().parents]:
        if a.exists() and not a.is_dir():
            raise OutputPathError(f"cannot write {p}: {a} is a file, expected a directory")
    if existing is None or not os.access(existing, os.W_OK | os.X_OK):
        raise OutputPathError(f"cannot write {p}: {existing} does not accept a new directory there")
    return p


# ----------------------------------------------------------------------------- reading users' files
#: The longest name a profile, task, controller, study or run may have: it becomes part of a file name.
NAME_LENGTH = 64
#: The largest user file vgt7sim reads (a hardware, task, path, study or calibration file) [bytes].
MAX_USER_FILE = 16 * 2**20


def check_name(what: str, name: object, *, error: type[Exception] = ParameterError, spaces: bool = False,
               length: int = NAME_LENGTH) -> str:
    """``name`` if it can become a file name inside the folder the user gave: a non-empty word of ASCII letters,
    digits, '-', '_' and '.' (and spaces if ``spaces``), not starting with '.' (so no '..', no separator, no
    absolute path), at most :data:`NAME_LENGTH` characters; else ``error`` naming it."""
    ok = isinstance(name, str) and 0 < len(name) <= length and not name.startswith(".") and all(
        (c.isascii() and c.isalnum()) or c in "-_." or (spaces and c == " ") for c in name) and name.strip() == name
    if not ok:
        allowed = "letters, digits, '-', '_'" + (", spaces" if spaces else "") + " or '.'"
        raise error(f"{what} name must be a word of at most {length} {allowed}, not starting with '.' (it "
                    f"names a file), got {name!r}")
    return name


def read_bytes(path: Path | str, *, what: str, error: type[Exception], limit: int = MAX_USER_FILE) -> bytes:
    """The bytes of a user's regular file of at most ``limit`` bytes (no device, FIFO or endless stream is read).

    Raises:
        ``error``: missing, a directory, not a regular file, too large, or unreadable (naming the file).
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode
    except FileNotFoundError:
        raise error(f"{what} {p} does not exist") from None
    except OSError as exc:
        raise error(f"{what} {p} cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(mode):
        raise error(f"{what} {p} is a directory, expected a file")
    if not stat.S_ISREG(mode):
        raise error(f"{what} {p} is not a regular file (a device, a FIFO or a socket), expected a file")
    try:
        with open(p, "rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise error(f"{what} {p} cannot be read: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(f"{what} {p} is larger than {limit // 2**20} MiB; that is not a file vgt7sim reads")
    return data


def read_text(path: Path | str, *, what: str, error: type[Exception]) -> str:
    """The text of a user's file, UTF-8 (a byte-order mark is skipped), read as :func:`read_bytes` reads it.

    Raises:
        ``error``: the file is missing, not a regular file, too large, unreadable, or not UTF-8 (naming the file
        and the first bad byte).
    """
    p = Path(path)
    data = read_bytes(p, what=what, error=error)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {p} is not UTF-8 text (byte {exc.start} is 0x{data[exc.start]:02x}); save it as UTF-8") from None


_MISSING = object()


class TomlTable:
    """One table of a user's TOML file, read strictly: every getter checks the value's type and names the file,
    the key and what was expected (no ``bool("no")``, no silent ``int(1.7)``).

    Args:
        data: the table.
        where: its dotted name in the file (``task``, ``montecarlo.factors.b``), for the messages.
        error: the exception class of the file's kind (:class:`~vgt7sim.errors.StudyFileError` ...).
    """

    def __init__(self, data: dict, where: str, error: type[Exception], *, file: str = "") -> None:
        self.data, self.where, self.error, self.file = data, where, error, file

    def name(self, key: str | None = None) -> str:
        """How the messages name the table (or its ``key``): ``FILE: [where] key``."""
        parts = [f"{self.file}:" if self.file else "", f"[{self.where}]" if self.where else "", key or ""]
        return " ".join(x for x in parts if x)

    def fail(self, message: str) -> Exception:
        """The file kind's error, prefixed with the table's name."""
        return self.error(f"{self.name()} {message}".strip())

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def keys(self) -> list[str]:
        return list(self.data)

    def _fail(self, key: str, expected: str, value: object) -> Exception:
        return self.error(f"{self.name(key)} must be {expected}, got {value!r}")

    def check_keys(self, valid) -> None:
        """Raise for a key that is not one of ``valid``, listing them."""
        valid = sorted(valid)
        bad = sorted(set(self.data) - set(valid))
        if bad:
            raise self.error(f"{self.name() or 'the file:'} has no key {bad[0]!r}; valid: {', '.join(valid)}")

    def require(self, *keys: str) -> None:
        """Raise for a key of ``keys`` that is missing."""
        for key in keys:
            if key not in self.data:
                raise self.error(f"{self.name() or 'the file:'} needs {key!r}")

    def get(self, key: str, default: object = None) -> object:
        return self.data.get(key, default)

    def number(self, key: str, default: object = _MISSING, *, lower: float | None = None, upper: float | None = None,
               positive: bool = False) -> float:
        """A finite number (an integer or a float, not a bool), within ``[lower, upper]`` (or > 0)."""
        if key not in self.data and default is not _MISSING:
            return default  # type: ignore[return-value]
        self.require(key)
        x = self.data[key]
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise self._fail(key, "a finite number", x)
        if positive and not x > 0:
            raise self._fail(key, "a number > 0", x)
        if (lower is not None and x < lower) or (upper is not None and x > upper):
            raise self._fail(key, f"a number in [{lower if lower is not None else '-inf'}, "
                                  f"{upper if upper is not None else 'inf'}]", x)
        return float(x)

    def integer(self, key: str, default: object = _MISSING, *, lower: int | None = None,
                upper: int | None = None) -> int:
        """An integer (not a bool, not a float), within ``[lower, upper]``."""
        if key not in self.data and default is not _MISSING:
            return default  # type: ignore[return-value]
        self.require(key)
        x = self.data[key]
        if isinstance(x, bool) or not isinstance(x, int):
            raise self._fail(key, "an integer", x)
        if (lower is not None and x < lower) or (upper is not None and x > upper):
            raise self._fail(key, f"an integer in [{lower if lower is not None else '-inf'}, "
                                  f"{upper if upper is not None else 'inf'}]", x)
        return int(x)

    def boolean(self, key: str, default: object = _MISSING) -> bool:
        """``true`` or ``false`` (a TOML boolean, not a string)."""
        if key not in self.data and default is not _MISSING:
            return default  # type: ignore[return-value]
        self.require(key)
        x = self.data[key]
        if not isinstance(x, bool):
            raise self._fail(key, "true or false", x)
        return x

    def string(self, key: str, default: object = _MISSING, *, choices=None) -> str:
        """A string (one of ``choices`` if given)."""
        if key not in self.data and default is not _MISSING:
            return default  # type: ignore[return-value]
        self.require(key)
        x = self.data[key]
        if not isinstance(x, str):
            raise self._fail(key, "a string", x)
        if choices is not None and x not in choices:
            raise self.error(f"{self.name(key)} = {x!r} is not one of {', '.join(map(str, choices))}")
        return x

    def strings(self, key: str, default: object = _MISSING) -> tuple[str, ...]:
        """A non-empty list of strings."""
        if key not in self.data and default is not _MISSING:
            return default  # type: ignore[return-value]
        self.require(key)
        x = self.data[key]
        if not isinstance(x, list) or not x or not all(isinstance(s, str) for s in x):
            raise self._fail(key, 'a list of strings (["a", "b"])', x)
        return tuple(x)

    def vector(self, key: str, n: int | None = None, default: object = _MISSING) -> tuple[float, ...]:
        """A list of finite numbers (of length ``n`` if given)."""
        if key not in self.data and default is not _MISSING:
            return default  # type: ignore[return-value]
        self.require(key)
        x = self.data[key]
        ok = isinstance(x, list) and (n is None or len(x) == n) and all(
            isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c) for c in x)
        if not ok:
            raise self._fail(key, f"a list of {n if n is not None else 'some'} finite numbers", x)
        return tuple(float(c) for c in x)

    def table(self, key: str, default: object = _MISSING) -> TomlTable:
        """The sub-table ``key``."""
        if key not in self.data and default is not _MISSING:
            return default  # type: ignore[return-value]
        self.require(key)
        x = self.data[key]
        if not isinstance(x, dict):
            raise self._fail(key, "a table", x)
        return TomlTable(x, f"{self.where}.{key}" if self.where else key, self.error, file=self.file)

    def tables(self, key: str) -> list[TomlTable]:
        """The array of tables ``key`` (``[[where.key]]``)."""
        self.require(key)
        x = self.data[key]
        if not isinstance(x, list) or not all(isinstance(t, dict) for t in x):
            raise self._fail(key, "an array of tables", x)
        return [TomlTable(t, f"{self.where}.{key}[{i}]" if self.where else f"{key}[{i}]", self.error, file=self.file)
                for i, t in enumerate(x)]


def read_toml(path: Path | str, *, what: str, error: type[Exception]) -> TomlTable:
    """A user's TOML file as its top-level :class:`TomlTable` (``where`` is the file's name).

    Raises:
        ``error``: unreadable, not UTF-8, or not valid TOML (naming the file).
    """
    text = read_text(path, what=what, error=error)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {path} is not valid TOML ({exc})") from None
    return TomlTable(doc, "", error, file=f"{what} {path}")


def toml_value(text: str) -> object:
    """One value written as in a TOML file (``8``, ``2.5``, ``true``, ``"text"``, ``[1, 2]``); a bare word is taken as
    the string it is (``--option backend=reference``)."""
    try:
        return tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()
