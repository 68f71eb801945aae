"""Rotation matrices and small vector products over leading batch dimensions (numpy; never MuJoCo)."""

from __future__ import annotations

import numpy as np

import vgt7sim.libm as libm
import vgt7sim.linalg as la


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


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (faster than np.cross on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def cross_cols(jac: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Column-wise ``J[:, k] x r`` for J of shape (..., 3, n) and r of shape (..., 3)."""
    j0, j1, j2 = jac[..., 0, :], jac[..., 1, :], jac[..., 2, :]
    r0, r1, r2 = r[..., 0, None], r[..., 1, None], r[..., 2, None]
    return np.stack((j1 * r2 - j2 * r1, j2 * r0 - j0 * r2, j0 * r1 - j1 * r0), axis=-2)


def matvec(mat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Matrix-vector products over leading dimensions: (..., i, j) x (..., j) -> (..., i)."""
    return np.einsum("...ij,...j->...i", mat, vec)


def skew(v: np.ndarray) -> np.ndarray:
    """``[v]x`` (..., 3, 3) of vectors (..., 3): ``skew(a) @ b = a x b``."""
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack((np.stack((z, -w, y), -1), np.stack((w, z, -x), -1), np.stack((-y, x, z), -1)), -2)


def exp_so3(omega: np.ndarray) -> np.ndarray:
    """The rotation matrix ``Exp(omega)`` of a rotation vector (3,) [rad] (Rodrigues)."""
    omega = np.asarray(omega, dtype=float)
    th = la.norm(omega)
    k = skew(omega)
    if th < 1e-8:
        return np.eye(3) + k + 0.5 * la.matmul(k, k)
    return np.eye(3) + np.sin(th) / th * k + (1.0 - np.cos(th)) / th**2 * la.matmul(k, k)


def log_so3(rot: np.ndarray) -> np.ndarray:
    """The rotation vector (3,) [rad] of a rotation matrix (inverse of :func:`exp_so3` for angles below pi)."""
    rot = np.asarray(rot, dtype=float)
    cos = np.clip(0.5 * (np.trace(rot) - 1.0), -1.0, 1.0)
    th = libm.arccos(float(cos))
    w = 0.5 * np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    return w if th < 1e-8 else w * th / np.sin(th)


def right_jacobian_so3(omega: np.ndarray) -> np.ndarray:
    """``J_r(omega)``: ``Exp(omega + delta) = Exp(omega) Exp(J_r(omega) delta)`` to first order."""
    omega = np.asarray(omega, dtype=float)
    th = la.norm(omega)
    k = skew(omega)
    if th < 1e-6:
        return np.eye(3) - 0.5 * k + la.matmul(k, k) / 6.0
    return np.eye(3) - (1.0 - np.cos(th)) / th**2 * k + (th - np.sin(th)) / th**3 * la.matmul(k, k)
