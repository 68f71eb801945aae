"""The figures the docs quote hold on this machine as ``docs/validation.md`` says ("Which digits hold across
machines"): bit for bit where the software that recorded ``docs/data`` is the software installed here (on any x86-64
CPU with FMA), and otherwise within the spread of seeds 0-4 that ``experiments/hardware_study.py`` measured: a
quantised loop's largest error is one draw of a distribution, and other rounding is another draw."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import pytest

from vgt7sim import RunSpec, run, summarize
from vgt7sim.sim.metrics import versions
from vgt7sim.validation.reproducible import cpu_has_fma, same_bits_expected

DOCS_DATA = Path(__file__).resolve().parents[1] / "docs" / "data"
MAIN = json.loads((DOCS_DATA / "main_job.json").read_text())["data"]
SEEDS = json.loads((DOCS_DATA / "hardware_study.json").read_text())["data"]
#: label -> (spec, the hardware study's row of the same spec over seeds 0-4, or None: exact joints, whose runs across
#: software differ by rounding only, to the relative tolerance given)
FIGURES = {
    "case2_dob_forces": (RunSpec(case=2, controller="dob", forces=True), None, 1e-7),
    "case2_dob-hw_forces_industrial": (RunSpec(case=2, controller="dob-hw", forces=True, hardware="industrial"),
                                       "case2/industrial/dob-hw", None),
}


def _within_seed_spread(value_um: float, row: dict, metric: str) -> bool:
    """A fresh draw lies within the seeds' range of their mean: |x - mean| <= worst - least."""
    worst, least, mean = row[metric], row[f"{metric}_least"], row[f"{metric}_mean"]
    return abs(value_um - mean) <= worst - least


@pytest.mark.parametrize("label", FIGURES)
def test_a_quoted_figure_holds_bit_for_bit_or_within_its_seed_spread(label) -> None:
    spec, seeds, rel = FIGURES[label]
    assert spec.label == label
    s = summarize(run(spec))
    recorded = MAIN[label]
    exact, why = same_bits_expected(recorded["versions"], versions(mujoco.__version__))
    if exact:
        assert (s["max_error_mm"], s["rms_error_mm"]) == (recorded["max_error_mm"], recorded["rms_error_mm"]), why
    if seeds is None:
        assert s["max_error_mm"] == pytest.approx(recorded["max_error_mm"], rel=rel)
        assert s["rms_error_mm"] == pytest.approx(recorded["rms_error_mm"], rel=rel)
    else:
        row = SEEDS[seeds]
        for metric, key in (("max_um", "max_error_mm"), ("rms_um", "rms_error_mm")):
            assert _within_seed_spread(s[key] * 1e3, row, metric), (metric, s[key] * 1e3, row, why)


def test_the_main_jobs_seed_lies_within_the_hardware_studys_seeds() -> None:
    """docs/data's two files agree: the main job's seed 0 is one of the study's seeds 0-4 (stale data fails)."""
    for label, (_, seeds, _) in FIGURES.items():
        if seeds is None:
            continue
        row, rec = SEEDS[seeds], MAIN[label]
        for metric, key in (("max_um", "max_error_mm"), ("rms_um", "rms_error_mm")):
            assert row[f"{metric}_least"] <= rec[key] * 1e3 <= row[metric], (label, metric, rec[key], row)


def test_the_spread_check_can_fail() -> None:
    row = {"max_um": 34.0, "max_um_least": 30.0, "max_um_mean": 32.0}
    assert _within_seed_spread(35.9, row, "max_um") and not _within_seed_spread(36.1, row, "max_um")
    assert not _within_seed_spread(27.9, row, "max_um")


def test_bits_are_expected_only_for_the_same_software() -> None:
    here = versions(mujoco.__version__)
    other = {**here, "numpy": "0.0.0"}
    exact, why = same_bits_expected(other, here)
    assert not exact and "numpy 0.0.0 here" in why
    assert same_bits_expected(here, here)[0] == cpu_has_fma()
