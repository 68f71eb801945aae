"""The tool axis as a task: the end-effector's axis u3 of frame {3}, held with the tip position.

The spec's orientation is ``C03 = Rx(theta1) Ry(theta2) Rz(psi3)``, so the axis

    u3 = Rx(theta1) Ry(theta2) e3 = (sin theta2, -sin theta1 cos theta2, cos theta1 cos theta2)

depends on the platform angles theta1 (module 1's legs) and theta2 (module 2's legs) only. A unit vector
``a`` with ``a_z > 0`` is held exactly when ``theta1 = atan2(-a_y, a_z)`` and ``theta2 = asin(a_x)``: two more
equality constraints beside ``P(q) = r``. With them eq 12 has 5 constraints on 7 coordinates; psi3 turns the
tool about its own axis and moves neither, so one self-motion of the legs is left to the joint-limit cost.

:class:`TaskJets` stacks the constraint values ``c(q) = (P(q), theta1(q), theta2(q))`` with their Jacobian and
acceleration bias; :func:`task_hessian` gives their exact second derivatives by polarisation, as
:func:`vgt7sim.model.kinematics.tip_hessian` does for the tip. Never imports MuJoCo.

The *tilt* of an axis is its angle from u3 of {0} (``cos tilt = a_z``), its *azimuth* the direction it leans
to, ``atan2(a_y, a_x)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import vgt7sim.libm as libm
from vgt7sim.errors import ParameterError, check_finite_array
from vgt7sim.model.kinematics import POLARISATION_DIRECTIONS, polarise, tip_hessian, tip_jets
from vgt7sim.model.vgt import planar_jets
from vgt7sim.params import Params

#: Tolerance on the norm of a tool axis given by a user [-].
UNIT_TOL = 1e-6


def check_axis(axis, name: str = "axis") -> np.ndarray:
    """``axis`` (..., 3) normalised, or :class:`ParameterError` if it is not finite, not a unit vector within
    :data:`UNIT_TOL`, or does not point into the upper half space (a_z > 0, where theta1, theta2 are unique)."""
    a = check_finite_array(name, axis)
    if a.shape[-1:] != (3,):
        raise ParameterError(f"{name} must have shape (..., 3) (a unit vector in {{0}}), got {a.shape}")
    norm = np.linalg.norm(a, axis=-1)
    if np.any(np.abs(norm - 1.0) > UNIT_TOL):
        bad = float(np.ravel(norm)[np.argmax(np.ravel(np.abs(norm - 1.0)))])
        raise ParameterError(f"{name} must be a unit vector, got one of norm {bad:.9g}")
    if np.any(a[..., 2] <= 0.0):
        raise ParameterError(f"{name} must point upwards (a_z > 0: a tilt under 90 degrees), got a_z = "
                             f"{float(np.min(a[..., 2])):.6g}")
    return a / norm[..., None]


def axis_angles(axis) -> np.ndarray:
    """The platform angles (theta1, theta2) [rad] that hold the unit axis ``axis`` (..., 3); shape (..., 2)."""
    a = check_axis(axis)
    return np.stack((libm.arctan2(-a[..., 1], a[..., 2]), libm.arcsin(np.clip(a[..., 0], -1.0, 1.0))), axis=-1)


def tool_axis(angles) -> np.ndarray:
    """The axis u3 of {3} (..., 3) for platform angles ``angles`` = (theta1, theta2) (..., 2) [rad]."""
    th = np.asarray(angles, dtype=float)
    t1, t2 = th[..., 0], th[..., 1]
    return np.stack((np.sin(t2), -np.sin(t1) * np.cos(t2), np.cos(t1) * np.cos(t2)), axis=-1)


def tilt_azimuth(axis) -> tuple[np.ndarray, np.ndarray]:
    """Tilt from u3 of {0} and azimuth ``atan2(a_y, a_x)`` of a unit axis (..., 3), both [rad]."""
    a = np.asarray(axis, dtype=float)
    return libm.arccos(np.clip(a[..., 2], -1.0, 1.0)), libm.arctan2(a[..., 1], a[..., 0])


def axis_from_tilt(tilt, azimuth) -> np.ndarray:
    """The unit axis (..., 3) of a tilt and an azimuth [rad]."""
    tilt, azimuth = np.asarray(tilt, dtype=float), np.asarray(azimuth, dtype=float)
    return np.stack((np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)), axis=-1)


@dataclass(frozen=True)
class TaskJets:
    """The constraint values of eq 12's task with their Jacobian and bias; batch shape B, m = 3 or 5.

    Attributes:
        value: ``(P, theta1, theta2)`` (or ``P`` alone), shape B + (m,) [m, rad].
        jac: d value / dq, B + (m, 7).
        bias: J-dot q-dot, B + (m,) [m/s^2, rad/s^2].
    """

    value: np.ndarray
    jac: np.ndarray
    bias: np.ndarray


def _angle_jets(q: np.ndarray, qd: np.ndarray, params: Params, strict: bool) -> tuple[np.ndarray, ...]:
    """theta1, theta2 with their Jacobian and bias: shapes B + (2,), B + (2, 7), B + (2,)."""
    q, qd = np.broadcast_arrays(np.asarray(q, float), np.asarray(qd, float))
    jac = np.zeros(q.shape[:-1] + (2, 7))
    val, bias = [], []
    for k, (cols, mod, index) in enumerate(((slice(0, 3), params.module1, 1), (slice(3, 6), params.module2, 2))):
        pl = planar_jets(q, qd, cols, mod, index, strict)
        val.append(pl.ang.theta)
        bias.append(pl.bias.theta)
        jac[..., k, cols] = pl.jac.theta
    return np.stack(val, -1), jac, np.stack(bias, -1)


def task_jets(q, qd, params: Params, *, with_axis: bool, strict: bool = True) -> TaskJets:
    """The task's constraint values, Jacobian and bias at ``q`` moving at ``qd`` (broadcast, shape (..., 7)).

    Without the axis this is the tip alone (``tip_jets``, bit for bit).
    """
    tj = tip_jets(q, qd, params, check=False, strict=strict)
    if not with_axis:
        return TaskJets(value=tj.pos, jac=tj.jac, bias=tj.bias)
    th, jth, bth = _angle_jets(q, qd, params, strict)
    return TaskJets(value=np.concatenate((tj.pos, th), -1), jac=np.concatenate((tj.jac, jth), -2),
                    bias=np.concatenate((tj.bias, bth), -1))


def task_hessian(q, params: Params, *, with_axis: bool, strict: bool = True) -> np.ndarray:
    """Exact second derivatives of the task's constraints, shape (..., m, 7, 7).

    The platform angles' bias is the quadratic form ``q-dot^T H q-dot``, so their Hessians follow from 21 bias
    evaluations by polarisation (:func:`vgt7sim.model.kinematics.polarise`; psi3 moves neither).
    """
    q = np.asarray(q, dtype=float)
    h_tip = tip_hessian(q, params, check=False, strict=strict)
    if not with_axis:
        return h_tip
    bias = _angle_jets(q[..., None, :], POLARISATION_DIRECTIONS, params, strict)[2]  # (..., 21, 2)
    return np.concatenate((h_tip, polarise(bias)), axis=-3)
