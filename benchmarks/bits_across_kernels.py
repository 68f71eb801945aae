"""The same runs under other CPUs' kernels: every series compared bit for bit.

    python benchmarks/bits_across_kernels.py [--set main,profiles] [--duration S] [--envs ...] [--out FILE]

Each environment is a fresh process with one of: an OpenBLAS kernel forced (``OPENBLAS_CORETYPE``: Haswell,
Sandybridge, Prescott, and SkylakeX where this CPU has AVX-512), numba compiling for a generic x86-64
(``NUMBA_CPU_NAME=generic``: no AVX, no FMA), or numpy's loops of a CPU without AVX-512 (``numpy-avx2``:
``NPY_DISABLE_CPU_FEATURES`` masking its x86-64-v4 and AVX-512 targets). Two more act as a CPU without AVX2 and
FMA, where the promise stops (:data:`LIMITS`): numpy's SIMD dispatch masked down to its x86-64-v2 baseline (its own
``exp``, ``log``, ``tanh``... round otherwise) and glibc's libm without its FMA code (``GLIBC_TUNABLES``). The first
environment is the reference. Sets: ``main`` (the main job's 28 runs, as ``vgt7sim run`` makes them) and
``profiles`` (Case 2 with forces and the drilling task, every shipped controller under every shipped hardware
profile). Prints one line per environment and run set, and the machine; exits 1 if a series differs in an
environment the promise covers.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from concurrent.futures import ThreadPoolExecutor

from _common import machine

from vgt7sim import RunSpec
from vgt7sim.files import atomic_write_json
from vgt7sim.studies.case_runs import MAIN_CONTROLLERS, MAIN_TASKS, default_runs
from vgt7sim.validation.reproducible import KERNELS, differences, digests_under, runnable_kernels

PROFILES = ("ideal", "delay", "industrial", "industrial-drive", "budget", "budget-drive")
#: numpy's dispatched SIMD targets above its x86-64-v2 baseline
NUMPY_MASK = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"
#: numpy's loops of a CPU with AVX2 and FMA but without AVX-512: within the promise (vgt7sim.libm)
NUMPY_AVX2 = "X86_V4 AVX512_ICL AVX512_SPR"
#: Environments that act as a CPU without AVX2 and FMA: numpy's loops below x86-64-v3, glibc's libm without its FMA
#: code. The promise stops there (docs/validation.md): they are reported, and expected to differ, not failed.
LIMITS = ("numpy-baseline", "libm-no-fma")


def run_sets(duration: float | None) -> dict[str, list[RunSpec]]:
    main = default_runs(tasks=MAIN_TASKS, force_plans=True, hardware_runs=True)
    profiles = [RunSpec(case=2, controller=c, forces=True, hardware=h) for h in PROFILES for c in MAIN_CONTROLLERS]
    profiles += [RunSpec(task="drilling", controller=c, forces=True, hardware=h) for h in PROFILES
                 for c in ("cfc", "dob-hw")]
    sets = {"main": main, "profiles": profiles}
    if duration is not None:
        sets = {k: [dataclasses.replace(s, duration=duration) for s in v] for k, v in sets.items()}
    return sets


def environments(names: list[str] | None) -> dict[str, dict[str, str]]:
    envs = {k: {"OPENBLAS_CORETYPE": k} for k in runnable_kernels()}
    envs["numba-generic"] = {"NUMBA_CPU_NAME": "generic"}
    envs["numpy-avx2"] = {"NPY_DISABLE_CPU_FEATURES": NUMPY_AVX2}
    envs["numpy-baseline"] = {"NPY_DISABLE_CPU_FEATURES": NUMPY_MASK}
    envs["libm-no-fma"] = {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"}
    if names:
        unknown = [n for n in names if n not in envs]
        if unknown:
            raise SystemExit(f"unknown environment {unknown[0]!r}; this CPU has: {', '.join(envs)}")
        envs = {n: envs[n] for n in names}
    return envs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", default="main,profiles", help="run sets, comma-separated: main, profiles")
    ap.add_argument("--duration", type=float, default=None, help="cut every run to this many seconds")
    ap.add_argument("--envs", default=None, help="environments, comma-separated (default: all this CPU runs)")
    ap.add_argument("--workers", type=int, default=2, help="environments run at once")
    ap.add_argument("--out", default=None, help="write the table as JSON here")
    a = ap.parse_args(argv)
    sets = run_sets(a.duration)
    chosen = [s.strip() for s in a.set.split(",") if s.strip()]
    for s in chosen:
        if s not in sets:
            raise SystemExit(f"unknown run set {s!r}; valid: {', '.join(sets)}")
    envs = environments(a.envs.split(",") if a.envs else None)
    print(machine())
    print(f"reference: {next(iter(envs))}; environments: {', '.join(envs)}; kernels that need no AVX-512: "
          f"{', '.join(KERNELS)}", flush=True)
    jobs = [(s, e) for s in chosen for e in envs]
    clock = time.perf_counter()
    with ThreadPoolExecutor(max_workers=a.workers) as pool:
        results = dict(zip(jobs, pool.map(lambda j: digests_under(sets[j[0]], envs[j[1]]), jobs), strict=True))
    bad, table = 0, []
    for s in chosen:
        ref_env = next(iter(envs))
        ref = results[(s, ref_env)]
        for e in envs:
            diff = differences(ref, results[(s, e)])
            errors = sum("error" in d for d in results[(s, e)])
            n_bad = sum(bool(d) for d in diff)
            bad += 0 if e in LIMITS else n_bad
            first = next(((sets[s][i].label, d) for i, d in enumerate(diff) if d), None)
            line = (f"{s:9s} {e:15s} {len(diff)} runs, {sum(len(r) for r in results[(s, e)])} series: "
                    + ("every series equal to the reference" if not n_bad else
                       f"{n_bad} runs differ (first: {first[0]}: {', '.join(first[1][:5])})"
                       + ("; as a CPU without AVX2 and FMA: the stated limit" if e in LIMITS else ""))
                    + (f"; {errors} runs stopped with an error (the same one in every environment)" if errors and not n_bad
                       else ""))
            print(line)
            table.append({"set": s, "environment": e, "env": envs[e], "runs": len(diff), "differ": n_bad,
                          "limit": e in LIMITS,
                          "runs_that_differ": [sets[s][i].label for i, d in enumerate(diff) if d]})
    print(f"{time.perf_counter() - clock:.0f} s; " + ("bit for bit in every environment the promise covers" if not bad
                                                      else f"{bad} differ where the promise covers them"))
    if a.out:
        atomic_write_json(a.out, {"machine": machine(), "duration": a.duration, "table": table})
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
