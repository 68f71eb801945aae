"""The stability analysis as people read it: the table of ``vgt7sim analyze``, the warnings of ``vgt7sim run``
and the JSON file."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

from vgt7sim.analysis.stability import StabilityReport, analyze
from vgt7sim.control.registry import CONTROLLERS
from vgt7sim.files import atomic_write_text
from vgt7sim.hardware import PROFILES
from vgt7sim.lti import CONVENTION_MS, convention_margins
from vgt7sim.sim.spec import RunSpec


def analyze_all(controller: str | None, hardware: str | None, case: int,
                with_options: Callable[[list], list] = lambda specs: specs) -> list[StabilityReport]:
    """The analysis of a controller (None: every shipped one) on a profile (None: every shipped one)."""
    controllers = [controller] if controller else list(CONTROLLERS)
    profiles = [hardware] if hardware else list(PROFILES)
    specs = with_options([RunSpec(case=case, controller=c, hardware=h) for c in controllers for h in profiles])
    return [analyze(spec) for spec in specs]


def unstable_warnings(specs: Sequence[RunSpec]) -> list[str]:
    """One line for each distinct controller, options and hardware among ``specs`` that the analysis calls
    unstable."""
    seen, lines = set(), []
    for spec in specs:
        res = spec.resolved
        key = (res.controller_name, res.hardware.name, res.case.number, repr(sorted(spec.controller_options.items())))
        if key in seen:
            continue
        seen.add(key)
        report = analyze(spec)
        if report.stable is False:
            lines.append(f"warning: the linear analysis calls this loop unstable: {report.verdict()}; see vgt7sim "
                         f"analyze --controller {res.controller_name} --hardware {res.hardware.name}")
    return lines


def markdown(reports: Sequence[StabilityReport], case: int) -> str:
    """The table of every report (the worst joint of each), the joints of a single one, and the verdicts."""
    out = [f"Linear analysis of the sampled loop, Case {case} gains: double integrators under computed force, "
           "integrated in the plant's sub-steps, with the hardware's delay, lag and velocity estimate, each joint alone "
           "and the seven coupled through the legs' friction (quantization and limits left out)", "",
           "| controller | hardware | stable | spectral radius (coupled) | critical mode [Hz] | spectral radius, "
           "worst joint alone | gain margin [dB] | phase margin [deg] | crossover [Hz] | peak sensitivity Ms | "
           f"convention (Ms <= {CONVENTION_MS:g}: {_gm:.1f} dB, {_pm:.0f} deg) |",
           "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in reports:
        w = r.worst
        if w is None:
            out.append(f"| {r.controller} | {r.hardware} | no linear model | | | | | | | | |")
            continue
        rho, hz, variant = r.critical
        gm = _margin(r.gain_margin_db, w.stable)
        pm = _margin(r.phase_margin_deg, w.stable)
        out.append(f"| {r.controller} | {r.hardware} | {'yes' if r.stable else '**no**'} | {rho:.4f}"
                   f"{f' ({variant})' if variant else ''} | {hz:.1f} | {w.spectral_radius:.4f} (joint {w.joint}) | "
                   f"{gm} | {pm} | {w.crossover_hz:.1f} | {_ms(r)} | "
                   f"{'yes' if r.meets_convention else 'no'} |")
    if len(reports) == 1 and reports[0].joints:
        out += ["", "| joint | model | spectral radius | critical mode [Hz] | gain margin [dB] | phase margin [deg] | "
                "peak sensitivity Ms |", "|---|---|---:|---:|---:|---:|---:|"]
        out += [f"| {j.joint} | {j.variant or '-'} | {j.spectral_radius:.4f} | {j.critical_hz:.1f} | "
                f"{_margin(j.gain_margin_db, j.stable)} | {_margin(j.phase_margin_deg, j.stable)} | "
                f"{_margin(j.peak_sensitivity, j.stable)} |" for j in reports[0].joints]
    return "\n".join([*out, "", *(r.verdict() for r in reports)])


_gm, _pm = convention_margins()


def _ms(r) -> str:
    """The report's peak sensitivity for the table (none for an unstable loop)."""
    return "- (unstable)" if not r.stable else f"{r.peak_sensitivity:.2f}"


def _margin(x: float, stable: bool) -> str:
    """A margin for the table: none for an unstable loop (a margin measures how far a stable loop is from
    instability), ``inf`` where no crossover bounds it."""
    return "- (unstable)" if not stable else f"{x:.1f}"


def write_json(reports: Sequence[StabilityReport], path: Path) -> Path:
    """The reports as JSON (atomically)."""
    return atomic_write_text(path, json.dumps([r.as_dict() for r in reports], indent=1, default=str) + "\n")
