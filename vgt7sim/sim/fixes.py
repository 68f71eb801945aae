"""What makes a plan that is not feasible fit (``run --strict``, ``analyze --feasibility``): each candidate planned
and checked (:mod:`vgt7sim.sim.feasibility`)."""

from __future__ import annotations

from dataclasses import replace

from vgt7sim.planning.feasibility import DEFAULT_RESERVE
from vgt7sim.sim.feasibility import check_plan
from vgt7sim.sim.run import shared_plan
from vgt7sim.sim.spec import RunSpec

#: The shares of its feed a slower task is tried at, fastest first (the first that fits is the fix).
SHARES = (0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.25, 0.2, 0.15, 0.1)


def fix_for(spec: RunSpec, *, reserve: float = DEFAULT_RESERVE, plans=None) -> tuple[str, RunSpec | None]:
    """What makes a plan beyond the hardware fit, checked by planning it: the task's feed slowed (the fastest of
    :data:`SHARES` that fits, where the task's timing may change), or the force-optimal plan (where the task leaves
    the self-motion free). Returns ``(advice, the spec that fits or None)``."""
    res = spec.validate()
    get = plans.get if plans is not None else shared_plan  # the process's plans (a fix tried again is kept)
    tried = []
    if spec.redundancy != "forces" and not res.holds_axis:
        forces = replace(spec, redundancy="forces")
        report = check_plan(forces, get(forces), reserve=reserve)
        if report.feasible:
            return "the force-optimal plan fits (--redundancy forces): " + report.line(), forces
        tried.append("the force-optimal plan does not fit either (" + report.line() + ")")
    for share in SHARES:
        slower = res.task.slower(share)
        if slower is None:
            break
        candidate = replace(spec, task=slower)
        report = check_plan(candidate, get(candidate), reserve=reserve)
        if report.feasible:
            describe = getattr(slower, "feed_description", None)  # a task may say what its slower feed is
            detail = f" ({describe()})" if callable(describe) else ""
            return f"the feed at {share:.0%} of the task's fits{detail}: " + report.line(), candidate
    else:
        tried.append(f"a feed at {SHARES[-1]:.0%} of the task's does not fit either")
    return ("nothing tried fits: " + "; ".join(tried) if tried else
            "the task's timing is fixed and its plan holds the tool axis: lighter forces or stronger drives"), None
