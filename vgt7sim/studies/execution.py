"""The one way many runs execute at once: a local process pool whose workers die with their parent (the main job
and the studies share it; a Dask cluster is the studies' other way, :mod:`vgt7sim.studies.runner`)."""

from __future__ import annotations

import ctypes
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from vgt7sim.errors import ParameterError


def die_with_parent() -> None:
    """Initializer of the pool's worker processes: a worker dies with the process that started it, whatever kills it.

    On Linux the kernel sends the worker SIGKILL when its parent exits (``prctl(PR_SET_PDEATHSIG)``): nothing
    to poll, and it holds even when the parent is SIGKILLed and cannot clean up. Elsewhere a daemon thread
    watches the parent's pid and ends the worker within a second of the parent's death. A worker ignores SIGINT:
    Ctrl-C reaches the whole process group, and the parent, not each worker, decides what it means.
    """
    parent = os.getppid()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(1, signal.SIGKILL, 0, 0, 0) == 0:  # 1 = PR_SET_PDEATHSIG
                if os.getppid() != parent:  # the parent died before prctl took effect
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="vgt7sim-parent-watchdog").start()


def usable_workers(workers: int, say: Callable[[str], None] | None = None) -> int:
    """``workers`` checked (an integer >= 1) and capped at the cores of this machine, saying so in one line."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if workers > cores:
        if say is not None:
            say(f"note: {workers} workers asked, {cores} core{'s' if cores > 1 else ''} here: {cores} used")
        return cores
    return workers


def check_picklable(payloads: Sequence[tuple], what: Callable[[int], str]) -> None:
    """Raise a named error unless every payload can be sent to a worker process (a class defined inside a function
    cannot: define it in a module, or run in this process)."""
    for i, p in enumerate(payloads):
        try:
            pickle.dumps(p)
        except (pickle.PicklingError, AttributeError, TypeError) as exc:
            raise ParameterError(f"{what(i)} cannot be sent to a worker process ({' '.join(str(exc).split())[:160]}): "
                                 "define its classes at the top level of a module or file, or use one worker") from None


class Pool:
    """Worker processes (dying with this one, :func:`die_with_parent`) that calls are handed to as the work appears:
    the main job hands over its runs as their plans come back. Calls start in the order they were submitted.

    Used as a context manager: leaving it on an exception (a call's, Ctrl-C, SIGTERM) kills the workers at once (a
    run in a worker can take a minute) and cancels the calls not started; leaving it normally waits for them.
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._futures: dict = {}
        self._order = 0
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> Pool:
        self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=die_with_parent)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if exc_type is None:
            pool.shutdown(wait=True)
            return
        for proc in dict(getattr(pool, "_processes", None) or {}).values():  # the executor's own processes
            if proc.is_alive():
                proc.kill()
        pool.shutdown(wait=False, cancel_futures=True)

    def __len__(self) -> int:
        """Calls submitted and not yet returned by :meth:`finished`."""
        return len(self._futures)

    def submit(self, tag, func: Callable, *args) -> None:
        """Hand ``func(*args)`` (picklable, a module-level function) to the workers; :meth:`finished` returns its
        result with ``tag``."""
        if self._pool is None:
            raise RuntimeError("Pool.submit outside its with block")
        self._futures[self._pool.submit(func, *args)] = (self._order, tag)
        self._order += 1

    def finished(self, timeout: float | None = None) -> list[tuple[object, object]]:
        """The ``(tag, result)`` of the calls that finish within ``timeout`` seconds (at least one unless it
        passes first; none when nothing is submitted), those of one call in the order submitted (a later call can
        finish first, and come back in an earlier one). A call's exception is raised here (vgt7sim's errors cross
        the process boundary intact)."""
        if not self._futures:
            return []
        done, _ = wait(self._futures, timeout=timeout, return_when=FIRST_COMPLETED)
        out = []
        for f in sorted(done, key=lambda f: self._futures[f][0]):
            out.append((self._futures.pop(f)[1], f.result()))
        return out

    def running(self) -> list:
        """The tags of the calls running now."""
        # the executor marks one call more than it has workers as running (its queue): calls start in order, so the
        # first ``workers`` of them are the ones that run
        running = sorted(v for f, v in self._futures.items() if f.running())[:self.workers]
        return [tag for _, tag in running]


def run_pool(func: Callable, payloads: Sequence[tuple], *, workers: int, on_result: Callable[[int, object], None],
             on_idle: Callable[[float, list[int], int], None] | None = None, idle_s: float = 15.0) -> None:
    """Run ``func(*payload)`` for every payload on ``workers`` processes, in the order given.

    Args:
        func: a picklable function (a module-level one).
        payloads: its arguments, one tuple per call (picklable).
        workers: processes.
        on_result: called in this process with ``(index of the payload, result)`` as each call finishes.
        on_idle: called with ``(seconds since the start, indices running now, how many wait)`` when no call
            has finished for ``idle_s`` seconds.

    An exception of a call (vgt7sim's errors cross the process boundary intact) or of ``on_result`` stops the pool:
    the calls not started are cancelled and the exception is raised here.
    """
    start = time.perf_counter()
    with Pool(workers) as pool:
        for i, p in enumerate(payloads):
            pool.submit(i, func, *p)
        while len(pool):
            done = pool.finished(timeout=idle_s)
            for i, result in done:
                on_result(i, result)  # type: ignore[arg-type]
            if not done and on_idle is not None:
                running = pool.running()
                on_idle(time.perf_counter() - start, running, len(pool) - len(running))
