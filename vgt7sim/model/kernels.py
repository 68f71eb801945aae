"""Compiled (numba) kernels of the one-configuration kinematics and lumped dynamics: the control loop's hot path.

The module jets (eqs 1-11 and their derivatives), the tip closed form of :func:`vgt7sim.model.jets.compose_tip`,
the frame and COM jets, the virtual work of eqs 13-15 and CFC's law (eq 20), written as nopython kernels on small
float64 arrays: numpy's per-call overhead, not arithmetic, dominates a single 7-vector. The vectorised numpy functions
(:func:`vgt7sim.model.kinematics.tip_jets` on a batch, :meth:`~vgt7sim.model.dynamics.DynamicsModel.terms_reference`)
stay the reference: the tests hold these kernels to them within 1e-12 relative at random configurations.

Compiled with ``cache=True`` (the machine code is kept in ``__pycache__`` between runs) and ``nogil=True``
(a kernel may run in a thread beside the loop). Every kernel returns a status instead of raising: 0 when both
modules assemble, 1 or 2 naming the module that cannot, 3 for a non-finite result; the Python wrappers turn that
into the named error.

Module-jet layout (:func:`module_jets`, 18 floats): theta, j_theta (3), v_theta, b_theta, ch, cz, j_ch (3),
j_cz (3), v_ch, v_cz, b_ch, b_cz (the :class:`~vgt7sim.model.jets.PlatformJets` fields, in that order).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vgt7sim.errors import AssemblyError, check_finite_array
from vgt7sim.linalg import kernel_array
from vgt7sim.model.jets import DynamicsTerms, TipJets
from vgt7sim.model.vgt import module_angles

_OPTS = {"cache": True, "nogil": True, "error_model": "numpy"}

#: frame index of each body of the lumped set, in :func:`lumped_terms`'s frame order
FRAME_INDEX = {"platform1": 0, "platform2": 1, "end_effector": 2}


@njit(**_OPTS)
def module_jets(s, v, p, sd, vd, pd, b, d, out):  # pragma: no cover - compiled
    """Platform jets of one module into ``out`` (18,); False when the legs cannot be assembled."""
    cb = (4.0 * b * b + p * p - v * v) / (4.0 * b * p)
    cf = (s * s + p * p - 4.0 * d * d) / (2.0 * s * p)
    if not (abs(cb) < 1.0 and abs(cf) < 1.0):
        return False
    beta = math.acos(cb)
    alpha = beta + math.acos(cf)
    sbeta, cbeta = math.sin(beta), math.cos(beta)
    pc, ps = p * cbeta, p * sbeta
    gamma = math.atan2(ps, pc - 2.0 * b)
    sa, ca = math.sin(alpha), math.cos(alpha)
    theta = math.atan2(ps - s * sa, pc - s * ca)
    st, ct = math.sin(theta), math.cos(theta)
    delta, eps, kappa = beta - gamma, alpha - theta, beta - theta
    sd_, cd_ = math.sin(delta), math.cos(delta)
    se, ce = math.sin(eps), math.cos(eps)
    sk, ck = math.sin(kappa), math.cos(kappa)
    psd, ssd = p * sd_, s * se
    jb = (0.0, -1.0 / psd, cd_ / psd)
    jg = (p * cd_ * jb[0] / v, p * cd_ * jb[1] / v, (p * cd_ * jb[2] + sd_) / v)
    ja0 = -(0.0 - p * sk * jb[0] - ce) / ssd
    ja1 = -(0.0 - p * sk * jb[1] - 0.0) / ssd
    ja2 = -(ck - p * sk * jb[2] - 0.0) / ssd
    jt0 = ((0.0 + p * ck * jb[0] - se) - s * ce * ja0) / (2.0 * d)
    jt1 = ((0.0 + p * ck * jb[1] - 0.0) - s * ce * ja1) / (2.0 * d)
    jt2 = ((sk + p * ck * jb[2] - 0.0) - s * ce * ja2) / (2.0 * d)
    va = ja0 * sd + ja1 * vd + ja2 * pd
    vb = jb[1] * vd + jb[2] * pd
    vg = jg[0] * sd + jg[1] * vd + jg[2] * pd
    vt = jt0 * sd + jt1 * vd + jt2 * pd
    rew = -p * vb * vb * cd_ - 2.0 * pd * vb * sd_ + v * vg * vg  # (gamma's own bias is not needed downstream)
    bb = rew / psd
    a_, b_ = -p * vb * vb, 2.0 * pd * vb + p * bb
    c_, d_ = -s * va * va, 2.0 * sd * va
    rek = a_ * ck - b_ * sk - (c_ * ce - d_ * se) + 2.0 * d * vt * vt
    imk = a_ * sk + b_ * ck - (c_ * se + d_ * ce)
    ba = -rek / ssd
    bt = (imk - s * ba * ce) / (2.0 * d)
    out[0], out[1], out[2], out[3], out[4], out[5] = theta, jt0, jt1, jt2, vt, bt
    out[6] = -b + s * ca + d * ct
    out[7] = s * sa + d * st
    out[8] = ca - s * sa * ja0 - d * st * jt0
    out[9] = 0.0 - s * sa * ja1 - d * st * jt1
    out[10] = 0.0 - s * sa * ja2 - d * st * jt2
    out[11] = sa + s * ca * ja0 + d * ct * jt0
    out[12] = 0.0 + s * ca * ja1 + d * ct * jt1
    out[13] = 0.0 + s * ca * ja2 + d * ct * jt2
    out[14] = out[8] * sd + out[9] * vd + out[10] * pd
    out[15] = out[11] * sd + out[12] * vd + out[13] * pd
    c2, d2 = -s * va * va, 2.0 * sd * va
    out[16] = c2 * ca - d2 * sa - s * sa * ba - d * st * bt - d * vt * vt * ct
    out[17] = c2 * sa + d2 * ca + s * ca * ba + d * ct * bt - d * vt * vt * st
    return True


@njit(**_OPTS)
def both_modules(q, qd, b1, d1, b2, d2, m1, m2):  # pragma: no cover - compiled
    """Module jets of both modules into ``m1``, ``m2``; status 0, or the module (1, 2) that cannot assemble."""
    if not module_jets(q[0], q[1], q[2], qd[0], qd[1], qd[2], b1, d1, m1):
        return 1
    if not module_jets(q[3], q[4], q[5], qd[3], qd[4], qd[5], b2, d2, m2):
        return 2
    return 0


@njit(**_OPTS)
def compose_tip(m1, m2, h1, pos, jac, vel, bias):  # pragma: no cover - compiled
    """Tip position, Jacobian (3, 7), velocity and bias from two module jets (the closed form of ``jets.compose_tip``)."""
    st2, ct2 = math.sin(m2[0]), math.cos(m2[0])
    st1, ct1 = math.sin(m1[0]), math.cos(m1[0])
    w0, w2 = -m2[6] + h1 * st2, m2[7] + h1 * ct2
    vt2, bt2 = m2[4], m2[5]
    vw0 = -m2[14] + h1 * ct2 * vt2
    vw2 = m2[15] - h1 * st2 * vt2
    bw0 = -m2[16] + h1 * (ct2 * bt2 - st2 * vt2 * vt2)
    bw2 = m2[17] - h1 * (st2 * bt2 + ct2 * vt2 * vt2)
    vt1, bt1 = m1[4], m1[5]
    pos[0], pos[1], pos[2] = w0, m1[6] - st1 * w2, m1[7] + ct1 * w2
    jac[:, :] = 0.0
    for x in range(3):
        jw0 = -m2[8 + x] + h1 * ct2 * m2[1 + x]
        jw2 = m2[11 + x] - h1 * st2 * m2[1 + x]
        jac[0, 3 + x] = jw0
        jac[1, x] = m1[8 + x] - ct1 * w2 * m1[1 + x]
        jac[1, 3 + x] = -st1 * jw2
        jac[2, x] = m1[11 + x] - st1 * w2 * m1[1 + x]
        jac[2, 3 + x] = ct1 * jw2
    vel[0], vel[1], vel[2] = vw0, m1[14] - ct1 * w2 * vt1 - st1 * vw2, m1[15] - st1 * w2 * vt1 + ct1 * vw2
    bias[0] = bw0
    bias[1] = m1[16] - ct1 * w2 * bt1 + st1 * w2 * vt1 * vt1 - 2.0 * ct1 * vt1 * vw2 - st1 * bw2
    bias[2] = m1[17] - st1 * w2 * bt1 - ct1 * w2 * vt1 * vt1 - 2.0 * st1 * vt1 * vw2 + ct1 * bw2


@njit(**_OPTS)
def _finite(a):  # pragma: no cover - compiled
    for x in a.flat:
        if not math.isfinite(x):
            return False
    return True


@njit(**_OPTS)
def tip_kernel(q, qd, geom):  # pragma: no cover - compiled
    """``(status, pos (3,), jac (3, 7), vel (3,), bias (3,))`` of the tool tip at one configuration.

    ``geom`` is :func:`geometry`'s array; status 0, 1 or 2 (that module cannot assemble; NaN outputs) or
    3 (a non-finite output from a non-finite input).
    """
    m1, m2 = np.empty(18), np.empty(18)
    pos, jac, vel, bias = np.full(3, np.nan), np.full((3, 7), np.nan), np.full(3, np.nan), np.full(3, np.nan)
    status = both_modules(q, qd, geom[0], geom[1], geom[2], geom[3], m1, m2)
    if status == 0:
        compose_tip(m1, m2, geom[4], pos, jac, vel, bias)
        if not (_finite(pos) and _finite(jac) and _finite(vel) and _finite(bias)):
            status = 3
    return status, pos, jac, vel, bias


@njit(**_OPTS)
def _cross(a, b, out):  # pragma: no cover - compiled
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(**_OPTS)
def frame_jets(m1, m2, psi, psid, rot, jo, jw, w, bo, bw):  # pragma: no cover - compiled
    """Rotation (3, 3), origin and angular Jacobians (3, 7), angular velocity, origin and angular bias (3,) of the
    frames {1} platform1, {2} platform2 and {3} end_effector (leading index 0, 1, 2 of every output)."""
    st1, ct1 = math.sin(m1[0]), math.cos(m1[0])
    st2, ct2 = math.sin(m2[0]), math.cos(m2[0])
    sp, cp = math.sin(psi), math.cos(psi)
    r2 = rot[1]
    rot[0, 0, 0], rot[0, 0, 1], rot[0, 0, 2] = 1.0, 0.0, 0.0
    rot[0, 1, 0], rot[0, 1, 1], rot[0, 1, 2] = 0.0, ct1, -st1
    rot[0, 2, 0], rot[0, 2, 1], rot[0, 2, 2] = 0.0, st1, ct1
    r2[0, 0], r2[0, 1], r2[0, 2] = ct2, 0.0, st2
    r2[1, 0], r2[1, 1], r2[1, 2] = st1 * st2, ct1, -st1 * ct2
    r2[2, 0], r2[2, 1], r2[2, 2] = -ct1 * st2, st1, ct1 * ct2
    for k in range(3):
        rot[2, k, 0] = r2[k, 0] * cp + r2[k, 1] * sp
        rot[2, k, 1] = -r2[k, 0] * sp + r2[k, 1] * cp
        rot[2, k, 2] = r2[k, 2]
    vt1, bt1, vt2, bt2 = m1[4], m1[5], m2[4], m2[5]
    w[0, 0], w[0, 1], w[0, 2] = vt1, 0.0, 0.0
    bw[0, 0], bw[0, 1], bw[0, 2] = bt1, 0.0, 0.0
    bo[0, 0], bo[0, 1], bo[0, 2] = 0.0, m1[16], m1[17]
    r = np.array((-m2[6], -st1 * m2[7], ct1 * m2[7]))
    rl_v = np.array((-m2[14], -st1 * m2[15], ct1 * m2[15]))
    t1, t2, t3, u = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    _cross(bw[0], r, t1)
    _cross(w[0], r, u)
    _cross(w[0], u, t2)
    _cross(w[0], rl_v, t3)
    bo[1, 0] = bo[0, 0] + t1[0] + t2[0] + 2.0 * t3[0] + -m2[16]
    bo[1, 1] = bo[0, 1] + t1[1] + t2[1] + 2.0 * t3[1] + -st1 * m2[17]
    bo[1, 2] = bo[0, 2] + t1[2] + t2[2] + 2.0 * t3[2] + ct1 * m2[17]
    for k in range(3):  # (plain loops instead of array assignment: a fraction of the compile time)
        bo[2, k] = bo[1, k]
    a2 = np.array((0.0, ct1, st1))
    w[1, 0], w[1, 1], w[1, 2] = vt1, ct1 * vt2, st1 * vt2
    _cross(w[0], a2, u)
    bw[1, 0], bw[1, 1], bw[1, 2] = bt1 + u[0] * vt2, ct1 * bt2 + u[1] * vt2, st1 * bt2 + u[2] * vt2
    a3 = np.array((r2[0, 2], r2[1, 2], r2[2, 2]))
    _cross(w[1], a3, u)
    for k in range(3):
        w[2, k] = w[1, k] + a3[k] * psid
        bw[2, k] = bw[1, k] + u[k] * psid
    jo[:, :, :] = 0.0
    jw[:, :, :] = 0.0
    for x in range(3):
        jo[0, 1, x], jo[0, 2, x] = m1[8 + x], m1[11 + x]
        jo[1, 0, 3 + x] = -m2[8 + x]
        jo[1, 1, x] = m1[8 + x] - r[2] * m1[1 + x]
        jo[1, 1, 3 + x] = -st1 * m2[11 + x]
        jo[1, 2, x] = m1[11 + x] + r[1] * m1[1 + x]
        jo[1, 2, 3 + x] = ct1 * m2[11 + x]
        jw[0, 0, x] = m1[1 + x]
        jw[1, 0, x] = m1[1 + x]
        jw[1, 1, 3 + x] = ct1 * m2[1 + x]
        jw[1, 2, 3 + x] = st1 * m2[1 + x]
    for k in range(3):
        for x in range(7):
            jo[2, k, x] = jo[1, k, x]
            jw[2, k, x] = jw[1, k, x]
    for k in range(3):
        jw[2, k, 6] = a3[k]


@njit(**_OPTS)
def _virtual_work(rot, jc, jw, w, bc, bw, mass, inertia, gravity, mm, vel, grav):  # pragma: no cover - compiled
    """Add one body's share of M, C_vel and C_grav (eqs 13-15) to ``mm``, ``vel``, ``grav``."""
    ri, iw = np.zeros((3, 3)), np.zeros((3, 3))   # world inertia R I R^T (plain loops: no BLAS call for 3x3)
    for i in range(3):
        for j in range(3):
            for k in range(3):
                ri[i, j] += rot[i, k] * inertia[k, j]
    for i in range(3):
        for j in range(3):
            for k in range(3):
                iw[i, j] += ri[i, k] * rot[j, k]
    iww, tq, u = np.zeros(3), np.zeros(3), np.empty(3)
    iwjw = np.zeros((3, 7))
    for i in range(3):
        for k in range(3):
            iww[i] += iw[i, k] * w[k]
            tq[i] += iw[i, k] * bw[k]
            for j in range(7):
                iwjw[i, j] += iw[i, k] * jw[k, j]
    _cross(w, iww, u)
    for k in range(3):
        tq[k] += u[k]
    for i in range(7):
        for j in range(7):
            acc = 0.0
            for k in range(3):
                acc += mass * jc[k, i] * jc[k, j] + jw[k, i] * iwjw[k, j]
            mm[i, j] += acc
        vi = 0.0
        for k in range(3):
            vi += mass * jc[k, i] * bc[k] + jw[k, i] * tq[k]
        vel[i] += vi
        grav[i] += gravity * mass * jc[2, i]


@njit(**_OPTS)
def terms_kernel(q, qd, geom, bodies):  # pragma: no cover - compiled
    """M (7, 7), C_vel, C_grav, C_fric (7,) and the tip Jacobian (3, 7) of a body set on the frames {1}, {2}, {3}.

    ``geom`` and ``bodies`` are :func:`geometry`'s and :func:`pack_bodies`'s arrays. Returns
    ``(status, M, C_vel, C_grav, C_fric, J)``; status as :func:`tip_kernel`'s.
    """
    h1, gravity, friction = geom[4], geom[5], geom[6]
    m1, m2 = np.empty(18), np.empty(18)
    mm, vel, grav, fric = np.zeros((7, 7)), np.zeros(7), np.zeros(7), np.zeros(7)
    jtip = np.zeros((3, 7))
    status = both_modules(q, qd, geom[0], geom[1], geom[2], geom[3], m1, m2)
    if status != 0:
        return status, mm, vel, grav, fric, jtip
    rot, jo, jw = np.empty((3, 3, 3)), np.empty((3, 3, 7)), np.empty((3, 3, 7))
    w, bo, bw = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    frame_jets(m1, m2, q[6], qd[6], rot, jo, jw, w, bo, bw)
    jc, bc, u, v = np.empty((3, 7)), np.empty(3), np.empty(3), np.empty(3)
    for n in range(bodies.shape[0]):
        f, mass, cn = int(bodies[n, 0]), bodies[n, 1], bodies[n, 2:5]
        inertia = np.empty((3, 3))
        for k in range(9):
            inertia[k // 3, k % 3] = bodies[n, 5 + k]
        rf = rot[f]
        for k in range(3):
            u[k] = rf[k, 0] * cn[0] + rf[k, 1] * cn[1] + rf[k, 2] * cn[2]
        rc = u.copy()
        x, y, z = rc[0], rc[1], rc[2]
        for j in range(7):  # J_c = J_o + J_w x rc, column by column
            jc[0, j] = jo[f, 0, j] + jw[f, 1, j] * z - jw[f, 2, j] * y
            jc[1, j] = jo[f, 1, j] + jw[f, 2, j] * x - jw[f, 0, j] * z
            jc[2, j] = jo[f, 2, j] + jw[f, 0, j] * y - jw[f, 1, j] * x
        _cross(bw[f], rc, u)
        _cross(w[f], rc, v)
        _cross(w[f], v.copy(), v)
        for k in range(3):
            bc[k] = bo[f, k] + u[k] + v[k]
        _virtual_work(rot[f], jc, jw[f], w[f], bc, bw[f], mass, inertia, gravity, mm, vel, grav)
    for i in range(6):
        fric[i] = friction * qd[i]
    pos, tvel, tbias = np.empty(3), np.empty(3), np.empty(3)
    compose_tip(m1, m2, h1, pos, jtip, tvel, tbias)
    if not (_finite(mm) and _finite(vel) and _finite(fric)):
        status = 3
    return status, mm, vel, grav, fric, jtip


@njit(**_OPTS)
def within_limits(q, lo, hi, tol):  # pragma: no cover - compiled
    """Whether every entry of ``q`` (7,) lies in [lo - tol, hi + tol] (False for NaN)."""
    for i in range(q.shape[0]):
        if not (lo[i] - tol <= q[i] <= hi[i] + tol):
            return False
    return True


@njit(**_OPTS)
def computed_force(q, qd, q_d, qd_d, qdd_d, kp, kv, geom, bodies):  # pragma: no cover - compiled
    """The inverse dynamics of a PD reference in one call, CFC's eq 20: ``F = M(q) q-ddot_ref + C(q, q-dot)`` with
    ``q-ddot_ref = q-ddot_d + Kp (q_d - q) + Kv (q-dot_d - q-dot)``, the terms of :func:`terms_kernel` (its
    ``geom`` and ``bodies``). Here, beside the terms, because numba's cache follows a kernel's own file only.
    Returns ``(status, F (7,), q-ddot_ref (7,))``; status as the terms kernel's."""
    status, mm, vel, grav, fric, _ = terms_kernel(q, qd, geom, bodies)
    qdd_ref, force = np.empty(7), np.empty(7)
    for i in range(7):
        a, b = 0.0, 0.0
        for j in range(7):
            a += kp[i, j] * (q_d[j] - q[j])
            b += kv[i, j] * (qd_d[j] - qd[j])
        qdd_ref[i] = qdd_d[i] + a + b
    for i in range(7):
        f = 0.0
        for j in range(7):
            f += mm[i, j] * qdd_ref[j]
        force[i] = f + (vel[i] + grav[i] + fric[i])
    return status, force, qdd_ref


# ----------------------------------------------------------------------------- Python side
_DERIVED: dict[tuple[str, int], tuple[object, object]] = {}


def _per_params(kind: str, params, build):
    """``build(params)``, kept per parameter object (Params is immutable), so that the hot path does not rebuild
    it; the arrays in it are made read-only."""
    hit = _DERIVED.get((kind, id(params)))
    if hit is not None and hit[0] is params:
        return hit[1]
    value = build(params)
    for a in value if isinstance(value, tuple) else (value,):
        a.flags.writeable = False
    if len(_DERIVED) > 512:
        _DERIVED.clear()
    _DERIVED[(kind, id(params))] = (params, value)
    return value


def geometry(params) -> np.ndarray:
    """``(b1, d1, b2, d2, h1, gravity, friction)`` of a :class:`~vgt7sim.Params`, the kernels' geometry (7,)."""
    return _per_params("geometry", params, lambda p: np.array(
        [p.module1.b, p.module1.d, p.module2.b, p.module2.d, p.h1, p.gravity, p.friction], dtype=float))


def limits(params) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits ``(lower, upper)`` (7,) of a :class:`~vgt7sim.Params` [m, rad]."""
    return _per_params("limits", params, lambda p: (p.lower, p.upper))


def pack_bodies(frames, mass: np.ndarray, com: np.ndarray, inertia: np.ndarray) -> np.ndarray | None:
    """One (nb, 14) row per body, ``(frame index, mass, com (3), inertia (9))``, or None when a body hangs on a frame
    the kernel does not compute (only {1}, {2} and {3} are: the lumped set)."""
    if any(f not in FRAME_INDEX for f in frames):
        return None
    rows = [[FRAME_INDEX[f], m, *c, *i.reshape(-1)] for f, m, c, i in zip(frames, mass, com, inertia, strict=True)]
    return np.ascontiguousarray(rows, dtype=float).reshape(len(rows), 14)


def _raise(status: int, q: np.ndarray, qd: np.ndarray, params) -> None:
    """The named error of a kernel status: the module that cannot assemble, or the non-finite input."""
    check_finite_array("q", q)
    check_finite_array("qd", qd)
    if status in (1, 2):
        m = params.module(status)
        j = 3 * (status - 1)
        module_angles(float(q[j]), float(q[j + 1]), float(q[j + 2]), m.b, m.d, index=status)
        raise AssemblyError(f"module {status} cannot be assembled at q = {q.tolist()}")  # pragma: no cover
    raise AssemblyError(f"non-finite kinematics at q = {q.tolist()}, qd = {qd.tolist()}")  # pragma: no cover


def tip_jets_scalar(q: np.ndarray, qd: np.ndarray, params, *, strict: bool = True) -> TipJets:
    """Tip position, Jacobian (3, 7), velocity and bias for one configuration (compiled).

    Entries are NaN (strict=False) when the legs cannot be assembled; strict=True raises the named error.
    """
    status, pos, jac, vel, bias = tip_kernel(kernel_array(q), kernel_array(qd), geometry(params))
    if status and (strict or status == 3):
        _raise(status, q, qd, params)
    return TipJets(pos=pos, jac=jac, vel=vel, bias=bias)


def lumped_terms(q: np.ndarray, qd: np.ndarray, params, geom: np.ndarray, bodies: np.ndarray) -> DynamicsTerms:
    """M, C and J of a body set on the frames {1}, {2}, {3} at one state (compiled); ``geom`` and ``bodies`` from
    :func:`geometry` and :func:`pack_bodies` (``params`` names an error). Same equations as
    :meth:`vgt7sim.model.dynamics.DynamicsModel.terms_reference` (tests compare them)."""
    status, mm, vel, grav, fric, jtip = terms_kernel(kernel_array(q), kernel_array(qd), geom, bodies)
    if status:
        _raise(status, q, qd, params)
    return DynamicsTerms(mass_matrix=mm, velocity=vel, gravity=grav, friction=fric, tip_jacobian=jtip)
