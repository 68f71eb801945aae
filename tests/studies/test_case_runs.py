"""The main job's runner: the table beside the paper, and parallel runs equal to sequential ones."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import RunSpec
from vgt7sim.control.registry import SHIPPED
from vgt7sim.hardware import Drive
from vgt7sim.output.run_dir import load_run
from vgt7sim.studies.case_runs import MAIN_CONTROLLERS, default_runs, results_table, run_all


def test_parallel_runs_equal_sequential_runs(tmp_path) -> None:
    """Self-consistency by design: two worker processes, which make the plans too, give the same files as one
    process, bit for bit, and warn of the same plan beyond its drives."""
    specs = [RunSpec(case=2, controller=c, forces=True, duration=0.05) for c in ("cfc", "dob")] + [
        RunSpec(case=1, controller="cfc", duration=0.05), RunSpec(case=2, controller="cfc", forces=True,
                                                                 hardware="budget", duration=0.5)]
    said: dict[str, list[str]] = {"seq": [], "par": []}
    seq = run_all(specs, tmp_path / "seq", figures=False, progress=said["seq"].append,
                  beforehand=lambda: said["seq"].append("checked"))
    par = run_all(specs, tmp_path / "par", figures=False, workers=2, progress=said["par"].append,
                  beforehand=lambda: said["par"].append("checked"))
    for lines in said.values():  # the command line's checks, once, before the first run is done
        assert lines.count("checked") == 1
        assert lines.index("checked") < min(i for i, line in enumerate(lines) if "max |e| =" in line)
    assert [s["label"] for s in par] == [s["label"] for s in seq] == [
        "case2_cfc_forces", "case2_dob_forces", "case1_cfc", "case2_cfc_forces_budget"]
    assert seq == [{**s, "timing": a["timing"]} for s, a in zip(par, seq, strict=True)]
    for s in specs:
        a, b = load_run(tmp_path / "seq" / s.label), load_run(tmp_path / "par" / s.label)
        assert a.summary == b.summary
        for k in a.series:
            np.testing.assert_array_equal(a.series[k], b.series[k])
    warned = [[line for line in said[k] if line.startswith("warning:")] for k in ("seq", "par")]
    assert warned[0] == warned[1] and len(warned[0]) == 1 and "case2_cfc_forces_budget: short of headroom" in warned[0][0]
    assert any(line.startswith("planning 3 paths and running 4 runs, 2 at a time") for line in said["par"])


def test_the_final_figures_drawn_by_two_processes_are_those_of_one(tmp_path) -> None:
    from vgt7sim.output.figures import select
    from vgt7sim.studies import case_runs

    specs = [RunSpec(case=2, controller=c, forces=True, duration=0.05) for c in ("cfc", "dob")]
    out = tmp_path / "o"
    results = run_all(specs, out, figures=False)
    case_runs._final_figures([], results, out, 1)
    one = {p.name: p.read_bytes() for p in sorted(out.glob("fig_*.png"))}
    assert set(one) == {"fig_case2_path.png", "fig_case2_error.png", "fig_case2_forces.png", "fig_case2_tool_force.png"}
    for p in out.glob("fig_*.png"):
        p.unlink()
    case_runs._final_figures([], results, out, 2)
    assert {p.name: p.read_bytes() for p in sorted(out.glob("fig_*.png"))} == one
    from vgt7sim.output.figures import comparison_figures
    from vgt7sim.output.run_dir import load_series

    written = comparison_figures(tmp_path / "alone", results, {r["label"]: load_series(out / r["label"]) for r in results})
    assert {p.name: p.read_bytes() for p in written} == one  # the one-call form draws the same figures
    # the parts of a list of figures: every one in exactly one part, in its order
    items = list(range(7))
    assert [select(items, (k, 3)) for k in range(3)] == [[0, 3, 6], [1, 4], [2, 5]] and select(items, None) == items
    with pytest.raises(ValueError, match=r"part \(3, 3\): expected \(k, n\) with 0 <= k < n"):
        select(items, (3, 3))


def test_strict_with_workers_refuses_before_any_run(tmp_path, monkeypatch) -> None:
    """With workers the plans are made in them; a plan beyond its drives still stops the job before any run. (The
    search for the fix, tests/planning/test_feasibility.py's, is stood in for: the order is what is tested here.)"""
    from vgt7sim.errors import FeasibilityError
    from vgt7sim.sim import fixes

    asked = []
    monkeypatch.setattr(fixes, "fix_for", lambda spec, **kw: (asked.append(spec.label) or "the fix", None))
    specs = [RunSpec(case=1, controller="cfc", duration=0.02),
             RunSpec(case=2, forces=True, controller="cfc", hardware="budget", duration=0.5)]
    with pytest.raises(FeasibilityError, match=r"^case2_cfc_forces_budget: short of headroom.*\. Fix: the fix$"):
        run_all(specs, tmp_path / "strict", figures=False, strict=True, workers=2)
    assert asked == ["case2_cfc_forces_budget"] and not (tmp_path / "strict" / "case1_cfc").exists()


def test_the_main_job_has_every_shipped_controller_and_the_paper_beside() -> None:
    specs = default_runs()
    assert [s.label for s in specs] == [f"case{c}_{k}{f}" for c, f in ((1, ""), (2, ""), (2, "_forces"))
                                        for k in ("cfc", "scm", "scm-smooth", "dob", "dob-hw", "dob-kf")]
    assert set(MAIN_CONTROLLERS) == set(SHIPPED)
    # the main job's runs on real hardware: CFC and dob-hw on the industrial profile, then on its drive train (known
    # to the controller), Case 2 with forces and drilling
    hw = [s for s in default_runs(tasks=["drilling"], hardware_runs=True) if not s.resolved.hardware.ideal]
    assert [s.label for s in hw] == [f"{t}_{c}{f}_{p}" for p, cs in (("industrial", ("cfc", "dob-hw")),
                                                                      ("industrial-drive", ("dob-hw",)))
                                     for c in cs for t, f in (("case2", "_forces"), ("drilling", ""))] + [
        "hard_bone_dob-hw_industrial-drive"]  # and the hard bone, drilled as a surgeon drills, on the drive train
    assert [s.resolved.hardware.find(Drive) is not None for s in hw] == [False] * 4 + [True] * 3
    assert all(s.controller_hardware is None for s in hw)  # the controller is told its hardware, the drive too
    row = {"case": 1, "controller": "dob", "forces": False, "label": "case1_dob", "max_error_mm": 0.0247,
           "rms_error_mm": 4.3e-4, "max_error_after_transient_mm": 4.4e-5, "scm_active_steps": 0,
           "scm_activations": 0, "max_leg_force_N": 455.8, "max_loop_violation_um": 0.136}
    table = results_table([row, {**row, "controller": "cfc", "label": "case1_cfc"}])
    lines = table.splitlines()
    assert lines[2].startswith("| case1_dob | ideal | 0.0247 | - | 0.00043 | 4.4e-05 |")  # no paper figure for dob
    assert "| case1_cfc | ideal | 0.0247 | 0.53 |" in lines[3]
    real = results_table([{**row, "controller": "cfc", "label": "case1_cfc_industrial", "hardware": {"name": "industrial"}}])
    assert "| case1_cfc_industrial | industrial | 0.0247 | - |" in real  # the paper's figures are for ideal hardware
    # a controller that clips its own command while the plant's limit never binds: both shown, plant first
    clips = results_table([{**row, "label": "case1_dob_budget", "hardware": {
        "name": "budget", "limit_fraction_any": 0.0, "command_clip_fraction_any": 0.389}}])
    assert "| 0.0, 38.9 | 0.136 |" in clips.splitlines()[2]
    assert "| - | 0.136 |" in lines[2]  # ideal hardware: no limit


def test_two_runs_into_one_place_are_both_in_the_table(tmp_path) -> None:
    import json

    out = tmp_path / "res"
    run_all([RunSpec(case=1, controller="cfc", duration=0.05)], out, figures=False)
    run_all([RunSpec(case=2, controller="dob", duration=0.05)], out, figures=False)
    table = (out / "results.md").read_text()
    assert "| case1_cfc |" in table and "| case2_dob |" in table
    summary = json.loads((out / "summary.json").read_text())
    assert [s["label"] for s in summary] == ["case1_cfc", "case2_dob"]
    assert all("timing" not in s for s in summary)  # wall-clock figures live in timing.json
    assert set(json.loads((out / "timing.json").read_text())) == {"case1_cfc", "case2_dob"}
    first = (out / "summary.json").read_bytes()
    run_all([RunSpec(case=2, controller="dob", duration=0.05)], out, figures=False)
    assert (out / "summary.json").read_bytes() == first  # deterministic: the same bytes again
