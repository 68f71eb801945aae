"""Runs come out the same, bit for bit, whichever BLAS kernel the CPU selects (``OPENBLAS_CORETYPE``), and the
digests that show it would see a difference."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from vgt7sim import RunSpec
from vgt7sim.validation.reproducible import KERNELS, differences, digest, digests_under, runnable_kernels

#: A quantised loop (1 um counts, a differenced velocity, 100 N legs: a last bit flips a count) and the force-optimal
#: plan (an optimiser over the whole path), each short.
SPECS = [RunSpec(case=2, controller="dob-hw", forces=True, hardware="budget", duration=0.4),
         RunSpec(task="drilling", controller="dob-hw", forces=True, hardware="industrial-drive", duration=0.3),
         RunSpec(case=2, controller="cfc", forces=True, redundancy="forces", duration=0.05)]


#: The kernel of an AVX-512 CPU first where this one can run it (the issue's Xeon), then an older one's.
OTHERS = [k for k in ("SkylakeX", "Sandybridge", "Prescott") if k in runnable_kernels()][:2]


@pytest.fixture(scope="module")
def reference() -> list[dict]:
    """The runs' digests under the Haswell kernel (a process of their own), once for the tests below."""
    return digests_under(SPECS, {"OPENBLAS_CORETYPE": "Haswell"})


@pytest.mark.xdist_group("bits")  # one worker: the reference computed once
@pytest.mark.parametrize("other", OTHERS)
def test_a_run_is_bit_for_bit_under_another_blas_kernel(other: str, reference) -> None:
    ref = reference
    got = digests_under(SPECS, {"OPENBLAS_CORETYPE": other})
    assert all("error" not in r for r in ref), ref
    assert differences(ref, got) == [[]] * len(SPECS)


def test_the_kernels_differ_where_blas_is_used() -> None:
    """The check can fail: numpy's own ``@`` (BLAS) gives other bits under the kernels this test compares."""
    code = ("import numpy as np, hashlib; r = np.random.default_rng(0); a = r.standard_normal((64, 64)); "
            "print(hashlib.sha1((a @ a).tobytes()).hexdigest())")
    out = {k: subprocess.run([sys.executable, "-c", code], env={**os.environ, "OPENBLAS_CORETYPE": k},
                             capture_output=True, text=True, check=True).stdout for k in KERNELS}
    assert len(set(out.values())) > 1, out


def test_a_digest_sees_one_bit() -> None:
    a = np.linspace(0.0, 1.0, 50)
    b = a.copy()
    b[17] = np.nextafter(b[17], 2.0)
    assert digest(a) != digest(b) and digest(a) == digest(a.copy())
    assert digest(a) != digest(a.reshape(5, 10)) and digest(a) != digest(a.astype(np.float32))
    assert differences([{"q": digest(a)}], [{"q": digest(b)}]) == [["q"]]


#: What a CPU with AVX2 and FMA but without AVX-512 runs of numpy: its x86-64-v4 and AVX-512 loops masked.
NUMPY_AVX2 = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}


def _has_avx512() -> bool:
    from numpy._core._multiarray_umath import __cpu_features__ as features

    return bool(features.get("AVX512F"))


@pytest.mark.skipif(not _has_avx512(), reason="numpy has no AVX-512 loops to mask on this CPU")
@pytest.mark.xdist_group("bits")
def test_a_run_is_bit_for_bit_without_numpys_avx512_loops(reference) -> None:
    """numpy's AVX-512 ``arccos``, ``arctan2``, ``exp``, ``power`` round otherwise than its AVX2 ones; the runs
    call libm's (vgt7sim.libm) instead, so a CPU without AVX-512 comes out the same."""
    ref = reference
    got = digests_under(SPECS, {"OPENBLAS_CORETYPE": "Haswell", **NUMPY_AVX2})
    assert all("error" not in r for r in ref), ref
    assert differences(ref, got) == [[]] * len(SPECS)


@pytest.mark.skipif(not _has_avx512(), reason="numpy has no AVX-512 loops to mask on this CPU")
def test_numpys_own_loops_differ_without_avx512() -> None:
    """The check can fail: numpy's ``arccos`` and an array's ``**3`` give other bits with its AVX-512 loops
    masked."""
    code = ("import numpy as np, hashlib; x = np.random.default_rng(0).uniform(-1, 1, 100000); "
            "print(hashlib.sha1(np.arccos(x).tobytes() + (x ** 3).tobytes()).hexdigest())")
    out = [subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True, text=True,
                          check=True).stdout for env in ({}, NUMPY_AVX2)]
    assert out[0] != out[1]
