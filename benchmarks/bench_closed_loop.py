"""Closed-loop cost: wall time against simulated time for each case-study run, CFC against
plant-only stepping over the same span, and one GA activation against the same GA in DEAP.

    python benchmarks/bench_closed_loop.py [--quick]

Goals (issue 5): controller overhead at most 50 % of the plant cost; one GA activation
(50 x 50 = 2,500 fitness evaluations) within 1 ms, one control period.
"""

from __future__ import annotations

import argparse
import random
import time

import numpy as np
from _common import machine, median_time, table

from vgt7sim.control.ga import Codec, GASettings, minimize, selection_weights
from vgt7sim.control.scm import ErrorPredictor, SwitchingControl
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.loop import ClosedLoop, RunSpec, run
from vgt7sim.sim.plant import Plant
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
    rows = []
    plans = {c: plan(case_study(c).trajectory, params) for c in (1, 2)}
    for spec in default_runs(duration=1.0 if args.quick else None):
        r = run(spec, trajectory=plans[spec.case])
        sim = float(r.series["t"][-1])
        wall = float(r.timing["wall_s"])
        base = plant_only(r, params)
        rows.append([spec.label, f"{sim:.2f}", f"{wall:.2f}", f"{wall / sim:.3f}", f"{base:.2f}",
                     f"{(wall - base) / base:.0%}", int(r.series["scm_active"].sum()),
                     f"{np.asarray(r.timing.get('ga_time', 0.0)).sum():.2f}"])
    print(table(["run", "simulated [s]", "wall [s]", "wall / simulated", "plant-only wall [s]",
                 "overhead vs plant-only", "SCM steps", "GA time [s]"], rows))
    # one GA activation: the SCM's fitness at a real state (Case 2, forces, t = 0.3 s)
    spec = RunSpec(case=2, controller="scm", forces=True, threshold=1e9)
    loop = ClosedLoop(spec, plans[2])
    for _ in range(300):
        loop.advance()
    ctl: SwitchingControl = loop.controller  # type: ignore[assignment]
    q, qd = loop.plant.q, loop.plant.qd
    k = loop.k
    e, ed, delta = plans[2].q[k] - q, plans[2].qd[k] - qd, ctl.disturbance(qd)
    jac = loop.model.terms(q, qd).tip_jacobian
    fitness = ErrorPredictor(1e-3, 64).gene_fitness(e, ed, delta, jac)

    lo, hi = ctl.lower, ctl.upper
    settings = GASettings()
    pop = np.random.default_rng(0).uniform(lo, hi, (50, 98))
    t_fit = median_time(lambda: fitness(pop), repeat=7, number=50)
    t_ours = median_time(lambda: minimize(fitness, lo, hi, rng=np.random.default_rng(1), settings=settings), repeat=5)
    t_deap = median_time(lambda: deap_ga(fitness, lo, hi, 1, settings), repeat=3)
    print()
    print(table(["GA activation (50 individuals x 51 generations, 98 genes x 8 bits)", "median [ms]"], [
        ["vgt7sim.control.ga.minimize (vectorised numpy)", f"{t_ours * 1e3:.2f}"],
        ["same GA with DEAP operators (same fitness)", f"{t_deap * 1e3:.2f}"],
        ["of which: 51 fitness calls (population of 50)", f"{51 * t_fit * 1e3:.2f}"],
    ]))
    print(f"ours vs DEAP: {t_deap / t_ours:.1f}x faster; goal 1 ms: {'met' if t_ours <= 1e-3 else 'not met'} "
          f"({t_ours / 1e-3:.0f} control periods per activation)")


if __name__ == "__main__":
    main()
