"""Spending the self-motion on the actuator forces: the global plan against eq 12 on the plant, why Case 2 with
forces gains less, the instantaneous alternative, and the trade-off against the joint-limit margin.

    python experiments/force_redundancy.py [--part plant|bound|local|tradeoff|all] [--out results/force_redundancy]

* ``plant``: CFC on the MuJoCo plant with the eq-12 plan and the force-optimal plan (``redundancy="forces"``),
  Case 1 and Case 2 with forces: the leg forces after 0.2 s (max, RMS), the tracking error, the smallest margin
  to a limit, the largest leg velocity and the planning time.
* ``bound``: the best any plan can do on the static part of the forces: at 21 points of Case 2's path, the
  configuration of the self-motion (within the 5 % margin) that minimises ``|G(q) - J^T f|`` (gravity, and the
  nominal cutting force along the path), by SLSQP; with and without the cutting force.
* ``local``: the instantaneous alternative on Case 1: at every 1 ms, the q-ddot that minimises ``|M q-ddot + C|``
  under the tip's acceleration (with a PD on the tip's drift), integrated; does it run away (Hollerbach and Suh,
  1987)?
* ``tradeoff``: ``redundancy="forces"`` with a joint-limit weight (no hard margin): the model's RMS leg force
  against the smallest margin to a limit, Case 1 and Case 2 with forces.

Writes ``force_redundancy.json``, ``force_redundancy.md`` and ``tradeoff.png`` under ``--out`` and prints the
tables.
"""

from __future__ import annotations

import argparse
import io
import os
import platform
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import minimize

from vgt7sim import RunSpec, plan_run, run
from vgt7sim.errors import Vgt7Error
from vgt7sim.files import atomic_write_bytes, atomic_write_json, atomic_write_text
from vgt7sim.kernels import warm_up
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.planning.redundancy import ForceObjective, force_optimal_plan, joint_limit_margin
from vgt7sim.sim.metrics import summarize
from vgt7sim.tasks.cases import case_study
from vgt7sim.tasks.forces import expected_cutting_force

WEIGHTS = (0.0, 10.0, 30.0, 100.0, 300.0, 1000.0)


def part_plant() -> tuple[list[dict], list[str]]:
    rows = []
    for case, forces in ((1, False), (2, True)):
        for redundancy in ("joint-limits", "forces"):
            spec = RunSpec(case=case, controller="cfc", forces=forces, redundancy=redundancy)
            clock = time.perf_counter()
            jt = plan_run(spec)
            plan_s = time.perf_counter() - clock
            s = summarize(run(spec, plan=jt))
            rows.append({"case": case, "forces": forces, "redundancy": redundancy, "plan_s": plan_s,
                         "max_force_N": s["max_leg_force_after_transient_N"],
                         "rms_force_N": s["rms_leg_force_after_transient_N"], "max_force_all_N": s["max_leg_force_N"],
                         "max_error_mm": s["max_error_after_transient_mm"], "rms_error_mm": s["rms_error_mm"],
                         "margin": s["plan"]["margin"], "max_joint_velocity": s["plan"]["max_joint_velocity"]})
            print(rows[-1], flush=True)
    lines = ["| path | plan | leg force after 0.2 s: max [N] | RMS [N] | max error after 0.2 s [mm] | RMS error [mm] | "
             "smallest margin | largest leg velocity [m/s] | planning [s] |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        base = next(x for x in rows if x["case"] == r["case"] and x["redundancy"] == "joint-limits")
        rel = "" if r is base else (f" ({r['max_force_N'] / base['max_force_N'] - 1:+.0%})",
                                    f" ({r['rms_force_N'] / base['rms_force_N'] - 1:+.0%})",
                                    f" ({r['max_error_mm'] / base['max_error_mm'] - 1:+.1%})",
                                    f" ({r['rms_error_mm'] / base['rms_error_mm'] - 1:+.1%})")
        rel = rel or ("",) * 4
        lines.append(f"| Case {r['case']}{', forces' if r['forces'] else ''} | {r['redundancy']} | "
                     f"{r['max_force_N']:.1f}{rel[0]} | {r['rms_force_N']:.1f}{rel[1]} | {r['max_error_mm']:.4f}{rel[2]} | "
                     f"{r['rms_error_mm']:.4f}{rel[3]} | {r['margin']:.3f} | {r['max_joint_velocity']:.3f} | "
                     f"{r['plan_s']:.1f} |")
    return rows, lines


def _static_best(q0: np.ndarray, r: np.ndarray, f: np.ndarray, model: DynamicsModel, params: Params,
                 margin: float) -> np.ndarray:
    """The leg forces of the self-motion configuration at tip r that minimises |G(q) - J^T f| (psi3 fixed)."""
    span = params.upper - params.lower
    lo, hi = params.lower + margin * span, params.upper - margin * span

    def forces(x: np.ndarray) -> np.ndarray:
        try:
            t = model.terms(np.append(x, q0[6]), np.zeros(7), check=False)
        except Vgt7Error:  # a trial step SLSQP took outside the assemblable region: far worse than any
            return np.full(7, 1e3)
        return t.gravity - t.tip_jacobian.T @ f

    res = minimize(lambda x: float(np.sum(forces(x)[:6] ** 2)), q0[:6], method="SLSQP",
                   bounds=list(zip(lo[:6], hi[:6], strict=True)),
                   constraints=[{"type": "eq", "fun": lambda x: tip_jets(np.append(x, q0[6]), np.zeros(7), params,
                                                                          check=False, strict=False).pos - r}],
                   options={"ftol": 1e-12, "maxiter": 300})
    return forces(res.x)[:6]


def part_bound() -> tuple[dict, list[str]]:
    params, cs = Params.nominal(), case_study(2)
    jt = plan(cs.path, params)
    model = DynamicsModel(params, "lumped")
    idx = np.linspace(0, len(jt) - 1, 21).astype(int)
    f_cut = expected_cutting_force(cs.forces)(jt.t[idx], jt.rd[idx])
    out, lines = {}, ["| static leg forces on Case 2's path (21 points) | margin | eq-12 plan: RMS [N] | "
                      "best self-motion: RMS [N] | reduction |", "|---|---:|---:|---:|---:|"]
    for name, f in (("gravity alone", np.zeros_like(f_cut)), ("gravity and the cutting force", f_cut)):
        eq12 = np.array([(model.terms(jt.q[i], np.zeros(7)).gravity
                          - model.terms(jt.q[i], np.zeros(7)).tip_jacobian.T @ fk)[:6] for i, fk in zip(idx, f, strict=True)])
        for margin in (0.05, 0.0):
            best = np.array([_static_best(jt.q[i], jt.r[i], fk, model, params, margin)
                             for i, fk in zip(idx, f, strict=True)])
            a, b = float(np.sqrt(np.mean(eq12 ** 2))), float(np.sqrt(np.mean(best ** 2)))
            out[f"{name}, margin {margin}"] = {"eq12_rms_N": a, "best_rms_N": b}
            lines.append(f"| {name} | {margin:g} | {a:.1f} | {b:.1f} | {1 - b / a:.0%} |")
            print(lines[-1], flush=True)
    return out, lines


def part_local(kp: float = 400.0, kd: float = 40.0) -> tuple[dict, list[str]]:
    """Instantaneous force minimisation on Case 1, integrated at 1 kHz (semi-implicit Euler)."""
    params = Params.nominal()
    jt = plan(case_study(1).path, params)
    model = DynamicsModel(params, "lumped")
    q, qd = jt.q[0].copy(), jt.qd[0].copy()
    dt = 1.0 / jt.rate_hz
    vmax, until, why = [], float(jt.t[-1]), "reached the end of the path"
    for k in range(len(jt) - 1):
        try:
            t = model.terms(q, qd)
            jets = tip_jets(q, qd, params)
        except Vgt7Error as exc:
            until, why = float(jt.t[k]), f"stopped: {type(exc).__name__}: {exc}"
            break
        m, c, j = t.mass_matrix[:6, :6], t.bias[:6], jets.jac[:, :6]
        a = jt.rdd[k] + kd * (jt.rd[k] - jets.vel) + kp * (jt.r[k] - jets.pos) - jets.bias
        kkt = np.block([[m.T @ m, j.T], [j, np.zeros((3, 3))]])
        sol = np.linalg.solve(kkt, np.concatenate((-m.T @ c, a)))
        qd[:6] += dt * sol[:6]
        q[:6] += dt * qd[:6]
        vmax.append(float(np.abs(qd[:6]).max()))
        if vmax[-1] > 1.0:
            until, why = float(jt.t[k]), "ran away: a leg faster than 1 m/s"
            break
    v = np.array(vmax)
    seconds = np.arange(len(v)) * dt
    per_second = [float(v[(seconds >= s) & (seconds < s + 1)].max()) for s in range(int(seconds[-1]) + 1)]
    out = {"until_s": until, "why": why, "max_leg_velocity_per_second": per_second,
           "eq12_max_leg_velocity": float(np.abs(jt.qd[:, :6]).max())}
    lines = [f"Instantaneous minimisation on Case 1: {why} at t = {until:.3f} s. Largest leg velocity in each second "
             f"[m/s]: {', '.join(f'{x:.3f}' for x in per_second)} (eq-12 plan: {out['eq12_max_leg_velocity']:.3f} m/s; "
             "the global plan: see the plant table)."]
    print(lines[0], flush=True)
    return out, lines


def part_tradeoff(out: Path) -> tuple[dict, list[str]]:
    params = Params.nominal()
    curves: dict = {}
    lines = ["| path | joint-limit weight | model RMS leg force [N] | smallest margin |", "|---|---:|---:|---:|"]
    for case, forces in ((1, False), (2, True)):
        cs = case_study(case)
        jt12 = plan(cs.path, params)
        pts = [(float("inf"), None)]
        key = f"Case {case}" + (", forces" if forces else "")
        curves[key] = []
        expected = expected_cutting_force(cs.forces) if forces else None
        for w in WEIGHTS:
            jt = force_optimal_plan(jt12, params, ForceObjective(expected_force=expected, limit_weight=w, margin=0.0))
            pts.append((w, jt))
            curves[key].append({"limit_weight": w, "rms_force_N": jt.stats["rms_force_N"],
                                "margin": joint_limit_margin(jt.q, params)})
            lines.append(f"| {key} | {w:g} | {jt.stats['rms_force_N']:.1f} | {curves[key][-1]['margin']:.3f} |")
            print(lines[-1], flush=True)
        curves[key].append({"limit_weight": "eq 12", "rms_force_N": jt.stats["rms_force_eq12_N"],
                            "margin": joint_limit_margin(jt12.q, params)})
        lines.append(f"| {key} | eq 12 | {jt.stats['rms_force_eq12_N']:.1f} | {curves[key][-1]['margin']:.3f} |")
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    for key, pts in curves.items():
        ax.plot([p["margin"] for p in pts], [p["rms_force_N"] for p in pts], "o-", label=key)
        for p in pts:
            ax.annotate(f"{p['limit_weight']}", (p["margin"], p["rms_force_N"]), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
    ax.set_xlabel("smallest margin of a joint to a limit (fraction of its range)")
    ax.set_ylabel("RMS leg force of the plan (model) [N]")
    ax.set_title("Force against margin: redundancy='forces' with a joint-limit weight (labels), and eq 12")
    ax.grid(alpha=0.3)
    ax.legend()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    atomic_write_bytes(out / "tradeoff.png", buf.getvalue())
    return curves, lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=["plant", "bound", "local", "tradeoff", "all"], default="all")
    ap.add_argument("--out", default="results/force_redundancy")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    warm_up(notify=print)
    result, text = {}, [f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores.", ""]
    parts = ("plant", "bound", "local", "tradeoff") if args.part == "all" else (args.part,)
    for name in parts:
        data, lines = {"plant": part_plant, "bound": part_bound, "local": part_local,
                       "tradeoff": lambda: part_tradeoff(out)}[name]()
        result[name] = data
        text += lines + [""]
        atomic_write_json(out / "force_redundancy.json", result)  # each part kept as it finishes
    atomic_write_text(out / "force_redundancy.md", "\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
