"""Scalar fast paths of the kinematics for one configuration (plain Python floats).

The vectorised functions of :mod:`vgt7sim.model.vgt` and :mod:`vgt7sim.model.kinematics` are the reference;
these give the same numbers (tests compare them to 1e-13) without numpy's per-call overhead,
which dominates for a single 7-vector. Used on the control loop's hot path and by the
sequential inverse-kinematics pass.
"""

from __future__ import annotations

import math

import numpy as np

from vgt7sim.errors import AssemblyError
from vgt7sim.model.jets import DynamicsTerms, ModuleJets, TipJets, compose_tip
from vgt7sim.model.vgt import module_angles

_NAN = float("nan")


def module_jets(s: float, v: float, p: float, sd: float, vd: float, pd: float, b: float, d: float,
                *, index: int = 1, strict: bool = True) -> ModuleJets | None:
    """All first- and second-order kinematics of one module at one configuration.

    Returns None (strict=False) or raises :class:`AssemblyError` (strict=True) when the legs
    cannot be assembled.
    """
    cb = (4.0 * b * b + p * p - v * v) / (4.0 * b * p)
    cf = (s * s + p * p - 4.0 * d * d) / (2.0 * s * p)
    if not (abs(cb) < 1.0 and abs(cf) < 1.0):
        if not strict:
            return None
        module_angles(s, v, p, b, d, index=index)  # raises with the full message
        raise AssemblyError(f"module {index} cannot be assembled")  # pragma: no cover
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
    # Jacobians w.r.t. (s, v, p)
    jb = (0.0, -1.0 / psd, cd_ / psd)
    jg = (p * cd_ * jb[0] / v, p * cd_ * jb[1] / v, (p * cd_ * jb[2] + sd_) / v)
    ja_l, jt_l = [], []
    for x in range(3):
        rek = (ck if x == 2 else 0.0) - p * sk * jb[x] - (ce if x == 0 else 0.0)
        imk = (sk if x == 2 else 0.0) + p * ck * jb[x] - (se if x == 0 else 0.0)
        a_x = -rek / ssd
        ja_l.append(a_x)
        jt_l.append((imk - s * ce * a_x) / (2.0 * d))
    ja, jt = tuple(ja_l), tuple(jt_l)
    va = ja[0] * sd + ja[1] * vd + ja[2] * pd
    vb = jb[1] * vd + jb[2] * pd
    vg = jg[0] * sd + jg[1] * vd + jg[2] * pd
    vt = jt[0] * sd + jt[1] * vd + jt[2] * pd
    # biases
    rew = -p * vb * vb * cd_ - 2.0 * pd * vb * sd_ + v * vg * vg
    imw = -p * vb * vb * sd_ + 2.0 * pd * vb * cd_ - 2.0 * vd * vg
    bb = rew / psd
    bg = (p * bb * cd_ + imw) / v
    a_, b_ = -p * vb * vb, 2.0 * pd * vb + p * bb
    c_, d_ = -s * va * va, 2.0 * sd * va
    rek = a_ * ck - b_ * sk - (c_ * ce - d_ * se) + 2.0 * d * vt * vt
    imk = a_ * sk + b_ * ck - (c_ * se + d_ * ce)
    ba = -rek / ssd
    bt = (imk - s * ba * ce) / (2.0 * d)
    # platform centre
    ch = -b + s * ca + d * ct
    cz = s * sa + d * st
    jch = tuple((ca if x == 0 else 0.0) - s * sa * ja[x] - d * st * jt[x] for x in range(3))
    jcz = tuple((sa if x == 0 else 0.0) + s * ca * ja[x] + d * ct * jt[x] for x in range(3))
    vch = jch[0] * sd + jch[1] * vd + jch[2] * pd
    vcz = jcz[0] * sd + jcz[1] * vd + jcz[2] * pd
    c2 = -s * va * va
    d2 = 2.0 * sd * va
    bch = c2 * ca - d2 * sa - s * sa * ba - d * st * bt - d * vt * vt * ct
    bcz = c2 * sa + d2 * ca + s * ca * ba + d * ct * bt - d * vt * vt * st
    return ModuleJets(alpha, beta, gamma, theta, ja, jb, jg, jt, va, vb, vg, vt, ba, bb, bg, bt,
                      ch, cz, jch, jcz, vch, vcz, bch, bcz)  # type: ignore[arg-type]


def tip_jets_scalar(q: np.ndarray, qd: np.ndarray, params, *, strict: bool = True) -> TipJets:
    """Tip position, Jacobian (3, 7), velocity and bias for one configuration.

    Entries are NaN (strict=False) when the legs cannot be assembled.
    """
    a, c = _both_modules(q, qd, params, strict)
    if a is None or c is None:
        nan3 = np.full(3, _NAN)
        return TipJets(pos=nan3, jac=np.full((3, 7), _NAN), vel=nan3.copy(), bias=nan3.copy())
    pos, jac, vel, bias = compose_tip(a, c, params.h1, sin=math.sin, cos=math.cos)
    return TipJets(pos=np.array(pos), jac=np.array(jac), vel=np.array(vel), bias=np.array(bias))


def _both_modules(q: np.ndarray, qd: np.ndarray, params, strict: bool = True) -> tuple:
    """The :class:`ModuleJets` of module 1 and module 2 (None for one that cannot be assembled, strict=False)."""
    m1, m2 = params.module1, params.module2
    ql, qdl = q.tolist(), qd.tolist()
    a = module_jets(ql[0], ql[1], ql[2], qdl[0], qdl[1], qdl[2], m1.b, m1.d, index=1, strict=strict)
    c = module_jets(ql[3], ql[4], ql[5], qdl[3], qdl[4], qdl[5], m2.b, m2.d, index=2, strict=strict)
    return a, c


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _mv(m, v):
    """3x3 (nested lists) times 3-vector."""
    return (m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2])


def _frame_jets(a: ModuleJets, c: ModuleJets, psi: float, psid: float) -> dict[str, tuple]:
    """Rotation, origin Jacobian, angular Jacobian, angular velocity, origin bias and angular bias of the
    frames {1} (platform1), {2} (platform2) and {3} (end_effector), as nested tuples (rows of 3 or 7)."""
    st1, ct1 = math.sin(a.theta), math.cos(a.theta)
    st2, ct2 = math.sin(c.theta), math.cos(c.theta)
    sp, cp = math.sin(psi), math.cos(psi)
    # rotations C01, C02 = C01 Ry(t2), C03 = C02 Rz(psi3)
    r1 = ((1.0, 0.0, 0.0), (0.0, ct1, -st1), (0.0, st1, ct1))
    r2 = ((ct2, 0.0, st2), (st1 * st2, ct1, -st1 * ct2), (-ct1 * st2, st1, ct1 * ct2))
    r3 = tuple((row[0] * cp + row[1] * sp, -row[0] * sp + row[1] * cp, row[2]) for row in r2)
    vt1, bt1, vt2, bt2 = a.v_theta, a.b_theta, c.v_theta, c.b_theta
    w1 = (vt1, 0.0, 0.0)
    bw1 = (bt1, 0.0, 0.0)
    bo1 = (0.0, a.b_ch, a.b_cz)
    r = (-c.ch, -st1 * c.cz, ct1 * c.cz)                 # O1 -> O2 in {0}
    rl_v = (-c.v_ch, -st1 * c.v_cz, ct1 * c.v_cz)
    rl_b = (-c.b_ch, -st1 * c.b_cz, ct1 * c.b_cz)
    t1, t2, t3 = _cross(bw1, r), _cross(w1, _cross(w1, r)), _cross(w1, rl_v)
    bo2 = tuple(bo1[k] + t1[k] + t2[k] + 2.0 * t3[k] + rl_b[k] for k in range(3))
    a2 = (0.0, ct1, st1)                                  # theta2 axis: R1 ey
    w2 = (vt1, ct1 * vt2, st1 * vt2)
    t4 = _cross(w1, a2)
    bw2 = (bt1 + t4[0] * vt2, ct1 * bt2 + t4[1] * vt2, st1 * bt2 + t4[2] * vt2)
    a3 = (r2[0][2], r2[1][2], r2[2][2])                   # psi3 axis: R2 ez
    w3 = (w2[0] + a3[0] * psid, w2[1] + a3[1] * psid, w2[2] + a3[2] * psid)
    t5 = _cross(w2, a3)
    bw3 = (bw2[0] + t5[0] * psid, bw2[1] + t5[1] * psid, bw2[2] + t5[2] * psid)
    # Jacobians of the frame origins and angular velocities, (3, 7) each
    jt1, jt2, jch2, jcz2 = a.j_theta, c.j_theta, c.j_ch, c.j_cz
    z3 = (0.0, 0.0, 0.0)
    jo1 = ((0.0,) * 7, (*a.j_ch, *z3, 0.0), (*a.j_cz, *z3, 0.0))
    jo2 = ((0.0, 0.0, 0.0, -jch2[0], -jch2[1], -jch2[2], 0.0),
           (a.j_ch[0] - r[2] * jt1[0], a.j_ch[1] - r[2] * jt1[1], a.j_ch[2] - r[2] * jt1[2],
            -st1 * jcz2[0], -st1 * jcz2[1], -st1 * jcz2[2], 0.0),
           (a.j_cz[0] + r[1] * jt1[0], a.j_cz[1] + r[1] * jt1[1], a.j_cz[2] + r[1] * jt1[2],
            ct1 * jcz2[0], ct1 * jcz2[1], ct1 * jcz2[2], 0.0))
    jw1 = ((*jt1, *z3, 0.0), (0.0,) * 7, (0.0,) * 7)
    jw2 = ((*jt1, *z3, 0.0), (0.0, 0.0, 0.0, ct1 * jt2[0], ct1 * jt2[1], ct1 * jt2[2], 0.0),
           (0.0, 0.0, 0.0, st1 * jt2[0], st1 * jt2[1], st1 * jt2[2], 0.0))
    jw3 = tuple((*row[:6], a3[k]) for k, row in enumerate(jw2))
    return {"platform1": (r1, jo1, jw1, w1, bo1, bw1), "platform2": (r2, jo2, jw2, w2, bo2, bw2),
            "end_effector": (r3, jo2, jw3, w3, bo2, bw3)}


def _com_jets(frame: tuple, com: list[float]) -> tuple:
    """``(rot, J_c, J_w, w, b_c, b_w)`` of a body whose COM sits at ``com`` in its frame."""
    rot, jo, jw, w, bo, bw = frame
    rc = _mv(rot, com)
    if rc[0] == 0.0 and rc[1] == 0.0 and rc[2] == 0.0:
        return rot, jo, jw, w, bo, bw
    # J_c = J_o + J_w x rc column-wise; b_c = b_o + b_w x rc + w x (w x rc)
    x, y, z = rc
    jc = (tuple(jo[0][j] + jw[1][j] * z - jw[2][j] * y for j in range(7)),
          tuple(jo[1][j] + jw[2][j] * x - jw[0][j] * z for j in range(7)),
          tuple(jo[2][j] + jw[0][j] * y - jw[1][j] * x for j in range(7)))
    u1, u2 = _cross(bw, rc), _cross(w, _cross(w, rc))
    return rot, jc, jw, w, (bo[0] + u1[0] + u2[0], bo[1] + u1[1] + u2[1], bo[2] + u1[2] + u2[2]), bw


def _virtual_work(bodies_jets: list[tuple], mass: np.ndarray, inertia: np.ndarray,
                  gravity: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, C_vel and C_grav (eqs 13-15) from the COM jets of the bodies (batched over them in numpy)."""
    rots, jcs, jws, ws, bcs, bws = zip(*bodies_jets, strict=True)
    rot = np.array(rots)                                   # (nb, 3, 3)
    jc = np.array(jcs)                                     # (nb, 3, 7)
    jw = np.array(jws)
    iw = rot @ inertia @ rot.transpose(0, 2, 1)            # world inertia (nb, 3, 3)
    iwl = iw.tolist()
    torque = []
    for i, (w, bw) in enumerate(zip(ws, bws, strict=True)):
        iww, ibw = _mv(iwl[i], w), _mv(iwl[i], bw)
        cw = _cross(w, iww)
        torque.extend((ibw[0] + cw[0], ibw[1] + cw[1], ibw[2] + cw[2]))
    nb = len(mass)
    jc9 = jc.reshape(3 * nb, 7)
    mjc = jc9 * np.repeat(mass, 3)[:, None]
    jw9 = jw.reshape(3 * nb, 7)
    mass_matrix = jc9.T @ mjc + jw9.T @ (iw @ jw).reshape(3 * nb, 7)
    velocity = mjc.T @ np.array(bcs).reshape(-1) + jw9.T @ np.array(torque)
    return mass_matrix, velocity, gravity * mjc[2::3].sum(axis=0)


def lumped_terms(q: np.ndarray, qd: np.ndarray, params, bodies) -> DynamicsTerms:
    """M, C and J of the lumped model (platform1, platform2, end_effector) at one state.

    Same equations as :meth:`vgt7sim.model.dynamics.DynamicsModel.terms_reference` (tests compare
    them), written for one configuration: 3-vectors in plain Python, matrices batched over
    the bodies in numpy. The tip Jacobian is the one closed form of :func:`vgt7sim.model.jets.compose_tip`.
    """
    a, c = _both_modules(q, qd, params)
    frames = _frame_jets(a, c, float(q[6]), float(qd[6]))
    jets = [_com_jets(frames[name], com) for name, com in zip(bodies.frames, bodies.com.tolist(), strict=True)]
    mass_matrix, velocity, gravity = _virtual_work(jets, bodies.mass, bodies.inertia, params.gravity)
    _, jtip, _, _ = compose_tip(a, c, params.h1, sin=math.sin, cos=math.cos)
    friction = np.zeros(7)
    friction[:6] = params.friction * qd[:6]
    return DynamicsTerms(mass_matrix=mass_matrix, velocity=velocity, gravity=gravity, friction=friction,
                         tip_jacobian=np.array(jtip))
