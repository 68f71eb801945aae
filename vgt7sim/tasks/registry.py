"""Tasks by name, from TOML files and from users' classes: the one place that knows which tasks ship.

A run's task is given (in a :class:`~vgt7sim.RunSpec`, on the command line as ``--task``, in a study file as
``task = ...``) as

* a shipped name (:data:`SHIPPED`: ``drilling``), which is a TOML file of ``tasks/data/``;
* a TOML task file of the user's, whose ``[task]`` table names its ``kind`` (:data:`KINDS`);
* a user's class, ``path/to/file.py:ClassName`` or ``package.module:ClassName``, a subclass of
  :class:`~vgt7sim.tasks.base.Task` (or one with the same attributes) made with no arguments;
* (from Python) a :class:`~vgt7sim.tasks.base.Task` object.

With no task, a run follows its case study (:class:`~vgt7sim.tasks.case_task.CaseTask`) or a path file under it
(:class:`~vgt7sim.tasks.path_task.PathFileTask`).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from vgt7sim.errors import ParameterError, TaskFileError, UnknownNameError, Vgt7Error, guarded
from vgt7sim.files import TomlTable, check_name, read_toml
from vgt7sim.plugins import check_signature, is_reference, load_class
from vgt7sim.tasks.base import Task
from vgt7sim.tasks.case_task import CaseTask
from vgt7sim.tasks.drilling import file as drilling_file
from vgt7sim.tasks.path_task import PathFileTask

DATA = Path(__file__).with_name("data")
#: The shipped tasks: name -> task file.
SHIPPED = {"drilling": DATA / "drilling.toml", "hard_bone": DATA / "hard_bone.toml"}
#: The task kinds a TOML file may name: kind -> reader of its ``[task]`` table.
KINDS: dict[str, Callable[[TomlTable, Path], Task]] = {"drilling": drilling_file.from_table}
#: The tasks of the main job (``vgt7sim run`` with no arguments), after the case studies.
MAIN_JOB_TASKS = ("drilling",)
#: The main job's tasks on limited hardware only: (task, profile, controllers) (a task drilled as a surgeon drills,
#: whose supervisor reads a disturbance estimate: dob-hw's).
MAIN_JOB_HARDWARE_TASKS = (("hard_bone", "industrial-drive", ("dob-hw",)),)
#: What the task's attributes must be.
REQUIRED = ("name", "case", "path", "force_model", "metrics", "label", "key")


def check_task(task: object, label: str) -> Task:
    """``task`` if it has the attributes of a :class:`~vgt7sim.tasks.base.Task`; a named error otherwise."""
    missing = [a for a in REQUIRED if not hasattr(type(task), a) and not hasattr(task, a)]
    if missing:
        raise TaskFileError(f"task {label} lacks {', '.join(missing)} of the interface; subclass vgt7sim.Task")
    check_name(f"task {label}:", getattr(task, "name", None), error=TaskFileError)
    case = getattr(task, "case", None)
    if case not in (1, 2):
        raise TaskFileError(f"task {label}: case must be 1 or 2 (the case study whose gains apply), got {case!r}")
    return task  # type: ignore[return-value]


def read_task_file(path: Path | str) -> Task:
    """The task of a TOML file: one ``[task]`` table whose ``kind`` is one of :data:`KINDS`.

    Raises:
        TaskFileError: unreadable, not UTF-8, not TOML, or a malformed table (naming the file and the fault).
    """
    path = Path(path)
    doc = read_toml(path, what="task file", error=TaskFileError)
    doc.check_keys({"task"})
    table = doc.table("task")
    kind = table.string("kind", "drilling", choices=tuple(KINDS))
    try:
        return KINDS[kind](table, path)
    except TaskFileError:
        raise
    except Vgt7Error as exc:
        raise TaskFileError(f"task file {path}: {exc}") from None


def load_task(task: str | Path | Task, *, base: Path | None = None) -> Task:
    """The task named by ``task`` (see the module docstring).

    Args:
        task: a shipped name, a ``.toml`` file, a ``FILE.py:Class`` reference, or a task object.
        base: the directory a relative file is read from (a study file's); the working directory if None.

    Raises:
        UnknownNameError: neither a shipped name nor a file nor a reference.
        TaskFileError: a malformed file, or a class that does not make a task (named).
    """
    if isinstance(task, Task):
        return task
    if not isinstance(task, str | Path):
        return check_task(task, type(task).__name__)
    key = str(task)
    if key in SHIPPED:
        return read_task_file(SHIPPED[key])
    if is_reference(key):
        where, _, name = key.rpartition(":")
        if base is not None and where.endswith(".py") and not Path(where).is_absolute():
            key = f"{base / where}:{name}"
        cls = load_class(key, what="task", error=TaskFileError)
        check_signature(cls, (), label=f"task class {name}: its constructor ", expected="__init__(self) (no "
                        "arguments: a task's settings are its own)", error=TaskFileError)
        with guarded(TaskFileError, lambda: f"task {key}", lambda: " in its constructor"):
            made = cls()
        return check_task(made, key)
    if key.lower().endswith(".toml"):
        return read_task_file(Path(key) if base is None or Path(key).is_absolute() else base / key)
    raise UnknownNameError("task", key, [*SHIPPED, "a .toml task file", "FILE.py:Class"])


def run_task(*, case: int, path: str | None, task: str | Path | Task | None) -> Task:
    """A run's task: ``task`` if given, else the ``path`` file under ``case``, else the case study itself."""
    if path is not None and not isinstance(path, str | os.PathLike):
        raise ParameterError(f"path must be the name of a path file (a str or a Path) or None, got {path!r}")
    if task is not None and not isinstance(task, str | os.PathLike | Task) and not hasattr(task, "path"):
        raise ParameterError(f"task must be a task's name, a .toml file, a FILE.py:Class reference or a Task, got "
                             f"{task!r}")
    if task is not None:
        if path is not None:
            raise ParameterError(f"a run follows either a task ({task!r}) or a path file ({path!r}), not both")
        return load_task(task)
    return CaseTask(case) if path is None else PathFileTask(path, case)
