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

import numpy as np

from vgt7sim.errors import JointLimitError, check_finite_array
from vgt7sim.params import ACTUATED_NAMES, Params
from vgt7sim.vgt import ModuleAngles, ModuleRates, module_angles, module_rates

_EX = np.array([1.0, 0.0, 0.0])
_EY = np.array([0.0, 1.0, 0.0])


# ----------------------------------------------------------------------------- helpers
def rot_x(a) -> np.ndarray:
    """Rotation matrices about x by angle(s) ``a`` [rad], shape ``a.shape + (3, 3)``."""
    return _rot(a, 0)


def rot_y(a) -> np.ndarray:
    """Rotation matrices about y by angle(s) ``a`` [rad]."""
    return _rot(a, 1)


def rot_z(a) -> np.ndarray:
    """Rotation matrices about z by angle(s) ``a`` [rad]."""
    return _rot(a, 2)


def _rot(a, axis: int) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., j, i] = s
    out[..., i, j] = -s
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (faster than np.cross on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def _cross_cols(jac: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Column-wise ``J[:, k] x r`` for J of shape (..., 3, n) and r of shape (..., 3)."""
    j0, j1, j2 = jac[..., 0, :], jac[..., 1, :], jac[..., 2, :]
    r0, r1, r2 = r[..., 0, None], r[..., 1, None], r[..., 2, None]
    return np.stack((j1 * r2 - j2 * r1, j2 * r0 - j0 * r2, j0 * r1 - j1 * r0), axis=-2)


def _matvec(mat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", mat, vec)


def _as_q(q, name: str = "q") -> np.ndarray:
    q = check_finite_array(name, q)
    if q.shape[-1:] != (7,):
        raise ValueError(f"{name} must have shape (..., 7), got {q.shape}")
    return q


def check_limits(q, params: Params, *, tol: float = 1e-12) -> None:
    """Raise :class:`JointLimitError` naming the first coordinate outside its limits.

    Args:
        q: actuated coordinates, shape (..., 7) [m, rad].
        params: parameter set with the limits.
        tol: slack allowed beyond each limit [m, rad].
    """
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
    r1 = _embed1(_centre_local(a1, q[..., 0], m1.b, m1.d))
    r2 = _embed2(_centre_local(a2, q[..., 3], m2.b, m2.d))
    c01 = rot_x(a1.theta)
    c02 = c01 @ rot_y(a2.theta)
    o2 = r1 + _matvec(c01, r2)
    tip = o2 + params.h1 * c02[..., :, 2]
    passive = np.stack((a1.alpha, a1.beta, a1.gamma, a1.theta, a2.alpha, a2.beta, a2.gamma, a2.theta), axis=-1)
    return Pose(q=q, passive=passive, tip=tip, rotation=c02 @ rot_z(q[..., 6]), o1=r1, c01=c01, o2=o2, c02=c02)


# ----------------------------------------------------------------------------- motion
@dataclass(frozen=True)
class _Planar:
    """Jets of one module in its own plane (batch shape B)."""

    ang: ModuleAngles
    jac: ModuleRates        # each field (B, 3): d angle / d (s, v, p)
    vel: ModuleRates        # each field B: angle velocities
    bias: ModuleRates       # each field B: angle accelerations at zero leg acceleration
    legs: tuple[np.ndarray, np.ndarray, np.ndarray]
    legs_d: tuple[np.ndarray, np.ndarray, np.ndarray]


def _planar(q: np.ndarray, qd: np.ndarray, cols: slice, mod, index: int, strict: bool = True) -> _Planar:
    s, v, p = q[..., cols.start], q[..., cols.start + 1], q[..., cols.start + 2]
    sd, vd, pd = qd[..., cols.start], qd[..., cols.start + 1], qd[..., cols.start + 2]
    ang = module_angles(s, v, p, mod.b, mod.d, index=index, strict=strict)
    eye = np.broadcast_to(np.eye(3).reshape((3,) + (1,) * s.ndim + (3,)), (3,) + s.shape + (3,))
    jac = module_rates(ang, s, v, p, eye[0], eye[1], eye[2], mod.d)
    vel = ModuleRates(*(np.einsum("...k,...k->...", getattr(jac, f), np.stack((sd, vd, pd), -1))
                        for f in ("alpha", "beta", "gamma", "theta")))
    bias = module_rates(ang, s, v, p, sd, vd, pd, mod.d, ang_rates=vel)
    return _Planar(ang=ang, jac=jac, vel=vel, bias=bias, legs=(s, v, p), legs_d=(sd, vd, pd))


@dataclass(frozen=True)
class FrameMotion:
    """Pose, velocity Jacobians, velocities and acceleration biases of body frames.

    For N frames and batch shape B: ``pos`` (B, N, 3) [m], ``rot`` (B, N, 3, 3), ``jv`` and
    ``jw`` (B, N, 3, 7) [m per unit q, rad per unit q], ``vel`` (B, N, 3) [m/s], ``omega``
    (B, N, 3) [rad/s], ``bias_v`` (B, N, 3) [m/s^2] and ``bias_w`` (B, N, 3) [rad/s^2], so
    that the frame origin's acceleration is ``jv @ q-ddot + bias_v`` and the angular
    acceleration ``jw @ q-ddot + bias_w``. ``names`` lists the frames.
    """

    names: tuple[str, ...]
    pos: np.ndarray
    rot: np.ndarray
    jv: np.ndarray
    jw: np.ndarray
    vel: np.ndarray
    omega: np.ndarray
    bias_v: np.ndarray
    bias_w: np.ndarray

    def index(self, name: str) -> int:
        """Position of frame ``name`` in the arrays."""
        return self.names.index(name)

    def select(self, names: tuple[str, ...] | list[str]) -> FrameMotion:
        """The same jets for a subset (or a repetition) of the frames, in the given order."""
        idx = [self.index(n) for n in names]
        return FrameMotion(tuple(names), self.pos[..., idx, :], self.rot[..., idx, :, :], self.jv[..., idx, :, :],
                           self.jw[..., idx, :, :], self.vel[..., idx, :], self.omega[..., idx, :],
                           self.bias_v[..., idx, :], self.bias_w[..., idx, :])

    def point(self, local: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Jets of points fixed in each frame.

        Args:
            local: point coordinates in each frame [m], shape (N, 3) (or broadcastable).

        Returns:
            ``(pos, jv, vel, bias)`` of the points, shapes (B, N, 3), (B, N, 3, 7), (B, N, 3), (B, N, 3).
        """
        r = _matvec(self.rot, np.broadcast_to(local, self.pos.shape))
        pos = self.pos + r
        jv = self.jv + _cross_cols(self.jw, r)
        vel = self.vel + _cross(self.omega, r)
        bias = self.bias_v + _cross(self.bias_w, r) + _cross(self.omega, _cross(self.omega, r))
        return pos, jv, vel, bias


#: Trailing (non-batch) dimensions of the fields of a frame tuple
#: (pos, rot, jv, jw, vel, omega, bias_v, bias_w).
_FRAME_NDIM = (1, 2, 2, 2, 1, 1, 1, 1)


def _stack_frames(frames: list[tuple[str, tuple]]) -> FrameMotion:
    names = tuple(n for n, _ in frames)
    parts = zip(*(f for _, f in frames), strict=True)
    arrays = [np.stack(p, axis=-1 - nd) for p, nd in zip(parts, _FRAME_NDIM, strict=True)]
    return FrameMotion(names, *arrays)


def _centre_jets(planar: _Planar, b: float, d: float) -> tuple[np.ndarray, ...]:
    """Jets of the platform centre O = -b + s e^{i alpha} + d e^{i theta} in the module plane.

    Returns:
        ``(O, dO/d(s, v, p), O-dot, bias)``: complex arrays of shapes B, B + (3,), B, B.
    """
    ang, jac, vel, bias = planar.ang, planar.jac, planar.vel, planar.bias
    s, sd = planar.legs[0], planar.legs_d[0]
    e_a, e_t = np.exp(1j * ang.alpha), np.exp(1j * ang.theta)
    pos = -b + s * e_a + d * e_t
    jc = 1j * (s * e_a)[..., None] * jac.alpha + 1j * (d * e_t)[..., None] * jac.theta
    jc[..., 0] += e_a
    vel_c = sd * e_a + 1j * s * vel.alpha * e_a + 1j * d * vel.theta * e_t
    bias_c = (2j * sd * vel.alpha - s * vel.alpha ** 2) * e_a + 1j * s * bias.alpha * e_a \
        + (1j * d * bias.theta - d * vel.theta ** 2) * e_t
    return pos, jc, vel_c, bias_c


def _lift(planar: _Planar, mod, cols: slice, parent: tuple | None, nq: int, shape) -> list[tuple[str, tuple]]:
    """3-D jets of the seven body frames of one module.

    ``parent`` is None for module 1 (the base) or the frame tuple of platform 1 for module 2.
    Frames: platform at O; leg cylinders at their base pivot; rods at the leg's far end;
    body rotation = parent rotation * Rot(normal, in-plane angle).
    """
    b, d = mod.b, mod.d
    ang, jac, vel, bias = planar.ang, planar.jac, planar.vel, planar.bias
    s, v, p = planar.legs
    sd, vd, pd = planar.legs_d
    zeros = np.zeros(shape)

    def full(j3: np.ndarray) -> np.ndarray:
        out = np.zeros(shape + (nq,), dtype=j3.dtype)
        out[..., cols] = j3
        return out

    unit = np.eye(3)
    # In-plane frame jets: (position complex, J complex (..,7), vel complex, bias complex,
    # angle, J_angle (..,7), angle vel, angle bias)
    items = []
    pos, jc, vl, bl = _centre_jets(planar, b, d)
    j = full(jc)
    items.append(("platform", pos, j, vl, bl, ang.theta, full(jac.theta), vel.theta, bias.theta))
    for leg, pivot, angle, ja, va, ba, length, length_d, li in (
        ("s", -b, ang.alpha, jac.alpha, vel.alpha, bias.alpha, s, sd, 0),
        ("v", b, ang.gamma, jac.gamma, vel.gamma, bias.gamma, v, vd, 1),
        ("p", -b, ang.beta, jac.beta, vel.beta, bias.beta, p, pd, 2),
    ):
        e = np.exp(1j * angle)
        jang = full(ja)
        items.append((f"{leg}_cylinder", pivot + zeros + 0j, np.zeros(shape + (nq,), complex), zeros + 0j,
                      zeros + 0j, angle, jang, va, ba))
        pos = pivot + length * e
        j = full(unit[li] * e[..., None] + 1j * (length * e)[..., None] * ja)
        vl = length_d * e + 1j * length * va * e
        bl = (2j * length_d * va - length * va ** 2) * e + 1j * length * ba * e
        items.append((f"{leg}_rod", pos, j, vl, bl, angle, jang, va, ba))

    index = 1 if parent is None else 2
    frames = []
    for name, x, jx, vx, bx, phi, jphi, vphi, bphi in items:
        def emb(z, axis=-1):
            # complex in-plane -> 3-vector in the parent frame
            if index == 1:
                return np.stack((np.zeros_like(z.real), z.real, z.imag), axis=axis)
            return np.stack((-z.real, np.zeros_like(z.real), z.imag), axis=axis)

        normal = _EX if index == 1 else _EY
        rl, jl, vll, bll = emb(x), emb(jx, axis=-2), emb(vx), emb(bx)
        rot_local = rot_x(phi) if index == 1 else rot_y(phi)
        if parent is None:
            pos, rot, jv, vel3, bv = rl, rot_local, jl, vll, bll
            axis_w = np.broadcast_to(normal, shape + (3,))
            jw = axis_w[..., :, None] * jphi[..., None, :]
            omega = axis_w * vphi[..., None]
            bw = axis_w * bphi[..., None]
        else:
            ppos, prot, pjv, pjw, pvel, pom, pbv, pbw = parent
            r = _matvec(prot, rl)
            rv = _matvec(prot, vll)
            pos = ppos + r
            rot = prot @ rot_local
            jv = pjv + _cross_cols(pjw, r) + prot @ jl
            vel3 = pvel + _cross(pom, r) + rv
            bv = pbv + _cross(pbw, r) + _cross(pom, _cross(pom, r)) + 2.0 * _cross(pom, rv) + _matvec(prot, bll)
            axis_w = prot[..., :, 1]
            jw = pjw + axis_w[..., :, None] * jphi[..., None, :]
            omega = pom + axis_w * vphi[..., None]
            bw = pbw + axis_w * bphi[..., None] + _cross(pom, axis_w) * vphi[..., None]
        label = f"platform{index}" if name == "platform" else f"m{index}_{name}"
        frames.append((label, (pos, rot, jv, jw, vel3, omega, bv, bw)))
    return frames


def frame_motion(q, qd, params: Params, *, legs: bool = True, check: bool = True) -> FrameMotion:
    """Jets of every body frame of the mechanism.

    Frames (bodies of the MJCF): ``platform1`` ({1}), module-1 leg cylinders and rods,
    ``platform2`` ({2}), module-2 legs, ``end_effector`` ({3}), and ``tip`` (frame {2}
    moved to P). With ``legs=False`` the leg frames are left out (the paper's lumped model).

    Args:
        q: actuated coordinates, shape (..., 7) [m, rad].
        qd: actuated velocities, shape (..., 7) [m/s, rad/s].
        params: parameter set.
        legs: include the twelve leg frames.
        check: check the joint limits.
    """
    q = _as_q(q)
    qd = _as_q(qd, "qd")
    q, qd = np.broadcast_arrays(q, qd)
    if check:
        check_limits(q, params)
    shape = q.shape[:-1]
    nq = 7
    p1 = _planar(q, qd, slice(0, 3), params.module1, 1)
    p2 = _planar(q, qd, slice(3, 6), params.module2, 2)
    f1 = _lift(p1, params.module1, slice(0, 3), None, nq, shape)
    plat1 = f1[0][1]
    f2 = _lift(p2, params.module2, slice(3, 6), plat1, nq, shape)
    pos2, rot2, jv2, jw2, vel2, om2, bv2, bw2 = f2[0][1]
    # End-effector {3}: {2} turned by psi3 about u3(2).
    axis = rot2[..., :, 2]
    e7 = np.zeros(shape + (nq,))
    e7[..., 6] = 1.0
    rot3 = rot2 @ rot_z(q[..., 6])
    jw3 = jw2 + axis[..., :, None] * e7[..., None, :]
    om3 = om2 + axis * qd[..., 6, None]
    bw3 = bw2 + _cross(om2, axis) * qd[..., 6, None]
    ee = (pos2, rot3, jv2, jw3, vel2, om3, bv2, bw3)
    # Tip: frame {2} translated to P = O2 + h1 u3(2).
    r = params.h1 * axis
    tip = (pos2 + r, rot2, jv2 + _cross_cols(jw2, r), jw2, vel2 + _cross(om2, r), om2,
           bv2 + _cross(bw2, r) + _cross(om2, _cross(om2, r)), bw2)
    frames = [f1[0], f2[0], ("end_effector", ee), ("tip", tip)]
    if legs:
        frames += f1[1:] + f2[1:]
    return _stack_frames(frames)


def tip_position(q, params: Params, *, check: bool = True) -> np.ndarray:
    """Tool-tip position P in {0} [m], shape (..., 3)."""
    return forward_kinematics(q, params, check=check).tip


@dataclass(frozen=True)
class TipJets:
    """Tip position with its Jacobian, velocity and acceleration bias; batch shape B.

    Attributes:
        pos: tip position P [m], shape B + (3,).
        jac: dP/dq, shape B + (3, 7); the psi3 column is zero.
        vel: P-dot = jac q-dot [m/s], B + (3,).
        bias: J-dot q-dot [m/s^2], B + (3,), so that P-ddot = jac q-ddot + bias.
    """

    pos: np.ndarray
    jac: np.ndarray
    vel: np.ndarray
    bias: np.ndarray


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
    q = _as_q(q) if strict else np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if check:
        check_limits(q, params)
    if q.shape == (7,) and qd.shape == (7,):
        from vgt7sim._fast import tip_jets_scalar

        return tip_jets_scalar(q, qd, params, strict=strict)
    return _tip_jets_vectorised(q, qd, params, strict=strict)


def _tip_jets_vectorised(q: np.ndarray, qd: np.ndarray, params: Params, *, strict: bool = True) -> TipJets:
    """The reference (vectorised) implementation of :func:`tip_jets`."""
    q, qd = np.broadcast_arrays(q, qd)
    m1, m2, h1 = params.module1, params.module2, params.h1
    p1 = _planar(q, qd, slice(0, 3), m1, 1, strict)
    p2 = _planar(q, qd, slice(3, 6), m2, 2, strict)
    c1, jc1, vc1, bc1 = _centre_jets(p1, m1.b, m1.d)
    c2, jc2, vc2, bc2 = _centre_jets(p2, m2.b, m2.d)
    t1, jt1, vt1, bt1 = p1.ang.theta, p1.jac.theta, p1.vel.theta, p1.bias.theta
    t2, jt2, vt2, bt2 = p2.ang.theta, p2.jac.theta, p2.vel.theta, p2.bias.theta
    # w = O1 -> P in {1}: (-h(O2) + h1 sin t2, 0, z(O2) + h1 cos t2)
    st2, ct2 = np.sin(t2), np.cos(t2)
    w0 = -c2.real + h1 * st2
    w2 = c2.imag + h1 * ct2
    jw0 = -jc2.real + (h1 * ct2)[..., None] * jt2
    jw2 = jc2.imag - (h1 * st2)[..., None] * jt2
    vw0 = -vc2.real + h1 * ct2 * vt2
    vw2 = vc2.imag - h1 * st2 * vt2
    bw0 = -bc2.real + h1 * (ct2 * bt2 - st2 * vt2 * vt2)
    bw2 = bc2.imag - h1 * (st2 * bt2 + ct2 * vt2 * vt2)
    # P = (0, h(O1), z(O1)) + Rx(t1) w
    st1, ct1 = np.sin(t1), np.cos(t1)
    pos = np.stack((w0, c1.real - st1 * w2, c1.imag + ct1 * w2), axis=-1)
    jac = np.zeros(q.shape[:-1] + (3, 7))
    jac[..., 1, 0:3] = jc1.real - (ct1 * w2)[..., None] * jt1
    jac[..., 2, 0:3] = jc1.imag - (st1 * w2)[..., None] * jt1
    jac[..., 0, 3:6] = jw0
    jac[..., 1, 3:6] = -st1[..., None] * jw2
    jac[..., 2, 3:6] = ct1[..., None] * jw2
    vel = np.stack((vw0, vc1.real - ct1 * w2 * vt1 - st1 * vw2, vc1.imag - st1 * w2 * vt1 + ct1 * vw2), axis=-1)
    bias = np.stack((
        bw0,
        bc1.real - ct1 * w2 * bt1 + st1 * w2 * vt1 * vt1 - 2.0 * ct1 * vt1 * vw2 - st1 * bw2,
        bc1.imag - st1 * w2 * bt1 - ct1 * w2 * vt1 * vt1 - 2.0 * st1 * vt1 * vw2 + ct1 * bw2,
    ), axis=-1)
    return TipJets(pos=pos, jac=jac, vel=vel, bias=bias)


def tip_jacobian(q, params: Params, *, check: bool = True) -> np.ndarray:
    """Tip Jacobian dP/dq, shape (..., 3, 7) [m/m, m/rad]; its last column is zero."""
    q = _as_q(q)
    return tip_jets(q, np.zeros_like(q), params, check=check).jac


def tip_bias(q, qd, params: Params, *, check: bool = True) -> np.ndarray:
    """Tip acceleration bias J-dot q-dot [m/s^2], shape (..., 3)."""
    return tip_jets(q, qd, params, check=check).bias


#: Index pairs (i, j), i < j, of the six leg coordinates (psi3 does not move the tip).
_PAIRS = [(i, j) for i in range(6) for j in range(i + 1, 6)]
_HESS_DIRS = np.concatenate([np.eye(7)[:6], np.array([np.eye(7)[i] + np.eye(7)[j] for i, j in _PAIRS])])


def tip_hessian(q, params: Params, *, check: bool = True, strict: bool = True) -> np.ndarray:
    """Second derivatives of the tip, d^2 P_k / dq_i dq_j, shape (..., 3, 7, 7).

    Exact: the bias ``J-dot q-dot`` is the quadratic form ``q-dot^T H q-dot``, so H follows from
    21 bias evaluations by polarisation.
    """
    q = np.asarray(q, dtype=float)
    bias = tip_jets(q[..., None, :], _HESS_DIRS, params, check=check, strict=strict).bias  # (..., 21, 3)
    diag = bias[..., :6, :]
    hess = np.zeros(q.shape[:-1] + (3, 7, 7))
    for i in range(6):
        hess[..., :, i, i] = diag[..., i, :]
    for k, (i, j) in enumerate(_PAIRS):
        h = 0.5 * (bias[..., 6 + k, :] - diag[..., i, :] - diag[..., j, :])
        hess[..., :, i, j] = h
        hess[..., :, j, i] = h
    return hess


def passive_jacobian(q, params: Params, *, check: bool = True) -> np.ndarray:
    """Jacobian of the passive coordinates w.r.t. q, shape (..., 8, 7) [rad/m]."""
    q = _as_q(q)
    if check:
        check_limits(q, params)
    out = np.zeros(q.shape[:-1] + (8, 7))
    zero = np.zeros_like(q)
    for k, (cols, mod, index) in enumerate(((slice(0, 3), params.module1, 1), (slice(3, 6), params.module2, 2))):
        pl = _planar(q, zero, cols, mod, index)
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
        pl = _planar(q, qd, cols, mod, index)
        legs_dd = [qdd[..., cols.start + i] for i in range(3)]
        acc = module_rates(pl.ang, *pl.legs, *pl.legs_d, mod.d, ang_rates=pl.vel,
                           sdd=legs_dd[0], vdd=legs_dd[1], pdd=legs_dd[2])
        for f in ("alpha", "beta", "gamma", "theta"):
            vals.append(getattr(pl.ang, f))
            vels.append(getattr(pl.vel, f))
            accs.append(getattr(acc, f))
    return np.stack(vals, -1), np.stack(vels, -1), np.stack(accs, -1)
