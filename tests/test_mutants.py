"""The curated mutants of ``mutation/mutants.toml`` stay current: each applies to exactly one place of today's
source, and together they cover every part of the package the issue names. (Whether the suite kills them is
what ``python mutation/run.py`` measures; it takes minutes, so it is not part of this suite.)"""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_mutant_applies_exactly_once_and_names_existing_tests() -> None:
    mutants = tomllib.loads((ROOT / "mutation" / "mutants.toml").read_text())["mutant"]
    assert len(mutants) >= 30
    assert len({m["id"] for m in mutants}) == len(mutants)
    for m in mutants:
        text = (ROOT / m["file"]).read_text()
        assert text.count(m["find"]) == 1, m["id"]
        assert m["replace"] != m["find"], m["id"]
        assert m["tests"] and all((ROOT / t).exists() for t in m["tests"]), m["id"]
    areas = {m["file"].split("/")[1] for m in mutants}
    assert areas >= {"model", "planning", "control", "sim", "tasks", "studies"}
