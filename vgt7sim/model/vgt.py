"""Closed-form kinematics of one planar variable-geometry-truss module (paper eqs 1-4).

In the module's own plane, with in-plane horizontal axis h and vertical axis z, points are
complex numbers ``h + i z``:

* base pivots ``A0 = -b`` and ``B0 = +b``;
* leg ``s`` from A0 to A11 at angle ``alpha``, leg ``v`` from B0 to B11 at angle ``gamma``,
  diagonal leg ``p`` from A0 to B11 at angle ``beta``;
* top platform A11 -> B11 of length ``2 d`` at angle ``theta``; its centre ``O = A11 + d e^{i theta}``.

Loop closure: ``2b + v e^{i gamma} = p e^{i beta}`` (eqs 1-2) and
``s e^{i alpha} + 2d e^{i theta} = p e^{i beta}`` (eqs 3-4).
Assembly branch (spec): ``0 < beta < pi`` and ``0 < phi < pi`` with ``alpha = beta + phi``.

Everything here is vectorised over leading batch dimensions and never touches MuJoCo.
Velocities and accelerations come from differentiating the loop equations in time, so the
acceleration "bias" (the part of the acceleration not proportional to the leg accelerations)
is exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import vgt7sim.libm as libm
from vgt7sim.errors import AssemblyError


@dataclass(frozen=True)
class ModuleAngles:
    """Passive angles of one module [rad]; each array has the batch shape of the legs."""

    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    theta: np.ndarray


@dataclass(frozen=True)
class ModuleRates:
    """Time derivatives of the passive angles [rad/s] (or [rad/s^2] for accelerations)."""

    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    theta: np.ndarray


def _first_bad(mask: np.ndarray) -> tuple[int, ...]:
    idx = np.argwhere(mask)[0]
    return tuple(int(i) for i in idx)


def module_angles(s, v, p, b: float, d: float, *, index: int = 1, strict: bool = True) -> ModuleAngles:
    """Passive angles of a module from its leg lengths, on the spec's assembly branch.

    Args:
        s, v, p: leg lengths [m], arrays of one common batch shape.
        b: half base width [m].
        d: half top width [m].
        index: module number (1 or 2), used only in error messages.
        strict: raise for legs that cannot be assembled; if False, such entries come out NaN
            (for batched solvers that handle them themselves).

    Returns:
        The angles alpha, beta, gamma, theta [rad].

    Raises:
        AssemblyError: if the triangle (2b, v, p) or (s, 2d, p) does not exist strictly.
    """
    s, v, p = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (s, v, p)))
    cos_beta = (4.0 * b * b + p * p - v * v) / (4.0 * b * p)
    cos_phi = (s * s + p * p - 4.0 * d * d) / (2.0 * s * p)
    for cosine, sides in () if not strict else (
        (cos_beta, f"(2b = {2 * b:.6g}, v{index}, p{index})"),
        (cos_phi, f"(s{index}, 2d = {2 * d:.6g}, p{index})"),
    ):
        bad = ~(np.abs(cosine) < 1.0)
        if np.any(bad):
            i = _first_bad(bad) if bad.ndim else ()
            where = f" at batch index {i}" if i else ""
            raise AssemblyError(
                f"module {index} cannot be assembled{where}: s{index} = {float(s[i]):.9g} m, "
                f"v{index} = {float(v[i]):.9g} m, p{index} = {float(p[i]):.9g} m; the triangle {sides} "
                f"does not exist (each side must be shorter than the sum of the other two)"
            )
    if not strict:
        cos_beta = np.where(np.abs(cos_beta) < 1.0, cos_beta, np.nan)
        cos_phi = np.where(np.abs(cos_phi) < 1.0, cos_phi, np.nan)
    beta = libm.arccos(cos_beta)
    phi = libm.arccos(cos_phi)
    alpha = beta + phi
    pc, ps = p * np.cos(beta), p * np.sin(beta)
    gamma = libm.arctan2(ps, pc - 2.0 * b)
    theta = libm.arctan2(ps - s * np.sin(alpha), pc - s * np.cos(alpha))
    return ModuleAngles(alpha=alpha, beta=beta, gamma=gamma, theta=theta)


def module_rates(
    ang: ModuleAngles,
    s, v, p,
    sd, vd, pd,
    d: float,
    *,
    ang_rates: ModuleRates | None = None,
    sdd=0.0, vdd=0.0, pdd=0.0,
) -> ModuleRates:
    """Angle velocities, or angle accelerations, of a module.

    Called without ``ang_rates`` it returns the angle velocities for leg rates ``(sd, vd, pd)``
    [m/s]; the result is linear in them, so passing unit directions (an extra trailing axis)
    gives Jacobian columns. Called with ``ang_rates`` (the angle velocities of the same
    motion) it returns the angle accelerations for leg accelerations ``(sdd, vdd, pdd)``
    [m/s^2]; with zero leg accelerations that is the bias.

    Args:
        ang: the module's angles (batch shape B).
        s, v, p: leg lengths [m], shape B.
        sd, vd, pd: leg velocities [m/s], shape B, or B + (k,) for k directions at once
            (then they must have exactly that full shape).
        d: half top width [m].
        ang_rates: angle velocities of the motion, for the acceleration level.
        sdd, vdd, pdd: leg accelerations [m/s^2] (acceleration level only).
    """
    if ang_rates is not None and np.ndim(sd) > np.ndim(ang.alpha):
        raise ValueError("acceleration level takes one motion, not a set of directions")
    extra = np.ndim(sd) - np.ndim(ang.alpha)

    def ex(x):
        x = np.asarray(x)
        return x.reshape(x.shape + (1,) * extra) if extra > 0 else x

    alpha, beta, gamma, theta = (ex(a) for a in (ang.alpha, ang.beta, ang.gamma, ang.theta))
    s, v, p = ex(s), ex(v), ex(p)
    delta = beta - gamma
    eps = alpha - theta
    kappa = beta - theta
    sin_d, cos_d = np.sin(delta), np.cos(delta)
    sin_e, cos_e = np.sin(eps), np.cos(eps)
    e_kappa = np.exp(1j * kappa)
    e_eps = np.exp(1j * eps)

    if ang_rates is None:
        # Triangle (2b, v, p): p' e^{i delta} + i p beta' e^{i delta} = v' + i v gamma'.
        w = pd * np.exp(1j * delta) - vd
        betad = w.real / (p * sin_d)
        gammad = (p * betad * cos_d + w.imag) / v
        k = (pd + 1j * p * betad) * e_kappa - sd * e_eps
        alphad = -k.real / (s * sin_e)
        thetad = (k.imag - s * alphad * cos_e) / (2.0 * d)
        return ModuleRates(alpha=alphad, beta=betad, gamma=gammad, theta=thetad)

    ad, bd, gd, td = ang_rates.alpha, ang_rates.beta, ang_rates.gamma, ang_rates.theta
    big_p = pdd + 2j * pd * bd - p * bd * bd
    big_v = vdd + 2j * vd * gd - v * gd * gd
    w = big_p * np.exp(1j * delta) - big_v
    betadd = w.real / (p * sin_d)
    gammadd = (p * betadd * cos_d + w.imag) / v
    k = (pdd + 2j * pd * bd + 1j * p * betadd - p * bd * bd) * e_kappa \
        - (sdd + 2j * sd * ad - s * ad * ad) * e_eps + 2.0 * d * td * td
    alphadd = -k.real / (s * sin_e)
    thetadd = (k.imag - s * alphadd * cos_e) / (2.0 * d)
    return ModuleRates(alpha=alphadd, beta=betadd, gamma=gammadd, theta=thetadd)



@dataclass(frozen=True)
class PlanarJets:
    """Jets of one module in its own plane (batch shape B): angles, their Jacobians w.r.t. the legs, velocities
    and biases (accelerations at zero leg acceleration), with the legs and their rates."""

    ang: ModuleAngles
    jac: ModuleRates        # each field (B, 3): d angle / d (s, v, p)
    vel: ModuleRates        # each field B: angle velocities
    bias: ModuleRates       # each field B: angle accelerations at zero leg acceleration
    legs: tuple[np.ndarray, np.ndarray, np.ndarray]
    legs_d: tuple[np.ndarray, np.ndarray, np.ndarray]


def planar_jets(q: np.ndarray, qd: np.ndarray, cols: slice, mod, index: int, strict: bool = True) -> PlanarJets:
    """The jets of the module whose legs are ``q[..., cols]`` (shape (..., 7) arrays; ``mod`` its Module)."""
    s, v, p = q[..., cols.start], q[..., cols.start + 1], q[..., cols.start + 2]
    sd, vd, pd = qd[..., cols.start], qd[..., cols.start + 1], qd[..., cols.start + 2]
    ang = module_angles(s, v, p, mod.b, mod.d, index=index, strict=strict)
    eye = np.broadcast_to(np.eye(3).reshape((3,) + (1,) * s.ndim + (3,)), (3,) + s.shape + (3,))
    jac = module_rates(ang, s, v, p, eye[0], eye[1], eye[2], mod.d)
    vel = ModuleRates(*(np.einsum("...k,...k->...", getattr(jac, f), np.stack((sd, vd, pd), -1))
                        for f in ("alpha", "beta", "gamma", "theta")))
    bias = module_rates(ang, s, v, p, sd, vd, pd, mod.d, ang_rates=vel)
    return PlanarJets(ang=ang, jac=jac, vel=vel, bias=bias, legs=(s, v, p), legs_d=(sd, vd, pd))


def centre_jets(planar: PlanarJets, b: float, d: float) -> tuple[np.ndarray, ...]:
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
