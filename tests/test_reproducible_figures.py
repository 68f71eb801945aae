"""The figures the docs quote hold on this machine to the tolerance ``docs/validation.md`` states for their hardware
profile ("Which digits hold across machines"): a fresh run of the README's figures against ``docs/data``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vgt7sim import RunSpec, run, summarize

DATA = json.loads((Path(__file__).resolve().parents[1] / "docs" / "data" / "main_job.json").read_text())["data"]
#: label -> (spec, relative tolerance of max abs(e), of the RMS error): docs/validation.md's table
FIGURES = {
    "case2_dob_forces": (RunSpec(case=2, controller="dob", forces=True), 1e-7, 1e-7),
    "case2_dob-hw_forces_industrial": (RunSpec(case=2, controller="dob-hw", forces=True, hardware="industrial"), 0.03,
                                       0.005),
}


@pytest.mark.parametrize("label", FIGURES)
def test_a_quoted_figure_holds_to_its_profiles_tolerance(label) -> None:
    spec, max_tol, rms_tol = FIGURES[label]
    assert spec.label == label
    s = summarize(run(spec))
    assert s["max_error_mm"] == pytest.approx(DATA[label]["max_error_mm"], rel=max_tol)
    assert s["rms_error_mm"] == pytest.approx(DATA[label]["rms_error_mm"], rel=rms_tol)
