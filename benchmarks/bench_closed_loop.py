"""Closed-loop cost: wall time against simulated time for each case-study run, CFC against
plant-only stepping over the same span, and one GA activation against the same GA in DEAP.

    python benchmarks/bench_closed_loop.py [--quick]

Goals: issue 5, controller overhead at most 50 % of the plant cost; issue 12 (compiled kernels), controller and
recording at most 25 % on top of plant-only stepping, one GA activation (50 x 51 individuals, the paper's
settings) at most 3 ms (15.5 ms before it, DEAP 223 ms, on the machine that set it), 1 ms beyond that.
"""

from __future__ import annotations

import argparse
import random
import time
from typing import ClassVar

import numpy as np
from _common import machine, median_time, table

from vgt7sim import RunSpec, run
from vgt7sim.control import kernels
from vgt7sim.control.base import Action
from vgt7sim.control.ga import Codec, GASettings, minimize, selection_weights
from vgt7sim.control.scm import DEFAULT_HORIZON, ErrorPredictor, SwitchingControl
from vgt7sim.kernels import warm_up
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.loop import ClosedLoop
from vgt7sim.sim.plant import Plant
from vgt7sim.sim.recorder import Recorder
from vgt7sim.studies.case_runs import default_runs
from vgt7sim.tasks.cases import case_study


def plant_only(r, params: Params) -> float:
    """Wall time of stepping a fresh plant with the run's recorded forces (no controller)."""
    plant = Plant(params, r.spec.settings)
    plant.reset(r.series["q_des"][0])
    forces, f_ext = r.series["force"], r.series["f_ext"]
    use_ext = r.spec.forces
    start = time.perf_counter()
    for k in range(len(forces) - 1):
        plant.step(forces[k], f_tip=f_ext[k] if use_ext else None)
    return time.perf_counter() - start


class _Replay:
    """A controller that replays recorded forces: what the loop costs with no controller work at all."""

    name = "replay"
    diagnostics: ClassVar[dict] = {}

    def __init__(self, forces: np.ndarray) -> None:
        self.forces, self.k = forces, 0

    def reset(self) -> None:
        self.k = 0

    def step(self, obs):
        action = Action(force=self.forces[self.k], diagnostics={})
        self.k += 1
        return action


def overhead_breakdown(params: Params, trajectory, forces: bool) -> list[list[str]]:
    """Case 2 under CFC: the loop with a replaying controller, then with recording, then with CFC, against
    plant-only stepping of the same forces (best of 3 each)."""
    spec = RunSpec(case=2, controller="cfc", forces=forces)
    r = run(spec, plan=trajectory)
    n = len(trajectory)

    def loop_time(record: bool, replay: bool) -> float:
        loop = ClosedLoop(spec, trajectory)
        ctl = _Replay(r.series["force"]) if replay else loop.controller
        rec = Recorder(trajectory, n, loop.controller)
        start = time.perf_counter()
        for k in range(n - 1):
            if record:
                rec.record_true(k, loop.plant, trajectory.r[k])
            step = loop.advance(ctl)
            if record:
                rec.act(k, step)
        return time.perf_counter() - start

    def stage_time(hardware: str) -> float:
        """The hardware stage alone, as the loop calls it: the sensor's measure and the actuator's apply, n times."""
        hw = RunSpec(hardware=hardware).resolved.hardware
        sensor, actuator = hw.sensor, hw.actuator
        sensor.reset(np.random.default_rng(0))
        actuator.reset()
        q, qd, f = np.zeros(7), np.zeros(7), np.ones(7)
        start = time.perf_counter()
        for k in range(n - 1):
            sensor.measure(k * 1e-3, q, qd)
            actuator.apply(k * 1e-3, f)
        return time.perf_counter() - start

    base = min(plant_only(r, params) for _ in range(3))
    rows = [["plant-only stepping of the recorded forces", f"{base:.3f}", "-"]]
    for label, record, replay in (("loop, replayed forces, no recording (observation, checks, force model)", False, True),
                                  ("  + recording", True, True), ("loop, CFC, no recording", False, False),
                                  ("  + recording (the run)", True, False)):
        t = min(loop_time(record, replay) for _ in range(3))
        rows.append([label, f"{t:.3f}", f"{(t - base) / base:.0%}"])
    run_s = t
    for hardware in ("ideal", "delay", "industrial"):
        t = min(stage_time(hardware) for _ in range(3))
        rows.append([f"the {hardware} hardware stage alone (share of the CFC run above)", f"{t:.4f}",
                     f"{t / run_s:.2%}"])
    return rows


def profile_cost(trajectory, repeats: int = 5) -> list[list[str]]:
    """CFC on Case 2 with forces under each shipped profile: the whole run's wall time (best of ``repeats``,
    interleaved), against the ideal profile's. Goals (issue 23): the ideal stage at most 2 % of a CFC run, the
    industrial one at most 15 %."""
    from vgt7sim.hardware import PROFILES

    best = dict.fromkeys(PROFILES, float("inf"))
    for _ in range(repeats):
        for name in PROFILES:
            r = run(RunSpec(case=2, controller="cfc", forces=True, hardware=name), plan=trajectory)
            best[name] = min(best[name], float(r.timing["wall_s"]))
    base = best["ideal"]
    return [[name, f"{t:.3f}", f"{(t - base) / base:+.1%}"] for name, t in best.items()]


def drive_cost(trajectory, repeats: int = 3) -> list[list[str]]:
    """The drive profiles against the profile without the drive, for the same controller (Case 2 with forces, best
    of ``repeats`` interleaved): the plant's sub-steps compiled (:mod:`vgt7sim.sim.mjstep`) and as the Python
    loop, the reference. Goal (issue 45): a ``-drive`` profile within 1.3x of its base."""
    from vgt7sim.sim import mjstep

    cases = [(ctl, base, f"{base}-drive") for ctl in ("cfc", "dob-hw") for base in ("industrial", "budget")]
    best: dict = {}
    for _ in range(repeats):
        for ctl, base, drive in cases:
            for hw, compiled in ((base, True), (drive, True), (drive, False)):
                with mjstep.compiled(compiled):
                    r = run(RunSpec(case=2, controller=ctl, forces=True, hardware=hw), plan=trajectory)
                key = (ctl, hw, compiled)
                best[key] = min(best.get(key, float("inf")), float(r.timing["wall_s"]))
    rows = []
    for ctl, base, drive in cases:
        b, c, p = best[(ctl, base, True)], best[(ctl, drive, True)], best[(ctl, drive, False)]
        rows.append([f"{ctl}: {drive} / {base}", f"{b:.3f}", f"{c:.3f} ({c / b:.2f}x)", f"{p:.3f} ({p / b:.2f}x)"])
    return rows


def deap_ga(fitness, lower, upper, rng_seed: int, settings: GASettings) -> float:
    """The same GA written with DEAP's operators (SUS, uniform crossover, bit flip), elitist."""
    from deap import base, creator, tools

    if not hasattr(creator, "FitnessMaxBench"):
        creator.create("FitnessMaxBench", base.Fitness, weights=(1.0,))
        creator.create("IndBench", list, fitness=creator.FitnessMaxBench)
    codec = Codec(np.asarray(lower), np.asarray(upper), settings.bits, settings.encoding)
    nbits = codec.genes * settings.bits
    rnd = random.Random(rng_seed)
    pop = [creator.IndBench(rnd.getrandbits(1) for _ in range(nbits)) for _ in range(settings.population)]

    def evaluate(population):
        f = fitness(codec.decode(np.array(population, dtype=np.uint8)))
        w = selection_weights(f)  # SUS maximises: the same linear scaling as ours
        for ind, wi, fi in zip(population, w, f, strict=True):
            ind.fitness.values = (float(wi),)
            ind.raw = float(fi)

    evaluate(pop)
    best = min(pop, key=lambda i: i.raw)
    random.seed(rng_seed)
    for _ in range(settings.generations):
        offspring = [creator.IndBench(ind) for ind in tools.selStochasticUniversalSampling(pop, len(pop))]
        random.shuffle(offspring)
        for a, b in zip(offspring[::2], offspring[1::2], strict=True):
            if random.random() < settings.crossover_rate:
                tools.cxUniform(a, b, 0.5)
        for ind in offspring:
            tools.mutFlipBit(ind, settings.mutation_rate)
        evaluate(offspring)
        worst = max(range(len(offspring)), key=lambda i: offspring[i].raw)
        elite = creator.IndBench(best)
        elite.raw = best.raw
        elite.fitness.values = offspring[worst].fitness.values
        offspring[worst] = elite
        pop = offspring
        best = min(pop, key=lambda i: i.raw)
    return best.raw


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="first 1 s of each run only")
    args = ap.parse_args()
    params = Params.nominal()
    print(f"machine: {machine()}")
    print(f"numba kernels ready in {warm_up():.1f} s (a compile on the first run, a cache load afterwards)")
    rows = []
    plans = {c: plan(case_study(c).path, params) for c in (1, 2)}
    for spec in default_runs(duration=1.0 if args.quick else None):
        r = run(spec, plan=plans[spec.case])
        sim = float(r.series["t"][-1])
        wall = float(r.timing["wall_s"])
        base = plant_only(r, params)
        rows.append([spec.label, f"{sim:.2f}", f"{wall:.2f}", f"{wall / sim:.3f}", f"{base:.2f}",
                     f"{(wall - base) / base:.0%}", int(r.series["scm_active"].sum()),
                     f"{np.asarray(r.timing.get('ga_time', 0.0)).sum():.2f}"])
    print(table(["run", "simulated [s]", "wall [s]", "wall / simulated", "plant-only wall [s]",
                 "overhead vs plant-only", "SCM steps", "GA time [s]"], rows))
    print("goal: controller and recording at most 25 % on top of plant-only stepping (CFC rows)")
    for forces in (False, True):
        print()
        print(table([f"where the CFC loop's time goes, Case 2 {'with' if forces else 'without'} forces", "wall [s]",
                     "on top of plant-only"], overhead_breakdown(params, plans[2], forces)))
    print()
    print(table(["CFC, Case 2 with forces, under the profile", "wall [s] (best of 5, interleaved)", "vs ideal"],
                profile_cost(plans[2])))
    print("goals: the ideal stage at most 2 % of a CFC run (its share above), industrial at most 15 % (this table)")
    print()
    print(table(["Case 2 with forces, wall [s], best of 3 interleaved", "base profile", "-drive, sub-steps compiled",
                 "-drive, Python sub-steps (reference)"], drive_cost(plans[2])))
    print("goal (issue 45): a -drive profile within 1.3x of its base, the same controller")
    # one GA activation: the SCM's fitness at a real state (Case 2, forces, t = 0.3 s)
    spec = RunSpec(case=2, controller="scm", forces=True, controller_options={"threshold": 1e9})
    loop = ClosedLoop(spec, plans[2])
    for _ in range(300):
        loop.advance()
    ctl: SwitchingControl = loop.controller  # type: ignore[assignment]
    q, qd = loop.plant.q, loop.plant.qd
    k = loop.k
    e, ed, delta = plans[2].q[k] - q, plans[2].qd[k] - qd, ctl.disturbance(qd)
    jac = loop.model.terms(q, qd).tip_jacobian
    lo, hi = ctl.lower, ctl.upper
    settings = GASettings()
    pop = np.random.default_rng(0).uniform(lo, hi, (50, 98))
    rows, t = [], {}
    for horizon in (64, DEFAULT_HORIZON):
        pred = ErrorPredictor(1e-3, horizon)
        fitness = pred.gene_fitness(e, ed, delta, jac)
        args = pred.kernel_args(e, ed, delta, jac)
        ctl.predictor = pred  # the controller's own activation (compiled GA on the compiled fitness)
        obs = loop.observation()
        terms = loop.model.terms(q, qd)
        t[f"compiled {horizon}"] = median_time(lambda: ctl.choose_gains(obs, terms, delta), repeat=9, number=5)
        t[f"numpy {horizon}"] = median_time(lambda: minimize(fitness, lo, hi, rng=np.random.default_rng(1),
                                                             settings=settings, operators="reference"), repeat=5)
        t[f"deap {horizon}"] = median_time(lambda: deap_ga(fitness, lo, hi, 1, settings), repeat=3)
        t_fit = median_time(lambda: fitness(pop), repeat=7, number=50)
        t_kernel = median_time(lambda: kernels.predicted_fitness(pop, *args), repeat=7, number=50)
        rows += [[f"H = {horizon}: SCM activation, compiled (numba GA on the compiled fitness)",
                  f"{t[f'compiled {horizon}'] * 1e3:.2f}"],
                 [f"H = {horizon}: vgt7sim.control.ga.minimize, numpy reference on the numpy fitness",
                  f"{t[f'numpy {horizon}'] * 1e3:.2f}"],
                 [f"H = {horizon}: same GA with DEAP operators (numpy fitness)", f"{t[f'deap {horizon}'] * 1e3:.2f}"],
                 [f"H = {horizon}: 51 fitness calls, numpy (squaring) / compiled (propagation)",
                  f"{51 * t_fit * 1e3:.2f} / {51 * t_kernel * 1e3:.2f}"]]
    print()
    print(table(["GA activation (50 individuals x 51 generations, 98 genes x 8 bits)", "median [ms]"], rows))
    best = t[f"compiled {DEFAULT_HORIZON}"]
    print(f"compiled vs numpy reference at H = 64: {t['numpy 64'] / t['compiled 64']:.1f}x, vs DEAP "
          f"{t['deap 64'] / t['compiled 64']:.0f}x; default H = {DEFAULT_HORIZON}: {best * 1e3:.2f} ms, goal 3 ms "
          f"{'met' if best <= 3e-3 else 'not met'}, 1 ms {'met' if best <= 1e-3 else 'not met'} "
          f"({best / 1e-3:.1f} control periods per activation)")


if __name__ == "__main__":
    main()
