"""The one cache of joint plans: runs with equal :attr:`~vgt7sim.sim.spec.RunSpec.plan_key` share a plan (the main
job plans each path once; a study's worker keeps the plan of its last trials)."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

from vgt7sim.planning.planner import JointPlan
from vgt7sim.sim.run import plan_run
from vgt7sim.sim.spec import RunSpec


class PlanCache:
    """Joint plans by the plan key of the runs that use them, the least recently used dropped beyond ``size``.

    Args:
        size: the most plans kept (None: all).
    """

    def __init__(self, size: int | None = None) -> None:
        if size is not None and size < 1:
            raise ValueError(f"a plan cache holds at least one plan, got size {size!r}")
        self.size = size
        self._plans: OrderedDict[tuple, JointPlan] = OrderedDict()

    def __len__(self) -> int:
        return len(self._plans)

    def __contains__(self, spec: RunSpec) -> bool:
        return spec.plan_key in self._plans

    def get(self, spec: RunSpec, *, progress: Callable[[str], None] | None = None) -> JointPlan:
        """The plan of ``spec``: planned (:func:`~vgt7sim.sim.run.plan_run`) unless a run with its key had one."""
        key = spec.plan_key
        if key in self._plans:
            self._plans.move_to_end(key)
            return self._plans[key]
        plan = plan_run(spec, progress=progress)
        self.put(spec, plan)
        return plan

    def put(self, spec: RunSpec, plan: JointPlan) -> None:
        """Keep ``plan`` as the plan of ``spec``'s key (one made elsewhere: the main job's workers plan too)."""
        self._plans[spec.plan_key] = plan
        self._plans.move_to_end(spec.plan_key)
        if self.size is not None and len(self._plans) > self.size:
            self._plans.popitem(last=False)
