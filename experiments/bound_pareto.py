"""What the 1.2x target costs in margin: the bound's own LQG, relaxed, in the bound's linear model and in the plant.

Case 2 with forces under ``industrial``. Three tables:

1. **The LQG family in the bound's linear model.** At each of the bound's instants (:func:`vgt7sim.analysis.bound.
   instants_of`, the plant sub-stepped as MuJoCo integrates it), the LQG of the bound's cost relaxed three ways: a
   force weight above the bound's (``force weight``, in units of the bound's lambda), a fictitious noise at the
   command in the filter (loop transfer recovery, ``recovery``, relative to the white force's), and a drifting
   disturbance state in the filter (integral action, which a run needs for what it does not model; ``drift``
   [m/s^2 per period]). Its tip RMS from the closed loop's Lyapunov equation (the filter's own noises, the white
   force and the counts) over the instants, its margins, and its spectral radius on the exactly sampled plant. The
   margin is the simultaneous gain margin at the plant's input: how far every joint's commanded acceleration may
   be scaled up and down together (the same number for dob-hw below), the least over three instants.
2. **dob-hw's margin on the same measure**, in the analysis' coupled loop (:func:`vgt7sim.analysis.stability.
   coupled_loop`, home configuration): the gain by which the plant's response to every force may be scaled.
3. **The bound's LQG in the plant** (``examples/controllers/lqg.py:ScheduledLqg``), seeds 0-4, eq 16's white force
   alone (``examples/tasks/part_of_eq16.py``) and the whole of eq 16, beside dob-hw; then seed 0's error by the planned
   tip speed, and seed 0 with the platforms' mass scaled in the plant or in the model.

4. **The family at the convention's margin** (6 dB up and down): its members there, its front in the model and
   in the plant, beside dob-hw and dob-kf with ``margins="convention"``.

    python experiments/bound_pareto.py [--skip-runs]      # about 2 min on 2 cores
    python experiments/bound_pareto.py --convention       # table 2 and 4 alone
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "examples" / "controllers"), str(ROOT / "examples" / "tasks")]

from lqg import BoundDesign, ScheduledLqg, equilibrium  # noqa: E402  (examples/controllers/lqg.py)
from part_of_eq16 import PartOfEq16  # noqa: E402  (examples/tasks/part_of_eq16.py)

from vgt7sim import Params, RunSpec, run, summarize  # noqa: E402
from vgt7sim.analysis import bound as B  # noqa: E402
from vgt7sim.analysis.stability import coupled_loop, plant_against_model  # noqa: E402
from vgt7sim.errors import DivergenceError  # noqa: E402
from vgt7sim.lti import dare  # noqa: E402
from vgt7sim.sim.run import plan_run  # noqa: E402
from vgt7sim.sim.spec import controller_model, make_controller  # noqa: E402

#: (force weight, recovery, drift) of table 1.
GRID = [(fw, rec, drift) for drift in (0.0, 1.0) for fw in (1.0, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7) for rec in (0.0, 100.0)]
BANDS = ((0.0, 0.003), (0.003, 0.01), (0.01, 0.03), (0.03, math.inf))


class Model:
    """The bound's instants under a profile, its value and its force weight."""

    def __init__(self, hardware: str) -> None:
        spec = RunSpec(case=2, hardware=hardware, forces=True)
        spec.validate()
        stats, self.info = B.statistics_of(spec), spec.resolved.hardware.info()
        self.period = spec.settings.control_period
        plan, model = plan_run(spec), B.plant_model(spec)
        picks = B.instants_of(plan, stats, 11)
        self.plan, self.picks, self.spec = plan, picks, spec
        self.instants = [dataclasses.replace(B.instant_at(model, plan, k, stats, self.info, self.period,
                                                        spec.settings.substeps), weight=w) for k, w in picks]
        nominal = np.abs(model.inverse(plan.q, plan.qd, plan.qdd, check=False)).max(axis=0)
        limit = np.asarray(self.info.force_limit, dtype=float)
        self.budget = np.where(np.isfinite(limit), (limit + nominal) ** 2, 1e300)
        value, self.lam, _ = B.dual_bound(self.instants, "sensor", self.budget)
        self.bound_um = math.sqrt(value) * 1e6
        res, noise = np.asarray(self.info.resolution, dtype=float), np.asarray(self.info.noise, dtype=float)
        self.v = np.diag(res**2 / 12.0 + noise**2) / self.period**4

    def design(self, s, w, fw: float, rec: float, drift: float):
        """``(Az, Bz, Cz, L, Kz)``: the filter's model, its gain and the command's gain on its state."""
        n = s.A.shape[0]
        q = s.Cz.T @ s.Cz
        q[:7, :7] += 1e-4 * np.trace(q) * np.eye(7)
        r = fw * self.lam * s.mass.T @ np.diag(1.0 / self.budget) @ s.mass
        p = dare(s.A, s.B, q, r, method="schur")
        k = np.linalg.solve(s.B.T @ p @ s.B + r, s.B.T @ p @ s.A)
        gwg, bb = s.G @ (w + np.eye(7)) @ s.G.T, s.B @ s.B.T
        proc = gwg + rec * np.mean(np.diag(gwg)[:7]) / np.mean(np.diag(bb)) * bb
        if drift > 0:
            az = np.block([[s.A, s.G], [np.zeros((7, n)), np.eye(7)]])
            bz, cz = np.vstack([s.B, np.zeros((7, 7))]), np.hstack([s.C, np.zeros((7, 7))])
            big = np.zeros((n + 7, n + 7))
            big[:n, :n], big[n:, n:] = proc, drift**2 * np.eye(7)
            proc = big
            e = equilibrium(n, self.info.lag_time_constant, self.info.delay_periods)
            kz = np.hstack([k, np.eye(7) - k @ e])
        else:
            az, bz, cz, kz = s.A, s.B, s.C, k
        m = az.shape[0]
        sf = dare(az.T, cz.T, proc + 1e-9 * np.trace(proc) * np.eye(m), self.v, method="schur")
        return az, bz, cz, sf @ cz.T @ np.linalg.inv(cz @ sf @ cz.T + self.v), kz

    @staticmethod
    def closed(plant, d, g: float = 1.0):
        """The closed loop ``[x; z_predicted]``: its matrix and its noise input (the white force, the counts)."""
        az, bz, cz, gain, kz = d
        m = az.shape[0]
        abk, im = az - bz @ kz, np.eye(m)
        f = np.block([[plant.A - g * plant.B @ kz @ gain @ plant.C, -g * plant.B @ kz @ (im - gain @ cz)],
                      [abk @ gain @ plant.C, abk @ (im - gain @ cz)]])
        noise = np.block([[plant.G, -g * plant.B @ kz @ gain], [np.zeros((m, 7)), abk @ gain]])
        return f, noise

    def tip(self, plant, w, d) -> float:
        f, noise = self.closed(plant, d)
        if np.abs(np.linalg.eigvals(f)).max() >= 1.0:
            return math.inf
        cov = np.zeros((14, 14))
        cov[:7, :7], cov[7:, 7:] = w, self.v
        p = solve_discrete_lyapunov(f, noise @ cov @ noise.T)
        n = plant.A.shape[0]
        return float(np.trace(plant.Cz @ p[:n, :n] @ plant.Cz.T))


def gain_margins(radius) -> tuple[float, float]:
    """(up, down) [dB]: how far a gain may move each way before ``radius(gain)`` reaches 1 (bisection; 12 dB
    at most)."""
    out = []
    for sign in (1.0, -1.0):
        lo, hi = 0.0, 12.0
        if radius(10 ** (sign * hi / 20)) < 1.0:
            out.append(hi)
            continue
        for _ in range(22):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if radius(10 ** (sign * mid / 20)) < 1.0 else (lo, mid)
        out.append(lo)
    return out[0], out[1]


def member(m: Model, fw: float, rec: float, drift: float) -> tuple[float, float, float, float]:
    """One member of the family: ``(RMS [um] over the instants, least gain margin up, down [dB], largest spectral
    radius on the exactly sampled plant)``, the margins and the radius at the first, middle and last instants."""
    check = {0, len(m.instants) // 2, len(m.instants) - 1}
    tips, ups, downs, radii = [], [], [], []
    for i, inst in enumerate(m.instants):
        s = inst.systems["sensor"]
        d = m.design(s, inst.w, fw, rec, drift)
        tips.append(m.tip(s, inst.w, d))
        if i in check:
            up, down = gain_margins(lambda g, s=s, d=d: np.abs(np.linalg.eigvals(m.closed(s, d, g)[0])).max())
            ups.append(up)
            downs.append(down)
            radii.append(np.abs(np.linalg.eigvals(m.closed(inst.systems["exact"], d)[0])).max())
    rms = math.sqrt(np.average(tips, weights=[i.weight for i in m.instants])) * 1e6
    return rms, min(ups), min(downs), max(radii)


def family_table(m: Model) -> None:
    print(f"Case 2 with forces, industrial: the bound {m.bound_um:.2f} um\n")
    print("| force weight | recovery | drift [m/s^2] | RMS [um] | RMS / bound | gain margin up / down [dB] | radius, "
          "exact plant |\n|---:|---:|---:|---:|---:|---|---:|")
    for fw, rec, drift in GRID:
        rms, up, down, radius = member(m, fw, rec, drift)
        print(f"| {fw:g} | {rec:g} | {drift:g} | {rms:.2f} | {rms / m.bound_um:.2f} | {up:.2f} / {down:.2f} "
              f"| {radius:.3f} |", flush=True)


def scheduled_margins(m: Model) -> None:
    """bound-lqg's own design (its defaults) at the bound's first, middle and last instants, on each instant's
    plant: its least margins."""
    spec = RunSpec(case=2, hardware="industrial", forces=True, controller=ScheduledLqg)
    model = controller_model(spec)
    ctl = make_controller(spec, model, np.random.default_rng(0))
    ups, downs = [], []
    for i in (0, len(m.instants) // 2, len(m.instants) - 1):
        k = m.picks[i][0]
        d = BoundDesign(model, m.plan.q[k], m.plan.qd[k], m.period, ctl.hardware, ctl.opts, ctl.budget)
        design = (d.Az, d.Bz, d.Cz, d.L, np.hstack([d.K, np.eye(7) - d.K @ d.E]))
        s = m.instants[i].systems["sensor"]
        up, down = gain_margins(lambda g, s=s, design=design: np.abs(np.linalg.eigvals(m.closed(s, design, g)[0])).max())
        ups.append(up)
        downs.append(down)
    print(f"\nbound-lqg's own design (examples/controllers/lqg.py:ScheduledLqg, its defaults) on the bound's plant at "
          f"three instants: gain margin up / down {min(ups):.2f} / {min(downs):.2f} dB")


#: The shipped observers whose margin table 2 gives on the family's measure: (controller, label, options).
DOB_VARIANTS = (("dob-hw", "default", {}), ("dob-hw", "disturbance_drift=5", {"disturbance_drift": 5.0}),
                ("dob-hw", "margins=convention", {"margins": "convention"}), ("dob-kf", "default", {}),
                ("dob-kf", "margins=convention", {"margins": "convention"}))


def dob_hw_margins() -> None:
    print("\n| controller | options | coupled radius | gain margin up / down [dB] |\n|---|---|---:|---|")
    for name, label, opts in DOB_VARIANTS:
        spec = RunSpec(case=2, hardware="industrial", forces=True, controller=name, controller_options=opts)
        res = spec.validate()
        model = controller_model(spec)
        ctl = make_controller(spec, model, np.random.default_rng(0))
        info, period = res.hardware.info(), spec.settings.control_period
        gain, friction, comp = plant_against_model(spec, model)
        base = np.eye(7) if gain is None else gain
        (fn,) = ctl.linear_variants().values()
        lins, vel = [fn(j) for j in range(7)], [ctl.linear_velocity_used(j) for j in range(7)]

        def radius(g, lins=lins, vel=vel, info=info, period=period, spec=spec, friction=friction, comp=comp, base=base):
            a = coupled_loop(lins, vel, info, period, spec.settings.substeps, friction, comp, g * base)
            return float(np.abs(np.linalg.eigvals(a)).max())

        up, down = gain_margins(radius)
        print(f"| {name} | {label} | {radius(1.0):.4f} | {up:.2f} / {down:.2f} |", flush=True)


def _runs(controller, hardware: str, part: str, opts: dict) -> list:
    out = []
    for seed in range(5):
        spec = RunSpec(controller=controller, hardware=hardware, forces=True, seed=seed, task=PartOfEq16(2, part),
                       controller_options=opts)
        try:
            out.append(run(spec))
        except DivergenceError as exc:
            out.append(exc)
    return out


def plant_tables() -> None:
    print("\n| hardware | eq 16's part | its bound [um] | controller | RMS / max [um], seeds 0-4 | worst RMS [um] |"
          "\n|---|---|---:|---|---|---:|")
    kept = {}
    for hardware, part in (("industrial", "white"), ("industrial", "both"), ("budget", "white"), ("budget", "both")):
        floor = B.bound(RunSpec(hardware=hardware, forces=True, task=PartOfEq16(2, part))).rms_um
        for name, ctl, opts in (("bound-lqg", ScheduledLqg, {"cutting_damping": part == "both"}),
                                ("dob-hw", "dob-hw", {})):
            runs = _runs(ctl, hardware, part, opts)
            kept[(hardware, part, name)] = runs[0]
            cells, worst = [], 0.0
            for r in runs:
                if isinstance(r, DivergenceError):
                    cells.append(f"diverged at {r.time:.3f} s")
                    worst = math.inf
                    continue
                s = summarize(r)
                cells.append(f"{s['rms_error_mm'] * 1e3:.2f} / {s['max_error_mm'] * 1e3:.1f}")
                worst = max(worst, s["rms_error_mm"] * 1e3)
            print(f"| {hardware} | {part} | {floor:.2f} | {name} | {', '.join(cells)} | {worst:.2f} |", flush=True)
    print("\nindustrial, seed 0:\n\n| planned tip speed [mm/s] | share of the time | bound-lqg: RMS [um] (share of its "
          "variance) | dob-hw: RMS [um] (share) |\n|---|---:|---|---|")
    speed = np.linalg.norm(plan_run(RunSpec(case=2, forces=True)).rd, axis=1)
    errs = {}
    for name in ("bound-lqg", "dob-hw"):
        r = kept[("industrial", "both", name)]
        e = np.asarray(r.series["err"]) * 1e6 if not isinstance(r, DivergenceError) else None
        errs[name] = e
    for lo, hi in BANDS:
        cells = []
        for name in ("bound-lqg", "dob-hw"):
            e = errs[name]
            n = min(len(e), len(speed))
            band = (speed[:n] >= lo) & (speed[:n] < hi)
            e2 = e[:n] ** 2
            cells.append(f"{math.sqrt(e2[band].mean()):.2f} ({e2[band].sum() / e2.sum() * 100:.0f} %)")
            share = band.mean() * 100
        print(f"| {lo * 1e3:g}-{hi * 1e3:g} | {share:.1f} % | {cells[0]} | {cells[1]} |", flush=True)


#: The family's members that reach the motion-control convention's margin (6 dB each way on the simultaneous gain
#: margin): a force weight far above the bound's, a little command noise, the disturbance state a run needs.
CONVENTION_GRID = [(fw, rec, drift) for drift in (0.0, 1.0) for fw in (1e9, 1e10, 1e11, 1e12)
                   for rec in (0.0, 3.0, 10.0, 100.0)]
CONVENTION_DB = 6.0


def convention_table(m: Model) -> None:
    """The family at the convention's margin: its members with 6 dB up and down, its front (the least RMS of
    them) in the bound's model and in the plant (bound-lqg at that weight, seeds 0-4), beside dob-hw and dob-kf
    with ``margins="convention"`` in the plant (seeds 0-4)."""
    print(f"\nThe family at {CONVENTION_DB:g} dB up and down (the convention's gain margin), industrial:\n\n"
          "| force weight | recovery | drift [m/s^2] | RMS, model [um] | RMS / bound | gain margin up / down [dB] |"
          "\n|---:|---:|---:|---:|---:|---|")
    members = []
    for fw, rec, drift in CONVENTION_GRID:
        rms, up, down, _ = member(m, fw, rec, drift)
        if up < CONVENTION_DB or down < CONVENTION_DB:
            continue
        print(f"| {fw:g} | {rec:g} | {drift:g} | {rms:.2f} | {rms / m.bound_um:.2f} | {up:.2f} / {down:.2f} |",
              flush=True)
        members.append((rms, fw, rec, drift))
    if not members:
        print("\nno member of the grid keeps the convention's margin")
        return
    print("\nIn the plant, Case 2 with forces under industrial, seeds 0-4 (bound-lqg at the weights of the family's "
          "three members of least model RMS):\n\n| controller | RMS / max [um], seeds 0-4 | worst RMS / max [um] | command at "
          "its limit, worst seed [%] |\n|---|---|---|---:|")
    lqgs = [(f"bound-lqg {fw:g} / {rec:g} / {drift:g} (model {rms:.2f} um)", ScheduledLqg,
             {"force_weight": fw, "recovery": rec, "disturbance_drift": max(drift, 1e-4), "cutting_damping": True})
            for rms, fw, rec, drift in sorted(members)[:3]]
    for name, ctl, opts in (*lqgs, ("dob-hw, margins=convention", "dob-hw", {"margins": "convention"}),
                            ("dob-kf, margins=convention", "dob-kf", {"margins": "convention"})):
        cells, worst, clip = [], (0.0, 0.0), 0.0
        for seed in range(5):
            spec = RunSpec(case=2, controller=ctl, hardware="industrial", forces=True, seed=seed, controller_options=opts)
            try:
                r = summarize(run(spec))
            except DivergenceError as exc:
                cells.append(f"diverged at {exc.time:.3f} s")
                worst = (math.inf, math.inf)
                continue
            e = (r["rms_error_mm"] * 1e3, r["max_error_mm"] * 1e3)
            cells.append(f"{e[0]:.2f} / {e[1]:.1f}")
            worst = (max(worst[0], e[0]), max(worst[1], e[1]))
            clip = max(clip, r["hardware"].get("command_clip_fraction_any", 0.0))
        print(f"| {name} | {', '.join(cells)} | {worst[0]:.2f} / {worst[1]:.1f} | {clip * 100:.1f} |", flush=True)


def mismatch_table() -> None:
    """Seed 0 under ``industrial`` with both platforms' mass and inertia scaled in the plant, or in the model."""
    print("\n| platforms scaled | where | bound-lqg: RMS / max [um] | dob-hw: RMS / max [um] |\n|---:|---|---|---|")
    p = Params.nominal()
    for factor, where in ((0.9, "plant"), (1.1, "plant"), (0.9, "model"), (0.7, "model")):
        scaled = p.replace(platform1=p.platform1.scaled(factor), platform2=p.platform2.scaled(factor))
        cells = []
        for ctl in (ScheduledLqg, "dob-hw"):
            spec = RunSpec(case=2, controller=ctl, hardware="industrial", forces=True, seed=0,
                           **{f"{where}_params": scaled})
            try:
                s = summarize(run(spec))
                cells.append(f"{s['rms_error_mm'] * 1e3:.2f} / {s['max_error_mm'] * 1e3:.1f}")
            except DivergenceError as exc:
                cells.append(f"diverged at {exc.time:.3f} s")
        print(f"| {factor:g} | {where} | {cells[0]} | {cells[1]} |", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-runs", action="store_true", help="the linear tables only")
    ap.add_argument("--convention", action="store_true", help="the convention's table only (about 3 min)")
    args = ap.parse_args()
    model = Model("industrial")
    if args.convention:
        dob_hw_margins()
        convention_table(model)
        return 0
    family_table(model)
    scheduled_margins(model)
    dob_hw_margins()
    if not args.skip_runs:
        plant_tables()
        mismatch_table()
        convention_table(model)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
