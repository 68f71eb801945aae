"""Forward kinematics, Jacobians and acceleration kinematics of the VGT-7 (paper eqs 1-11).

Pure numpy on the paper's equations; MuJoCo is never imported here (architecture rule 1).
Every function takes the actuated coordinates ``q = (s1, v1, p1, s2, v2, p2, psi3)``
[m, m, m, m, m, m, rad] with optional leading batch dimensions, shape ``(..., 7)``.

Frames (spec "Stacking"): module 1 lies in the u2-u3 plane of {0} (in-plane h = +u2);
frame {1} sits at O1 with ``C01 = Rx(theta1)``. Module 2 stands on platform 1 in the u1-u3
plane of {1}, mirrored (h = -u1(1)); frame {2} sits at O2 with ``C12 = Ry(theta2)``; frame
{3} is {2} turned by psi3 about u3(2). The tool tip is ``P = O2 + h1 u3(2)``.

Besides poses this module gives, for any body of the mechanism, the velocity Jacobians and
the acceleration bias (the part of the acceleration that is not ``J q-ddot``), which the
inverse kinematics and the virtual-work dynamics are built on (:func:`body_motion`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.errors import JointLimitError, ParameterError, check_finite_array
from vgt7sim.model.jets import PlatformJets, TipJets, compose_tip, tip_position
from vgt7sim.model.kernels import limits, tip_jets_scalar, within_limits
from vgt7sim.model.rotations import matvec, rot_x, rot_y, rot_z
from vgt7sim.model.vgt import ModuleAngles, PlanarJets, centre_jets, module_angles, module_rates, planar_jets
from vgt7sim.params import ACTUATED_NAMES, Params


def _as_q(q, name: str = "q") -> np.ndarray:
    q = check_finite_array(name, q)
    if q.shape[-1:] != (7,):
        raise ParameterError(f"{name} must have shape (..., 7) (s1, v1, p1, s2, v2, p2, psi3), got {q.shape}")
    return q


def check_limits(q, params: Params, *, tol: float = 1e-12) -> None:
    """Raise :class:`JointLimitError` naming the first coordinate outside its limits.

    Args:
        q: actuated coordinates, shape (..., 7) [m, rad].
        params: parameter set with the limits.
        tol: slack allowed beyond each limit [m, rad].
    """
    if type(q) is np.ndarray and q.shape == (7,) and q.dtype == np.float64:  # the hot path: one configuration
        lo, hi = limits(params)
        if within_limits(la.kernel_array(q), lo, hi, tol):
            return
    q = _as_q(q)
    lo, hi = params.lower, params.upper
    bad = (q < lo - tol) | (q > hi + tol)
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        j = idx[-1]
        raise JointLimitError(ACTUATED_NAMES[j], float(q[idx]), float(lo[j]), float(hi[j]))


# ----------------------------------------------------------------------------- poses
@dataclass(frozen=True)
class Pose:
    """Result of :func:`forward_kinematics`; arrays carry the batch shape of ``q``.

    Attributes:
        q: actuated coordinates [m, rad], shape (..., 7).
        passive: ``(alpha1, beta1, gamma1, theta1, alpha2, beta2, gamma2, theta2)`` [rad], (..., 8).
        tip: tool-tip position P in {0} [m], shape (..., 3).
        rotation: orientation of the end-effector, C03 = Rx(theta1) Ry(theta2) Rz(psi3), (..., 3, 3).
        o1: origin of frame {1} (platform-1 centre) in {0} [m], (..., 3).
        c01: orientation of {1}, (..., 3, 3).
        o2: origin of frame {2} (platform-2 centre) in {0} [m], (..., 3).
        c02: orientation of {2}, (..., 3, 3).
    """

    q: np.ndarray
    passive: np.ndarray
    tip: np.ndarray
    rotation: np.ndarray
    o1: np.ndarray
    c01: np.ndarray
    o2: np.ndarray
    c02: np.ndarray


def _modules(q: np.ndarray, params: Params) -> tuple[ModuleAngles, ModuleAngles]:
    m1, m2 = params.module1, params.module2
    a1 = module_angles(q[..., 0], q[..., 1], q[..., 2], m1.b, m1.d, index=1)
    a2 = module_angles(q[..., 3], q[..., 4], q[..., 5], m2.b, m2.d, index=2)
    return a1, a2


class _Centre(NamedTuple):
    """A platform's angle [rad] and centre (h, z) in its module plane [m], as :func:`tip_position` reads them."""

    theta: np.ndarray
    ch: np.ndarray
    cz: np.ndarray


def _centre_local(ang: ModuleAngles, s, b: float, d: float) -> np.ndarray:
    """Platform centre in the module plane as (h, z) [m], shape (..., 2)."""
    h = -b + s * np.cos(ang.alpha) + d * np.cos(ang.theta)
    z = s * np.sin(ang.alpha) + d * np.sin(ang.theta)
    return np.stack((h, z), axis=-1)


def _embed1(hz: np.ndarray) -> np.ndarray:
    """Module-1 plane (h, z) to {0}: (0, h, z)."""
    return np.stack((np.zeros_like(hz[..., 0]), hz[..., 0], hz[..., 1]), axis=-1)


def _embed2(hz: np.ndarray) -> np.ndarray:
    """Module-2 plane (h, z) to {1}: (-h, 0, z) (mirrored, paper eq 10)."""
    return np.stack((-hz[..., 0], np.zeros_like(hz[..., 0]), hz[..., 1]), axis=-1)


def passive_joints(q, params: Params, *, check: bool = True) -> np.ndarray:
    """Passive coordinates from the actuated ones, in closed form.

    Args:
        q: actuated coordinates, shape (..., 7) [m, rad].
        params: parameter set.
        check: raise :class:`JointLimitError` if ``q`` is outside the limits.

    Returns:
        ``(alpha1, beta1, gamma1, theta1, alpha2, beta2, gamma2, theta2)`` [rad], shape (..., 8).

    Raises:
        JointLimitError: a coordinate outside its limits (when ``check``).
        AssemblyError: a module whose leg triple cannot be assembled.
    """
    q = _as_q(q)
    if check:
        check_limits(q, params)
    a1, a2 = _modules(q, params)
    return np.stack((a1.alpha, a1.beta, a1.gamma, a1.theta, a2.alpha, a2.beta, a2.gamma, a2.theta), axis=-1)


def forward_kinematics(q, params: Params, *, check: bool = True) -> Pose:
    """Tip position, end-effector orientation and platform frames (paper eqs 5-11).

    Args:
        q: actuated coordinates, shape (..., 7) [m, rad].
        params: parameter set.
        check: raise :class:`JointLimitError` if ``q`` is outside the limits.
    """
    q = _as_q(q)
    if check:
        check_limits(q, params)
    a1, a2 = _modules(q, params)
    m1, m2 = params.module1, params.module2
    hz1, hz2 = _centre_local(a1, q[..., 0], m1.b, m1.d), _centre_local(a2, q[..., 3], m2.b, m2.d)
    r1, r2 = _embed1(hz1), _embed2(hz2)
    c01 = rot_x(a1.theta)
    c02 = la.matmul(c01, rot_y(a2.theta))
    o2 = r1 + matvec(c01, r2)
    tip = np.stack(tip_position(_Centre(a1.theta, hz1[..., 0], hz1[..., 1]), _Centre(a2.theta, hz2[..., 0], hz2[..., 1]),
                                params.h1, sin=np.sin, cos=np.cos), axis=-1)
    passive = np.stack((a1.alpha, a1.beta, a1.gamma, a1.theta, a2.alpha, a2.beta, a2.gamma, a2.theta), axis=-1)
    return Pose(q=q, passive=passive, tip=tip, rotation=la.matmul(c02, rot_z(q[..., 6])), o1=r1, c01=c01, o2=o2, c02=c02)


# ----------------------------------------------------------------------------- motion
def tip_jets(q, qd, params: Params, *, check: bool = True, strict: bool = True) -> TipJets:
    """Fast path for the tool tip alone (used by the inverse kinematics).

    Equal to the ``tip`` frame of :func:`frame_motion` (tested), at a fraction of the cost.
    ``q`` and ``qd`` broadcast against each other (a set of directions ``qd`` at one ``q``
    gives the tip Hessian by polarisation, see :func:`tip_hessian`).

    Args:
        q: actuated coordinates, shape (..., 7) [m, rad].
        qd: actuated velocities, shape (..., 7) [m/s, rad/s].
        params: parameter set.
        check: check the joint limits.
        strict: raise for unassemblable legs; if False those entries are NaN.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if q.shape == (7,) and qd.shape == (7,):  # compiled; a non-finite input gets its named error there
        if check:
            check_limits(q, params)
        return tip_jets_scalar(q, qd, params, strict=strict)
    if strict:
        q = _as_q(q)
    if check:
        check_limits(q, params)
    return _tip_jets_vectorised(q, qd, params, strict=strict)


def _platform(planar: PlanarJets, b: float, d: float) -> PlatformJets:
    """The platform jets of one module (vectorised), in the form :func:`compose_tip` reads."""
    c, jc, vc, bc = centre_jets(planar, b, d)
    jt = planar.jac.theta
    return PlatformJets(theta=planar.ang.theta, j_theta=(jt[..., 0], jt[..., 1], jt[..., 2]), v_theta=planar.vel.theta,
                        b_theta=planar.bias.theta, ch=c.real, cz=c.imag,
                        j_ch=(jc.real[..., 0], jc.real[..., 1], jc.real[..., 2]),
                        j_cz=(jc.imag[..., 0], jc.imag[..., 1], jc.imag[..., 2]),
                        v_ch=vc.real, v_cz=vc.imag, b_ch=bc.real, b_cz=bc.imag)


def _tip_jets_vectorised(q: np.ndarray, qd: np.ndarray, params: Params, *, strict: bool = True) -> TipJets:
    """The vectorised implementation of :func:`tip_jets`: the closed form of :func:`compose_tip` on arrays."""
    q, qd = np.broadcast_arrays(q, qd)
    m1, m2 = params.module1, params.module2
    pl1 = _platform(planar_jets(q, qd, slice(0, 3), m1, 1, strict), m1.b, m1.d)
    pl2 = _platform(planar_jets(q, qd, slice(3, 6), m2, 2, strict), m2.b, m2.d)
    pos, rows, vel, bias = compose_tip(pl1, pl2, params.h1, sin=np.sin, cos=np.cos)
    jac = np.zeros(q.shape[:-1] + (3, 7))
    for i, row in enumerate(rows):
        for j, entry in enumerate(row):
            jac[..., i, j] = entry
    return TipJets(pos=np.stack(pos, axis=-1), jac=jac, vel=np.stack(vel, axis=-1), bias=np.stack(bias, axis=-1))


def tip_jacobian(q, params: Params, *, check: bool = True) -> np.ndarray:
    """Tip Jacobian dP/dq, shape (..., 3, 7) [m/m, m/rad]; its last column is zero."""
    q = _as_q(q)
    return tip_jets(q, np.zeros_like(q), params, check=check).jac


def tip_bias(q, qd, params: Params, *, check: bool = True) -> np.ndarray:
    """Tip acceleration bias J-dot q-dot [m/s^2], shape (..., 3)."""
    return tip_jets(q, qd, params, check=check).bias


#: Index pairs (i, j), i < j, of the six leg coordinates (psi3 does not move the tip).
_PAIRS = [(i, j) for i in range(6) for j in range(i + 1, 6)]
#: The 21 directions q-dot of the polarisation: the six legs' unit vectors, then the sum of each pair.
POLARISATION_DIRECTIONS = np.concatenate([np.eye(7)[:6], np.array([np.eye(7)[i] + np.eye(7)[j] for i, j in _PAIRS])])


def polarise(bias: np.ndarray) -> np.ndarray:
    """Hessians from acceleration biases by polarisation.

    The bias of any function c(q) of the legs is the quadratic form ``q-dot^T H q-dot``; so its value along the
    :data:`POLARISATION_DIRECTIONS` gives H: ``H_ii = b(e_i)``, ``H_ij = (b(e_i + e_j) - b(e_i) - b(e_j)) / 2``.

    Args:
        bias: the biases along the 21 directions, shape (..., 21, m).

    Returns:
        d^2 c_k / dq_i dq_j, shape (..., m, 7, 7) (zero in psi3's row and column).
    """
    diag = bias[..., :6, :]
    hess = np.zeros(bias.shape[:-2] + (bias.shape[-1], 7, 7))
    for i in range(6):
        hess[..., :, i, i] = diag[..., i, :]
    for k, (i, j) in enumerate(_PAIRS):
        h = 0.5 * (bias[..., 6 + k, :] - diag[..., i, :] - diag[..., j, :])
        hess[..., :, i, j] = h
        hess[..., :, j, i] = h
    return hess


def tip_hessian(q, params: Params, *, check: bool = True, strict: bool = True) -> np.ndarray:
    """Second derivatives of the tip, d^2 P_k / dq_i dq_j, shape (..., 3, 7, 7).

    Exact: the bias ``J-dot q-dot`` is the quadratic form ``q-dot^T H q-dot``, so H follows from
    21 bias evaluations by polarisation (:func:`polarise`).
    """
    q = np.asarray(q, dtype=float)
    return polarise(tip_jets(q[..., None, :], POLARISATION_DIRECTIONS, params, check=check, strict=strict).bias)


def passive_jacobian(q, params: Params, *, check: bool = True) -> np.ndarray:
    """Jacobian of the passive coordinates w.r.t. q, shape (..., 8, 7) [rad/m]."""
    q = _as_q(q)
    if check:
        check_limits(q, params)
    out = np.zeros(q.shape[:-1] + (8, 7))
    zero = np.zeros_like(q)
    for k, (cols, mod, index) in enumerate(((slice(0, 3), params.module1, 1), (slice(3, 6), params.module2, 2))):
        pl = planar_jets(q, zero, cols, mod, index)
        for i, f in enumerate(("alpha", "beta", "gamma", "theta")):
            out[..., 4 * k + i, cols] = getattr(pl.jac, f)
    return out


def passive_motion(q, qd, qdd, params: Params, *, check: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Passive coordinates with their velocities and accelerations.

    Args:
        q, qd, qdd: actuated positions [m, rad], velocities and accelerations, shape (..., 7).
        params: parameter set.

    Returns:
        ``(passive, passive_d, passive_dd)``, each shape (..., 8), in [rad], [rad/s], [rad/s^2].
    """
    q, qd, qdd = (_as_q(x, n) for x, n in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    if check:
        check_limits(q, params)
    vals, vels, accs = [], [], []
    for cols, mod, index in ((slice(0, 3), params.module1, 1), (slice(3, 6), params.module2, 2)):
        pl = planar_jets(q, qd, cols, mod, index)
        legs_dd = [qdd[..., cols.start + i] for i in range(3)]
        acc = module_rates(pl.ang, *pl.legs, *pl.legs_d, mod.d, ang_rates=pl.vel,
                           sdd=legs_dd[0], vdd=legs_dd[1], pdd=legs_dd[2])
        for f in ("alpha", "beta", "gamma", "theta"):
            vals.append(getattr(pl.ang, f))
            vels.append(getattr(pl.vel, f))
            accs.append(getattr(acc, f))
    return np.stack(vals, -1), np.stack(vels, -1), np.stack(accs, -1)
