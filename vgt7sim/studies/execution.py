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
    with ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent) as pool:
        futures = {pool.submit(func, *p): i for i, p in enumerate(payloads)}
        try:
            while futures:
                done, _ = wait(futures, timeout=idle_s, return_when=FIRST_COMPLETED)
                for f in sorted(done, key=futures.__getitem__):
                    on_result(futures.pop(f), f.result())
                if not done and on_idle is not None:
                    # the executor marks one call more than it has workers as running (its queue): calls start in
                    # order, so the first ``workers`` of them are the ones that run
                    running = sorted(i for f, i in futures.items() if f.running())[:workers]
                    on_idle(time.perf_counter() - start, running, len(futures) - len(running))
        except BaseException:
            # An error, Ctrl-C or SIGTERM: the workers go at once (a run in a worker can take a minute), then the pool.
            for proc in dict(getattr(pool, "_processes", None) or {}).values():  # the executor's own processes
                if proc.is_alive():
                    proc.kill()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
