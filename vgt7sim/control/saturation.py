"""What a controller does with a command beyond its drives (the limits it knows from its ``Setup``: the force
limits and the motors' torque-speed line, :class:`vgt7sim.hardware.limits.DriveLimits`): two ways to meet them.

- ``clip``: each joint's force clipped to its limits on its own (the task-space direction of the command is lost:
  a leg held at its limit while the others carry on turns the tip's acceleration).
- ``task``: the forces within the limits closest to the command in the tip's acceleration, then in the joints':
  the small QP

      min_F  |J M^-1 (F - F_c)|^2 + w |M^-1 (F - F_c)|^2   subject to  F_min <= F <= F_max,

  ``J`` the tip's Jacobian, ``M`` the model's mass matrix, ``w`` (:data:`JOINT_WEIGHT`) the weight of the joints'
  acceleration error (which the redundancy lets the tip's give way to). Where the tip's commanded acceleration can
  be had within the limits, it is (the 4 redundant directions absorb the excess); where it cannot, the tip's
  acceleration is the nearest one that can. Solved exactly by a primal active-set method on the 7 bounds
  (:func:`box_qp`), in a few iterations, with :mod:`vgt7sim.linalg`'s kernels (the same bits on every CPU).

Either way the acceleration the controller remembers as applied is that of the force it sends (anti-windup).
"""

from __future__ import annotations

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.errors import ParameterError

__all__ = ["JOINT_WEIGHT", "SATURATION_MODES", "box_qp", "task_weight"]

SATURATION_MODES = ("clip", "task")
#: The weight of the joints' acceleration error against the tip's in the ``task`` QP [m^2]: 1e-4 m^2, the tip's
#: error of 1 m/s^2 weighs as much as the joints' of 100 m/s^2 (the legs' Jacobian entries are of order 1).
JOINT_WEIGHT = 1e-4


def task_weight(mass: np.ndarray, jacobian: np.ndarray, joint_weight: float = JOINT_WEIGHT) -> np.ndarray:
    """The QP's Hessian ``M^-1 (J^T J + w I) M^-1`` (7, 7), from the mass matrix (7, 7) and the tip's Jacobian
    (3, 7)."""
    minv = la.inv(mass)
    jm = la.matmul(jacobian, minv)
    h = la.matmul(jm.T, jm) + joint_weight * la.matmul(minv.T, minv)
    return 0.5 * (h + h.T)


def box_qp(h: np.ndarray, target: np.ndarray, lo: np.ndarray, hi: np.ndarray,
           max_iterations: int = 100) -> np.ndarray:
    """``argmin (x - target)^T h (x - target)`` subject to ``lo <= x <= hi``, ``h`` symmetric positive definite
    (n, n): the exact solution by a primal active-set method started from ``clip(target, lo, hi)``.

    Raises:
        ParameterError: the shapes do not agree, ``target`` or ``h`` is not finite, a bound pair is not an interval,
            or the method does not finish in ``max_iterations`` (it
            finishes in at most a few times n on a positive definite ``h``).
    """
    h, lo, hi, target = (np.asarray(a, dtype=float) for a in (h, lo, hi, target))
    n = target.shape[0] if target.ndim == 1 else -1
    if n < 0 or lo.shape != target.shape or hi.shape != target.shape or h.shape != (n, n):
        raise ParameterError(f"box_qp: shapes h {h.shape}, target {target.shape}, lo {lo.shape}, hi {hi.shape} do not "
                             "agree (expected (n, n), (n,), (n,), (n,))")
    for name, a in (("target", target), ("h", h)):
        if not np.isfinite(a).all():
            raise ParameterError(f"box_qp: {name} has a non-finite entry at {np.argwhere(~np.isfinite(a))[0].tolist()}")
    if np.any(~(lo <= hi)):
        i = int(np.flatnonzero(~(lo <= hi))[0])
        raise ParameterError(f"box_qp: bound {i} is not an interval [{float(lo[i])!r}, {float(hi[i])!r}]")
    x = np.clip(target, lo, hi)
    # the working set: -1 at the lower bound, +1 at the upper, 0 free
    fixed = np.where(x <= lo, -1, 0) + np.where((x >= hi) & (x > lo), 1, 0)
    # multipliers below this are zero (round-off): the cost's scale at the target
    tol = 1e-12 * float(np.max(np.abs(h))) * (1.0 + float(np.max(np.abs(target))))
    at_minimum = False  # x minimises the cost with the working set's bounds held
    for _ in range(max_iterations):
        free = np.flatnonzero(fixed == 0)
        step = np.zeros(n)
        if free.size and not at_minimum:
            grad = la.matmul(h, x - target)  # the gradient / 2
            step[free] = -la.solve(h[np.ix_(free, free)], grad[free])
        if at_minimum or not free.size:
            at_minimum = False
            grad = la.matmul(h, x - target)
            # at a lower bound the cost must rise inward (grad >= 0), at an upper bound grad <= 0
            wrong = np.where(fixed == -1, -grad, 0.0) + np.where(fixed == 1, grad, 0.0)
            i = int(np.argmax(wrong))
            if wrong[i] <= tol:
                return x
            fixed[i] = 0  # release the bound whose multiplier has the wrong sign
            continue
        # the longest step along `step` that stays within the bounds; the first bound met joins the working set
        alpha, block = la.step_to_bounds(x, step, lo, hi, free)
        x = x + alpha * step
        at_minimum = block < 0
        if block >= 0:
            x[block] = hi[block] if step[block] > 0 else lo[block]
            fixed[block] = 1 if step[block] > 0 else -1
    raise ParameterError(f"box_qp: no solution after {max_iterations} iterations (is h positive definite?)")
