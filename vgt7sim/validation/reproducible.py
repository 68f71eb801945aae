"""Runs that come out the same on every CPU: each run's series digested, and the same runs repeated in fresh
processes whose BLAS kernel, numpy dispatch or numba target is forced to another CPU's.

OpenBLAS chooses its kernel when it loads, from the CPU or from ``OPENBLAS_CORETYPE``; numpy chooses its SIMD loops
from the CPU unless ``NPY_DISABLE_CPU_FEATURES`` masks some; numba compiles for the host unless
``NUMBA_CPU_NAME`` names another target. A process started with one of them set computes what another machine
computes. :func:`digests_under` runs a list of specs in such a process and returns every series' digest, so that two
environments are compared bit for bit (``benchmarks/bits_across_kernels.py`` and ``tests/test_bits.py``).
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import subprocess
import sys
from collections.abc import Mapping, Sequence

import numpy as np

from vgt7sim.errors import Vgt7Error
from vgt7sim.sim.run import Run, run
from vgt7sim.sim.spec import RunSpec

#: The OpenBLAS kernels that run on any x86-64 CPU with AVX2 and FMA (the machines MuJoCo's wheels are built for),
#: and the one that needs AVX-512 (``SkylakeX``: where the CPU has it, :func:`runnable_kernels`).
KERNELS = ("Haswell", "Sandybridge", "Prescott")
AVX512_KERNELS = ("SkylakeX",)


def runnable_kernels() -> tuple[str, ...]:
    """The OpenBLAS kernels this CPU can execute: :data:`KERNELS`, and :data:`AVX512_KERNELS` where the CPU has
    AVX-512 (forcing one it lacks ends the process with an illegal instruction)."""
    try:
        flags = open("/proc/cpuinfo").read()
    except OSError:
        flags = ""
    return KERNELS + (AVX512_KERNELS if " avx512f" in flags else ())


#: The software a run's bits depend on (a run's summary records them: ``vgt7sim.sim.metrics.versions``). Python's
#: own version is recorded too, but its floating point is IEEE and its math module calls the same libm.
SOFTWARE = ("vgt7sim", "mujoco", "numpy", "scipy", "numba")


def cpu_has_fma() -> bool:
    """Whether this CPU has FMA and AVX2 (Intel since Haswell, AMD since Zen). glibc's libm selects other code for
    ``sin``, ``cos`` and ``exp`` on a CPU without them (MuJoCo, numba and numpy's scalar loops call libm), and numpy
    its x86-64-v2 loops for ``exp``, ``log``, ``tanh`` and others: on such a CPU (Sandy and Ivy Bridge, which
    MuJoCo's AVX wheels still run on) the last bits differ (docs/validation.md)."""
    try:
        text = open("/proc/cpuinfo").read()
    except OSError:
        return False
    flags = next((line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")), [])
    return "fma" in flags and "avx2" in flags


def same_bits_expected(recorded: Mapping[str, str], installed: Mapping[str, str]) -> tuple[bool, str]:
    """Whether a run recorded under ``recorded`` versions must come out bit for bit here, and if not, why not."""
    differ = [f"{k} {recorded.get(k)} here {installed.get(k)}" for k in SOFTWARE if recorded.get(k) != installed.get(k)]
    if differ:
        return False, "recorded with other software: " + ", ".join(differ)
    if not cpu_has_fma():
        return False, "this CPU has no FMA/AVX2 (glibc's libm rounds sin, cos and exp otherwise)"
    return True, "the same software on a CPU with FMA"


def digest(a: np.ndarray) -> str:
    """A series' dtype, shape and bytes, as one short hex digest."""
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()[:20]


def run_digests(r: Run) -> dict[str, str]:
    """Every recorded series of a run (its ``timing`` left out: wall-clock figures differ between any two runs)."""
    return {k: digest(v) for k, v in sorted(r.series.items())}


def digests(specs: Sequence[RunSpec]) -> list[dict[str, str]]:
    """The digests of each run of ``specs``, here; a run that fails gives ``{"error": its one-line message}``."""
    out = []
    for spec in specs:
        try:
            out.append(run_digests(run(spec)))
        except Vgt7Error as exc:
            out.append({"error": f"{type(exc).__name__}: {exc}"})
    return out


def digests_under(specs: Sequence[RunSpec], env: Mapping[str, str], *, timeout: float | None = None,
                  ) -> list[dict[str, str]]:
    """:func:`digests` in a fresh Python process with ``env`` added to this one's environment.

    Raises:
        RuntimeError: the process failed (its last lines of stderr are in the message).
    """
    code = "import sys; from vgt7sim.validation.reproducible import _worker; _worker()"
    proc = subprocess.run([sys.executable, "-P", "-c", code], input=pickle.dumps(list(specs)), capture_output=True,
                          env={**os.environ, **env}, timeout=timeout, check=False)
    if proc.returncode != 0:
        tail = proc.stderr.decode(errors="replace").strip().splitlines()[-5:]
        raise RuntimeError(f"the runs under {dict(env)} failed (exit {proc.returncode}): " + " | ".join(tail))
    return json.loads(proc.stdout.decode().strip().splitlines()[-1])


def _worker() -> None:
    """The child of :func:`digests_under`: pickled specs on stdin, their digests as one JSON line on stdout."""
    specs = pickle.loads(sys.stdin.buffer.read())
    sys.stdout.write(json.dumps(digests(specs)) + "\n")


def differences(a: Sequence[Mapping[str, str]], b: Sequence[Mapping[str, str]]) -> list[list[str]]:
    """For each run, the series whose digests differ between two :func:`digests` results (or are on one side)."""
    return [sorted(k for k in set(x) | set(y) if x.get(k) != y.get(k)) for x, y in zip(a, b, strict=True)]
