"""run()'s plans kept for the process (vgt7sim.sim.run.shared_plan): a plan of equal key is the same object, equal
to a fresh plan_run's, read-only; a task compared by identity is planned afresh every time."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pytest

from vgt7sim import RunSpec, Task, case_study, run
from vgt7sim.sim import run as run_module
from vgt7sim.sim.run import plan_run, shared_plan


def test_runs_of_one_plan_key_share_one_read_only_plan_equal_to_a_fresh_one() -> None:
    a = RunSpec(case=1, controller="cfc", duration=0.05)
    b = RunSpec(case=1, controller="dob", duration=0.05, seed=3)  # another controller and seed: the same plan
    assert a.plan_key == b.plan_key
    first, second = shared_plan(a), shared_plan(b)
    assert first is second
    fresh = plan_run(a)
    for name in ("t", "q", "qd", "qdd", "r", "rd", "rdd", "multipliers", "at_limit"):
        np.testing.assert_array_equal(getattr(first, name), getattr(fresh, name))
        assert not getattr(first, name).flags.writeable, name
    with pytest.raises(ValueError, match="read-only"):
        first.q[0, 0] = 1.0
    longer = shared_plan(RunSpec(case=1, controller="cfc", duration=0.06))  # another key: its own plan
    assert longer is not first and len(longer) > len(first)


def test_run_plans_once_per_key_and_runs_as_with_a_fresh_plan(monkeypatch) -> None:
    spec = RunSpec(case=1, controller="cfc", duration=0.03)
    fresh = run(spec, plan=plan_run(spec))
    calls = []
    monkeypatch.setattr(run_module, "_SHARED", OrderedDict())  # none kept from another test
    monkeypatch.setattr(run_module, "plan_run", lambda s: calls.append(s) or plan_run(s))
    first, again = run(spec), run(RunSpec(case=1, controller="cfc", duration=0.03, seed=1))
    assert len(calls) == 1  # the second run's plan was the first's
    np.testing.assert_array_equal(first.series["err"], fresh.series["err"])
    assert again.spec.seed == 1


def test_a_task_compared_by_identity_is_planned_every_time() -> None:
    """A plain class's attributes may change between runs while its key (the object) does not: never kept."""

    class Mine(Task):
        name, case = "mine_shared", 1
        path = case_study(1).path

    spec = RunSpec(task=Mine(), controller="cfc", duration=0.02)
    assert run_module._shared_key(spec) is None
    assert shared_plan(spec) is not shared_plan(spec)


def test_the_kept_plans_are_at_most_eight() -> None:
    for i in range(10):
        shared_plan(RunSpec(case=1, controller="cfc", duration=0.01 + 0.001 * i))
    assert len(run_module._SHARED) == 8


def test_a_task_whose_key_cannot_be_hashed_is_planned_and_not_kept() -> None:
    """A frozen dataclass holding an array compares by value but cannot be hashed: planned, never a TypeError."""
    from dataclasses import dataclass, field

    @dataclass(frozen=True)
    class Weighted(Task):
        name: str = "weighted_shared"
        case: int = 1
        weights: np.ndarray = field(default_factory=lambda: np.ones(3))
        path = case_study(1).path

    spec = RunSpec(task=Weighted(), controller="cfc", duration=0.02)
    assert run_module._shared_key(spec) is None
    first = shared_plan(spec)
    assert len(first) == 21 and first is not shared_plan(spec)
