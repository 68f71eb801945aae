"""Jets of every body frame of the VGT-7: pose, velocity Jacobians and acceleration biases (the reference).

The generic rigid-body composition the virtual-work dynamics are built on (:mod:`vgt7sim.model.dynamics`):
each body frame is its parent's frame turned by a planar angle and moved along its module plane, so a point
fixed in it has ``a = J q-ddot + b`` with the exact bias ``b``. Batched over leading dimensions; never imports
MuJoCo. The tip is frame {2} moved by h1 along u3(2); the closed form of :mod:`vgt7sim.model.jets` is tested
against it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.model.kinematics import _as_q, check_limits
from vgt7sim.model.rotations import cross, cross_cols, matvec, rot_x, rot_y, rot_z
from vgt7sim.model.vgt import PlanarJets, centre_jets, planar_jets
from vgt7sim.params import Params

_EX = np.array([1.0, 0.0, 0.0])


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
        r = matvec(self.rot, np.broadcast_to(local, self.pos.shape))
        pos = self.pos + r
        jv = self.jv + cross_cols(self.jw, r)
        vel = self.vel + cross(self.omega, r)
        bias = self.bias_v + cross(self.bias_w, r) + cross(self.omega, cross(self.omega, r))
        return pos, jv, vel, bias


#: Trailing (non-batch) dimensions of the fields of a frame tuple
#: (pos, rot, jv, jw, vel, omega, bias_v, bias_w).
_FRAME_NDIM = (1, 2, 2, 2, 1, 1, 1, 1)


def _stack_frames(frames: list[tuple[str, tuple]]) -> FrameMotion:
    names = tuple(n for n, _ in frames)
    parts = zip(*(f for _, f in frames), strict=True)
    arrays = [np.stack(p, axis=-1 - nd) for p, nd in zip(parts, _FRAME_NDIM, strict=True)]
    return FrameMotion(names, *arrays)


def _lift(planar: PlanarJets, mod, cols: slice, parent: tuple | None, nq: int, shape) -> list[tuple[str, tuple]]:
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
    pos, jc, vl, bl = centre_jets(planar, b, d)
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

        rl, jl, vll, bll = emb(x), emb(jx, axis=-2), emb(vx), emb(bx)
        rot_local = rot_x(phi) if index == 1 else rot_y(phi)
        if parent is None:
            pos, rot, jv, vel3, bv = rl, rot_local, jl, vll, bll
            axis_w = np.broadcast_to(_EX, shape + (3,))  # module 1 turns about u1 of {0}
            jw = axis_w[..., :, None] * jphi[..., None, :]
            omega = axis_w * vphi[..., None]
            bw = axis_w * bphi[..., None]
        else:
            ppos, prot, pjv, pjw, pvel, pom, pbv, pbw = parent
            r = matvec(prot, rl)
            rv = matvec(prot, vll)
            pos = ppos + r
            rot = la.matmul(prot, rot_local)
            jv = pjv + cross_cols(pjw, r) + la.matmul(prot, jl)
            vel3 = pvel + cross(pom, r) + rv
            bv = pbv + cross(pbw, r) + cross(pom, cross(pom, r)) + 2.0 * cross(pom, rv) + matvec(prot, bll)
            axis_w = prot[..., :, 1]  # module 2 turns about u2 of {1}
            jw = pjw + axis_w[..., :, None] * jphi[..., None, :]
            omega = pom + axis_w * vphi[..., None]
            bw = pbw + axis_w * bphi[..., None] + cross(pom, axis_w) * vphi[..., None]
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
    p1 = planar_jets(q, qd, slice(0, 3), params.module1, 1)
    p2 = planar_jets(q, qd, slice(3, 6), params.module2, 2)
    f1 = _lift(p1, params.module1, slice(0, 3), None, nq, shape)
    plat1 = f1[0][1]
    f2 = _lift(p2, params.module2, slice(3, 6), plat1, nq, shape)
    pos2, rot2, jv2, jw2, vel2, om2, bv2, bw2 = f2[0][1]
    # End-effector {3}: {2} turned by psi3 about u3(2).
    axis = rot2[..., :, 2]
    e7 = np.zeros(shape + (nq,))
    e7[..., 6] = 1.0
    rot3 = la.matmul(rot2, rot_z(q[..., 6]))
    jw3 = jw2 + axis[..., :, None] * e7[..., None, :]
    om3 = om2 + axis * qd[..., 6, None]
    bw3 = bw2 + cross(om2, axis) * qd[..., 6, None]
    ee = (pos2, rot3, jv2, jw3, vel2, om3, bv2, bw3)
    # Tip: frame {2} translated to P = O2 + h1 u3(2).
    r = params.h1 * axis
    tip = (pos2 + r, rot2, jv2 + cross_cols(jw2, r), jw2, vel2 + cross(om2, r), om2,
           bv2 + cross(bw2, r) + cross(om2, cross(om2, r)), bw2)
    frames = [f1[0], f2[0], ("end_effector", ee), ("tip", tip)]
    if legs:
        frames += f1[1:] + f2[1:]
    return _stack_frames(frames)
