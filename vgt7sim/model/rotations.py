"""Rotation matrices and small vector products over leading batch dimensions (numpy; never MuJoCo)."""

from __future__ import annotations

import numpy as np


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
