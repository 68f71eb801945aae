"""Whether a plan fits its drives, from the controller's model alone, before anything runs.

Along a joint plan, each actuator must deliver

    F_req(t) = M(q) q-ddot + C(q, q-dot) - J^T(q) f_exp(t)                     (eqs 15-16, the told drive in M, C)

with ``f_exp`` the task's deterministic force on the tool (the cutting force, a payload), and on top
of it the headroom its feedback needs:

    margin_i(t) = 3 sigma_i(t) + A(t) |J_i(q)| + F_c,i (1 - |tanh(q-dot_i / v_c)|) + reserve F_lim,i

``sigma_i`` the standard deviation of the task's random force mapped to the joint (``sqrt(sum_a J_ai^2 var_a)``),
``A`` the amplitude of a bounded force of unknown direction (a lateral force turning with a spindle),
``F_c`` the dry friction the smooth model leaves out near rest (the drive may need all of its breakaway force
there) and ``reserve`` a stated fraction of each actuator's force limit kept for the controller's own corrections
(:data:`DEFAULT_RESERVE`). What the hardware gives at the joint's speed is the least of its force limit and its
motor's torque-speed line (:mod:`vgt7sim.hardware.motor`):

    lo_i(q-dot) = max(-F_lim,i, F_min,i(q-dot_i)),    hi_i(q-dot) = min(F_lim,i, F_max,i(q-dot_i)),

and the headroom is ``min(hi - F_req, F_req - lo) - margin``. A plan is *feasible* when its least headroom is
>= 0 at every sample and joint; *beyond the hardware* when the required force alone, without the margin, is beyond
what the hardware gives somewhere (the plant's limit must bind there); *short of headroom* between the two. The
report says where the headroom is least and which limit binds there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import vgt7sim.libm as libm
from vgt7sim.errors import ParameterError
from vgt7sim.hardware.limits import DriveLimits
from vgt7sim.model.dynamics import COULOMB_VELOCITY, DynamicsModel
from vgt7sim.params import ACTUATED_NAMES

#: The share of each actuator's force limit kept for the controller's corrections [-] (the default rule).
DEFAULT_RESERVE = 0.10
#: How many standard deviations of the task's random force a plan must leave room for [-].
SIGMAS = 3.0


@dataclass(frozen=True)
class ForceEnvelope:
    """The task's force on the tool along a plan, as the feasibility check takes it (never seen by a controller).

    Attributes:
        expected: the deterministic force (N, 3) [N] in {0}.
        variance: the variance of the random force per axis of {0} (3,) [N^2].
        bounded: the amplitude of a bounded force of any direction (N,) [N] (0: none).
    """

    expected: np.ndarray
    variance: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bounded: np.ndarray | None = None

    @classmethod
    def none(cls, n: int) -> ForceEnvelope:
        """No force on the tool over ``n`` samples."""
        return cls(expected=np.zeros((n, 3)))


@dataclass(frozen=True)
class Feasibility:
    """A plan against its drives (module docstring).

    Attributes:
        feasible: every sample and joint keeps its headroom (True where the hardware has no limit).
        t: the plan's sample times (N,) [s].
        required: the required force F_req (N, 7) [N, N m].
        margin: the headroom asked on top of it (N, 7) [N, N m].
        lo, hi: what the hardware gives at the plan's speeds (N, 7) [N, N m].
        headroom: ``min(hi - F_req, F_req - lo) - margin`` (N, 7) [N, N m].
        reserve: the share of each force limit kept for the controller [-].
        rule: the rule in words (for reports).
        motor_binds: where the motor's line sets the binding side (N, 7) bool.
        scale: each actuator's force at rest (7,) [N, N m] (1 where unlimited): the headroom is compared across
            joints as a share of it.
    """

    feasible: bool
    t: np.ndarray
    required: np.ndarray
    margin: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    headroom: np.ndarray
    reserve: float
    rule: str
    motor_binds: np.ndarray
    scale: np.ndarray

    @property
    def share(self) -> np.ndarray:
        """The headroom as a share of each actuator's force at rest (N, 7) [-]."""
        return self.headroom / self.scale

    @property
    def least(self) -> tuple[float, float, str]:
        """``(headroom [N, N m], time [s], joint)`` where the headroom is least as a share of the joint's force at
        rest."""
        k, j = np.unravel_index(int(np.argmin(self.share)), self.headroom.shape)
        return float(self.headroom[k, j]), float(self.t[k]), ACTUATED_NAMES[j]

    @property
    def beyond(self) -> bool:
        """Whether the required force alone, without the margin, is beyond what the hardware gives somewhere (the
        plant's limit must bind there); a plan that is not :attr:`feasible` but not beyond is *short of headroom*
        (it binds if the task's random force and the controller's corrections ask for the margin)."""
        return bool((np.minimum(self.hi - self.required, self.required - self.lo) < 0).any())

    @property
    def verdict(self) -> str:
        """``feasible``, ``short of headroom`` or ``beyond the hardware``."""
        return "feasible" if self.feasible else "beyond the hardware" if self.beyond else "short of headroom"

    @property
    def fraction_short(self) -> float:
        """The share of samples at which some joint lacks its headroom [-]."""
        return float((self.headroom < 0).any(axis=1).mean())

    @property
    def why(self) -> str:
        """At the least headroom: what the joint needs and what binds, in one sentence."""
        _, t, name = self.least
        k = int(np.argmin(np.abs(self.t - t)))
        j = ACTUATED_NAMES.index(name)
        f, m = self.required[k, j], self.margin[k, j]
        up = self.hi[k, j] - f <= f - self.lo[k, j]
        side = self.hi[k, j] if up else self.lo[k, j]
        unit = "N m" if j == 6 else "N"
        binds = "the motor's torque-speed line" if self.motor_binds[1 if up else 0, k, j] else "the force limit"
        return (f"{name} needs {f:+.1f} {unit} and {m:.1f} {unit} of headroom at t = {t:.3f} s; {binds} gives "
                f"{side:+.1f} {unit} there")

    def summary(self) -> dict:
        """JSON-ready: the verdict, the least headroom, where, why, and the rule."""
        if not np.isfinite(self.headroom).any():
            return {"feasible": True, "verdict": "feasible", "limited": False, "rule": self.rule}
        h, t, name = self.least
        return {"feasible": self.feasible, "verdict": self.verdict, "limited": True, "least_headroom": h,
                "least_headroom_share": float(self.share.min()), "at_s": t, "joint": name,
                "why": self.why, "short_fraction": self.fraction_short, "reserve": self.reserve, "rule": self.rule,
                "peak_required": [float(x) for x in np.abs(self.required).max(axis=0)]}

    def line(self) -> str:
        """One line for a run's output."""
        if not np.isfinite(self.headroom).any():
            return "feasible: the hardware has no force limit"
        h, t, name = self.least
        unit = "N m" if name == ACTUATED_NAMES[6] else "N"
        if self.feasible:
            return (f"feasible: least headroom {h:.1f} {unit} ({self.share.min():.0%} of {name}'s force at rest, "
                    f"t = {t:.3f} s) under {self.rule}")
        return (f"{self.verdict}: {self.why} (short by {-h:.1f} {unit}; in {self.fraction_short:.1%} of the "
                f"plan's samples) under {self.rule}")


def check_reserve(reserve: float) -> float:
    """``reserve`` checked: a finite share of the force limit in [0, 1)."""
    if isinstance(reserve, bool) or not isinstance(reserve, int | float) or not (math.isfinite(reserve)
                                                                                 and 0.0 <= reserve < 1.0):
        raise ParameterError(f"the feasibility reserve must be a share of the force limit in [0, 1), got {reserve!r}")
    return float(reserve)


def headroom_asked(model: DynamicsModel, q: np.ndarray, qd: np.ndarray, limits: DriveLimits, variance=(0.0,) * 3,
                   bounded: np.ndarray | None = None, reserve: float = DEFAULT_RESERVE) -> np.ndarray:
    """The margin a plan must keep at ``(q, q-dot)`` (N, 7) each (module docstring) (N, 7) [N, N m]."""
    jt = np.swapaxes(model.terms(q, np.zeros_like(q), check=False).tip_jacobian, -1, -2)  # J^T (N, 7, 3)
    var = np.asarray(variance, dtype=float)
    jj = jt * jt  # summed over the three axes in one order (elementwise: no kernel's rounding)
    margin = SIGMAS * np.sqrt(jj[..., 0] * var[0] + jj[..., 1] * var[1] + jj[..., 2] * var[2])
    if bounded is not None:
        margin = margin + np.asarray(bounded, dtype=float)[:, None] * np.linalg.norm(jt, axis=2)
    margin = margin + np.asarray(limits.coulomb, dtype=float) * (1.0 - np.abs(libm.tanh(qd / COULOMB_VELOCITY)))
    static = limits.static_limit
    return margin + reserve * np.where(np.isfinite(static), static, 0.0)


def feasibility(model: DynamicsModel, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                limits: DriveLimits, envelope: ForceEnvelope | None = None, *,
                reserve: float = DEFAULT_RESERVE) -> Feasibility:
    """The plan ``(t, q, q-dot, q-ddot)`` (N,), (N, 7) x 3 against ``limits`` (module docstring).

    Args:
        model: the controller's dynamics model (with the drive it is told).
        envelope: the task's force on the tool along the plan (None: none).
        reserve: the share of each force limit kept for the controller [-].
    """
    reserve = check_reserve(reserve)
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    n = len(q)
    env = envelope if envelope is not None else ForceEnvelope.none(n)
    expected = np.asarray(env.expected, dtype=float)
    if expected.shape != (n, 3):
        raise ParameterError(f"the expected tool force must be of shape ({n}, 3) [N], got shape {expected.shape}")
    if not np.isfinite(expected).all():
        k = int(np.flatnonzero(~np.isfinite(expected).all(axis=1))[0])
        raise ParameterError(f"the expected tool force must be finite [N], got {expected[k].tolist()} at sample {k}")
    required = model.inverse(q, qd, qdd, expected, check=False)
    margin = headroom_asked(model, q, qd, limits, env.variance, env.bounded, reserve)
    static = limits.static_limit
    lo, hi, motor = limits.bounds(qd)
    headroom = np.minimum(hi - required, required - lo) - margin
    feasible = bool((headroom >= 0).all()) if limits.limited else True
    rule = f"{SIGMAS:g} sigma of the task's random force and a {reserve:.0%} reserve"
    return Feasibility(feasible=feasible, t=np.asarray(t, dtype=float), required=required, margin=margin, lo=lo,
                       hi=hi, headroom=headroom, reserve=reserve, rule=rule, motor_binds=motor,
                       scale=np.where(np.isfinite(static), static, 1.0))
