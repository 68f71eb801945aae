"""Issue 45's ratios in one table, measured side by side in one run on this machine: the closed loop on top of
plant-only stepping, the drive profiles against their base, one Gymnasium environment and a vector of 8 against
MuJoCo alone, and one GA activation; each with its goal. ``--write-docs`` puts the table in docs/performance.md
(between its ``bench_summary`` markers) with the machine line.

    python benchmarks/bench_summary.py [--duration 2.0] [--write-docs]     # about 3 min on 2 cores
    python benchmarks/bench_summary.py --main-job --write-docs            # and the main job: about 4 min more

Ratios only: these machines are noisy, so every figure is the best of a few interleaved repeats, and a ratio's two
sides run one after the other. Case 2 with forces; the loop's figures under ``ideal`` and ``industrial``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

from _common import machine, median_time, table

from vgt7sim import RunSpec, run
from vgt7sim.errors import DivergenceError
from vgt7sim.files import atomic_write_text
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim import mjstep, rollout
from vgt7sim.sim.loop import ClosedLoop
from vgt7sim.tasks.cases import case_study

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "performance.md"
BEGIN, END = "<!-- bench_summary: begin -->", "<!-- bench_summary: end -->"
LOOP_CONTROLLERS = ("cfc", "dob", "dob-hw", "dob-kf")


def _plant_only(r, trajectory) -> float:
    """Wall time of the run's plant (as its loop builds it: the drives' lag in MuJoCo included) stepped with the
    run's recorded forces and tool force: no sensor, no controller, no recording."""
    plant = ClosedLoop(r.spec, trajectory).plant
    plant.reset(r.series["q_des"][0])
    forces, f_ext = r.series["force"], r.series["f_ext"]
    start = time.perf_counter()
    for k in range(len(forces) - 1):
        plant.step(forces[k], f_tip=f_ext[k])
    return time.perf_counter() - start


def loop_rows(trajectory, params: Params, duration: float, repeats: int) -> list[dict]:
    out = []
    for hw in ("ideal", "industrial"):
        for ctl in LOOP_CONTROLLERS:
            spec = RunSpec(case=2, controller=ctl, forces=True, hardware=hw, duration=duration)
            best_run, best_plant, best_python = float("inf"), float("inf"), float("inf")
            for _ in range(repeats):
                try:
                    with rollout.compiled(False):
                        best_python = min(best_python, float(run(spec, plan=trajectory).timing["wall_s"]))
                    r = run(spec, plan=trajectory)
                except DivergenceError as exc:  # dob under industrial diverges (its analysis says so): no figure
                    out.append({"what": f"loop on top of plant-only: {ctl}, {hw}", "ours": f"diverges at {exc.time:.2f} s",
                                "reference": "-", "ratio": None, "goal": "<= 25 %", "met": "-"})
                    break
                best_run = min(best_run, float(r.timing["wall_s"]))
                best_plant = min(best_plant, _plant_only(r, trajectory))
            else:
                over = best_run / best_plant - 1.0
                fast = rollout.eligible(ClosedLoop(spec, trajectory)) is not None
                compiled = "compiled period" if fast else "Python loop"
                out.append({"what": f"loop on top of plant-only: {ctl}, {hw}", "ours": f"{best_run:.3f} s ({compiled})",
                            "reference": f"plant-only {best_plant:.3f} s; the Python loop {best_python:.3f} s",
                            "ratio": over, "shown": f"{over:+.0%}",
                            "goal": "<= 25 %", "met": "yes" if over <= 0.25 else "no"})
    return out


def drive_rows(trajectory, duration: float, repeats: int) -> list[dict]:
    out = []
    for ctl in ("cfc", "dob-hw"):
        for base in ("industrial", "budget"):
            best: dict = {}
            for _ in range(repeats):
                for hw, on in ((base, True), (f"{base}-drive", True), (f"{base}-drive", False)):
                    with mjstep.compiled(on):
                        r = run(RunSpec(case=2, controller=ctl, forces=True, hardware=hw, duration=duration),
                                plan=trajectory)
                    best[(hw, on)] = min(best.get((hw, on), float("inf")), float(r.timing["wall_s"]))
                with rollout.compiled(False):
                    r = run(RunSpec(case=2, controller=ctl, forces=True, hardware=base, duration=duration),
                            plan=trajectory)
                best["python"] = min(best.get("python", float("inf")), float(r.timing["wall_s"]))
            b, c, p = best[(base, True)], best[(f"{base}-drive", True)], best[(f"{base}-drive", False)]
            drive_spec = RunSpec(case=2, controller=ctl, forces=True, hardware=f"{base}-drive", duration=duration)
            fast = rollout.eligible(ClosedLoop(drive_spec, trajectory)) is not None
            out.append({"what": f"{base}-drive / {base}: {ctl}",
                        "ours": f"{c:.3f} s ({'compiled period' if fast else 'sub-steps compiled'})",
                        "reference": f"{b:.3f} s (compiled period); on the Python loop, sub-steps in Python "
                                     f"{p:.3f} s ({p / b:.2f}x); "
                                     f"against {base} on the Python loop ({best['python']:.3f} s): "
                                     f"{c / best['python']:.2f}x", "ratio": c / b,
                        "shown": f"{c / b:.2f}x", "goal": "<= 1.3x", "met": "yes" if c / b <= 1.3 else "no"})
    return out


def gym_rows(steps: int) -> list[dict]:
    """One environment and TrackVecEnv of 8 on 2 threads against MuJoCo alone replaying their periods
    (``bench_gym.replayed``: interleaved rounds, medians; the replay bit for bit where the environments ended)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_gym as bg

    out = []
    for n, threads, goal in ((1, 1, 0.6), (8, 2, 0.7)):
        r = bg.replayed(n, steps, threads)
        ok = r["rollout_same"] and r["batch_same"]
        worst = min(r["rollout_ratio"], r["batch_ratio"])
        what = "one environment" if n == 1 else f"{n} environments (TrackVecEnv, {threads} threads)"
        out.append({"what": f"{what} against MuJoCo alone replaying the same periods on {threads} "
                            f"thread{'s' if threads > 1 else ''} (median of {r['rounds']} rounds)",
                    "ours": f"{r['ours']:,.0f} periods/s",
                    "reference": f"mujoco.rollout {r['rollout']:,.0f} ({r['rollout_ratio']:.2f}x), mujoco.batch "
                                 f"{r['batch']:,.0f} ({r['batch_ratio']:.2f}x)"
                                 + ("" if ok else "; a replay NOT bit for bit"),
                    "ratio": worst, "shown": f"{worst:.3f}x (the lower)", "goal": f">= {goal}x",
                    "met": "yes" if worst >= goal and ok else "no"})
    return out


def ga_row(trajectory) -> dict:
    spec = RunSpec(case=2, controller="scm", forces=True, controller_options={"threshold": 1e9})
    loop = ClosedLoop(spec, trajectory)
    for _ in range(300):
        loop.advance()
    ctl = loop.controller
    q, qd = loop.plant.q, loop.plant.qd
    delta, obs, terms = ctl.disturbance(qd), loop.observation(), loop.model.terms(q, qd)
    t = median_time(lambda: ctl.choose_gains(obs, terms, delta), repeat=9, number=5)
    return {"what": "one GA activation, the paper's settings, horizon 16 (SCM, Case 2 with forces, t = 0.3 s)",
            "ours": f"{t * 1e3:.2f} ms", "reference": "1 ms (the goal)", "ratio": t / 1e-3, "shown": f"{t / 1e-3:.2f}x",
            "goal": "<= 1 ms", "met": "yes" if t <= 1e-3 else "no"}


def main_job_rows(reference: Path) -> list[dict]:
    """The main job (``vgt7sim run``, 33 runs, 2 workers) in a process of its own: first on an empty numba cache
    (``NUMBA_CACHE_DIR``, a fresh venv's first run after its install: every kernel compiled), then on the cache
    that run left; each run's numbers and arrays against ``reference`` (benchmarks/compare_runs.py)."""
    import contextlib
    import io
    import os
    import subprocess
    import tempfile

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import compare_runs

    seconds, same = {}, {}
    with tempfile.TemporaryDirectory(prefix="vgt7sim-main-job-") as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba")}
        for what in ("cold", "cached"):
            out = Path(tmp) / what
            start = time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "vgt7sim", "run", "--out", str(out)], env=env, cwd=tmp,
                                  capture_output=True, text=True)
            seconds[what] = time.perf_counter() - start
            if done.returncode != 0:
                raise SystemExit(f"the main job failed ({what}): {done.stderr[-2000:]}")
            with contextlib.redirect_stdout(io.StringIO()):
                same[what] = reference.is_dir() and compare_runs.main([str(reference), str(out)]) == 0
    ok = all(same.values())
    verdict = (f"every number and array equal to {reference.relative_to(ROOT)}" if ok else
               f"NOT equal to {reference.relative_to(ROOT)}" if reference.is_dir() else f"no {reference} to compare")
    cold = seconds["cold"]
    return [{"what": "the main job (`vgt7sim run`, 33 runs, 2 workers) on an empty numba cache, as the first run "
                     "after an install (the install itself not counted)",
             "ours": f"{cold:.0f} s ({int(cold // 60)} min {cold % 60:.0f} s)",
             "reference": f"with the kernels cached, the same cache after it: {seconds['cached']:.0f} s; {verdict}",
             "ratio": cold / 120.0, "shown": f"{cold / 120.0:.2f}x of 2 min", "goal": "< 2 min",
             "met": "yes" if cold < 120.0 and ok else "no"}]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds of each loop run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--gym-steps", type=int, default=1000, help="periods of each plant in the environments' replays")
    ap.add_argument("--write-docs", action="store_true", help="put the table in docs/performance.md")
    ap.add_argument("--json", default="results/bench_summary.json")
    ap.add_argument("--main-job", action="store_true",
                    help="also time the main job, on an empty numba cache and on the cache it left (about 4 min)")
    ap.add_argument("--reference", default=str(ROOT / "results" / "main"),
                    help="the main job's output its runs are compared with (benchmarks/compare_runs.py)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    params = Params.nominal()
    trajectory = plan(case_study(2).path, params)
    line = machine()
    print(line, flush=True)
    rows = loop_rows(trajectory, params, args.duration, args.repeats)
    rows += drive_rows(trajectory, args.duration, args.repeats)
    rows += gym_rows(args.gym_steps)
    rows.append(ga_row(trajectory))
    if args.main_job:
        rows += main_job_rows(Path(args.reference).resolve())
    text = table(["what (issue 45)", "ours", "reference, same run", "ratio", "goal", "met"],
                 [[r["what"], r["ours"], r["reference"], r.get("shown", "-"), r["goal"], r["met"]] for r in rows])
    print(text)
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, json.dumps({"machine": line, "rows": rows}, indent=1) + "\n")
    if args.write_docs:
        doc = DOCS.read_text()
        if BEGIN not in doc or END not in doc:
            print(f"error: {DOCS} has no {BEGIN} ... {END} section", file=sys.stderr)
            return 2
        head, rest = doc.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        block = (f"{BEGIN}\n`python benchmarks/bench_summary.py --write-docs` on {line}; Case 2 with forces, "
                 f"{args.duration:g} s runs, best of {args.repeats}:\n\n{text}\n{END}")
        atomic_write_text(DOCS, head + block + tail)
        print(f"wrote {DOCS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
