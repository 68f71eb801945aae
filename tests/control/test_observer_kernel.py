"""dob-hw's period in one compiled call (vgt7sim.control.kernels.observer_period) against its per-group Python
reference: every series of a run bit for bit, for dob-hw and dob-kf (one group per joint, repacked after its common
pace) under exact joints, a delay, and the quantised, lagged and limited profiles; a variant with groups of its own
keeps the reference."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from vgt7sim import RunSpec, run
from vgt7sim.control.hdob import HardwareObserverControl
from vgt7sim.sim.spec import controller_model, make_controller


def _runs(spec: RunSpec, monkeypatch):
    compiled = run(spec)
    monkeypatch.setattr(HardwareObserverControl, "compiled_period", False)
    reference = run(spec)
    monkeypatch.setattr(HardwareObserverControl, "compiled_period", True)
    return compiled, reference


@pytest.mark.parametrize(("controller", "hardware"), [("dob-hw", "ideal"), ("dob-hw", "budget"), ("dob-kf", "delay"),
                                                      ("dob-kf", "industrial"), ("dob-kf", "budget")])
def test_every_series_is_the_per_group_references_bit_for_bit(controller, hardware, monkeypatch) -> None:
    a, b = _runs(RunSpec(case=2, controller=controller, forces=True, hardware=hardware, duration=0.3), monkeypatch)
    differ = [k for k in a.series if not np.array_equal(np.asarray(a.series[k]), np.asarray(b.series[k]),
                                                           equal_nan=True)]
    assert not differ, differ
    assert np.abs(a.series["disturbance"]).max() > 0  # the observer ran


def test_the_estimate_is_the_same_on_both_paths(monkeypatch) -> None:
    spec = RunSpec(case=2, controller="dob-kf", forces=True, hardware="industrial")
    ctl = make_controller(spec, controller_model(spec), np.random.default_rng(0))
    assert ctl._compiled() is not None
    # dob-kf re-designs its groups at one pace after dob-hw's design: the packed matrices are the new ones
    assert all(ctl._packed[6][j] == g.n and ctl._packed[3][j, :len(g.K)].tolist() == list(g.K)
               for g in ctl.groups for j in g.joints)


def test_a_variant_with_gains_of_its_own_is_packed_with_them(monkeypatch) -> None:
    # examples/controllers/lqg.py:JointLqg replaces dob-hw's groups and their K after dob-hw's design
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples" / "controllers"))
    try:
        from lqg import JointLqg
    finally:
        sys.path.pop(0)
    a, b = _runs(RunSpec(case=2, controller=JointLqg, forces=True, hardware="industrial", duration=0.2), monkeypatch)
    assert np.array_equal(a.series["force"], b.series["force"]) and np.array_equal(a.series["err"], b.series["err"])


def test_a_group_of_another_kind_keeps_the_reference() -> None:
    from vgt7sim.control.hdob import ObserverGroup

    class Other(ObserverGroup):
        def law(self, pred, q_r, v_r, a_r, j_r):
            return 2.0 * super().law(pred, q_r, v_r, a_r, j_r)

    spec = RunSpec(case=2, controller="dob-hw", forces=True, hardware="industrial")
    ctl = make_controller(spec, controller_model(spec), np.random.default_rng(0))
    assert ctl._compiled() is not None
    g = ctl.groups[0]
    ctl.groups = [Other.__new__(Other)] + ctl.groups[1:]
    ctl.groups[0].__dict__.update(g.__dict__)
    assert ctl._compiled() is None
