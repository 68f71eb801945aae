"""The compiled period's kernels (numba): :func:`periods` and its parts, the Python loop's operations in its order
(:mod:`vgt7sim.sim.rollout` calls them and holds them to the loop).

They call kernels of other files (the model's, dob-hw's, :mod:`vgt7sim.linalg`'s); numba's cache follows a
kernel's own file only, so :mod:`vgt7sim.sim.rollout` drops this file's cache when one of theirs changes.
"""

from __future__ import annotations

import math

import numba
import numpy as np

import vgt7sim.linalg as linalg
from vgt7sim.control import kernels as control_kernels
from vgt7sim.model import kernels as model_kernels
from vgt7sim.sim import stage_kernels

#: the controllers the kernel computes: CFC, dob-hw, dob
CFC, DOB_HW, DOB = 0, 1, 2
#: what a policy does to the controller's force (an environment's action): nothing, adds to it, replaces it
NO_POLICY, RESIDUAL, GIVEN = 0, 1, 2
#: why :func:`periods` returned: the last period asked for done, a period handed back before it changed anything,
#: a check failed after a period's step (the loop's checks name it), a drive motor's force not finite in a sub-step
END, BAIL, CHECK, MOTOR = 0, 1, 2, 3
_MJOBJ_SITE = 6


@numba.njit(cache=True)
def periods(fns, m_ptr, d_ptr, arrays, index, consts, desired, out, kind, law, hw, dob, sensor, drive, forces, f0,
            v_min, draws, policy, k0, k1):  # pragma: no cover - compiled
    """Periods ``k0 .. k1 - 1`` of a run (module docstring), the loop's operations in its order. Returns
    ``(k, why)``: the first period not done and :data:`END`, :data:`BAIL`, :data:`CHECK` or :data:`MOTOR`.
    ``policy = (mode, action, base)``: :data:`NO_POLICY`; :data:`RESIDUAL`, the action (7,) added to the
    controller's force (kept in ``base``); :data:`GIVEN`, the action is the force (an environment's step)."""
    step, kinematics, com_pos, com_vel, object_velocity = fns
    qpos, qvel, site_xpos, xipos, xfrc, ctrl, site_xmat, warn, warn_seen = arrays
    act_q, act_v, qadr, eq_a, eq_b = index
    tip, ee, n_sub, q_mid, q_half, max_err2, diverged, max_ctrl = consts
    pq, pqd, pqdd, pr = desired
    s_q, s_qd, s_tip, s_err, s_viol, s_qpos, s_force, s_fext, s_axis = out
    zero, motor = law[4], drive[16]
    tnow, timestep, s_qmeas, s_qdmeas, s_cmd = sensor[11], sensor[12], sensor[13], sensor[14], sensor[15]
    last = pq.shape[0] - 1
    q, qd, raw, res, tool = np.empty(7), np.empty(7), np.empty(7), np.empty(6), np.zeros(3)
    has_zero = False
    for i in range(7):
        has_zero = has_zero or zero[i] != 0.0
    for k in range(k0, k1):
        viol = _record_true(k, qpos, qvel, site_xpos, site_xmat, act_q, act_v, qadr, eq_a, eq_b, tip, pr[k], s_q,
                            s_qd, s_tip, s_err, s_viol, s_qpos, s_axis)
        if not stage_kernels.measure(k, tnow[0], s_q[k], s_qd[k], sensor, raw, qd):
            return k, BAIL
        for i in range(7):
            q[i] = raw[i] - zero[i] if has_zero else raw[i]
        if policy[0] == GIVEN:
            status, force = 0, policy[1].copy()
        else:
            status, force = _law(kind, k, q, qd, pq[k], pqd[k], pqdd[k], law, hw, dob)
            if policy[0] == RESIDUAL and status == 0:
                _add_residual(force, policy[1], policy[2])
        if status != 0 or not np.isfinite(force).all():
            return k, BAIL
        stage_kernels.commit_measurement(tnow[0], sensor, raw, qd)
        if s_qmeas.shape[0]:
            for i in range(7):
                s_qmeas[k, i], s_qdmeas[k, i], s_cmd[k, i] = q[i], qd[i], force[i]
        applied = stage_kernels.delayed(force, drive)
        if forces:
            object_velocity(m_ptr, d_ptr, _MJOBJ_SITE, tip, res.ctypes.data, 0)
            stage_kernels.tool_force(res, f0, v_min, draws[k], tool)
            for i in range(3):
                s_fext[k, i] = tool[i]
            stage_kernels.apply_tool(site_xpos, xipos, xfrc, tip, ee, tool)
        for i in range(7):
            f = applied[i]
            ctrl[i] = -max_ctrl if f < -max_ctrl else (max_ctrl if f > max_ctrl else f)
        stage_kernels.drive_start(k, applied, drive)
        if motor[0]:  # the drive motors' clamp in every sub-step
            if not stage_kernels.motor_period(step, m_ptr, d_ptr, ctrl, qvel, act_v, n_sub, motor, k, s_force,
                                              drive[15], tnow, timestep):
                return k + 1, MOTOR
        else:
            for _ in range(n_sub):
                step(m_ptr, d_ptr)
                tnow[0] += timestep
            stage_kernels.drive_forces(k, ctrl, applied, drive, s_force)
        kinematics(m_ptr, d_ptr)
        com_pos(m_ptr, d_ptr)
        com_vel(m_ptr, d_ptr)
        if not _checks_pass(k + 1, last, qpos, qvel, site_xpos, act_q, warn, warn_seen, eq_a, eq_b, tip, pr, q_mid,
                            q_half, max_err2, diverged, viol):
            return k + 1, CHECK
    return k1, END


@numba.njit(cache=True)
def _law(kind, k, q, qd, q_d, qd_d, qdd_d, law, hw, dob):  # pragma: no cover - compiled
    """The controller's force for sample k (``(status, force)``; a non-zero status hands the period back)."""
    kp, kv, geom, bodies, _, md = law
    if kind == DOB:
        return _dob_law(k, q, qd, q_d, qd_d, qdd_d, kp, kv, geom, bodies, dob, md)
    if kind == DOB_HW:
        return _observer_law(k, q, qd, q_d, qd_d, qdd_d, geom, bodies, hw, md)
    status, force, qdd_ref = model_kernels.computed_force(q, qd, q_d, qd_d, qdd_d, kp, kv, geom, bodies)
    if status == 0 and md[0]:
        _with_drive(force, qdd_ref, qd, md)
    return status, force


@numba.njit(cache=True)
def _add_residual(force, action, base):  # pragma: no cover - compiled
    """The policy's residual on the controller's force (``base + action``, as numpy adds), the base kept."""
    for i in range(7):
        base[i] = force[i]
        force[i] = force[i] + action[i]


@numba.njit(cache=True)
def _with_drive(force, qdd_ref, qd, md):  # pragma: no cover - compiled
    """CFC's law with the drive its model believes: its inertia on M's diagonal, its friction in C."""
    fric = np.empty(7)
    stage_kernels.drive_friction(qd, md, fric)
    inertia = md[1]
    for i in range(7):
        force[i] = force[i] + inertia[i] * qdd_ref[i] + fric[i]


@numba.njit(cache=True)
def _with_inertia(mm, md):  # pragma: no cover - compiled
    """M with the believed drive's inertia on its diagonal (``DriveModel.added``: every entry plus diag(inertia))."""
    out = np.empty((7, 7))
    for i in range(7):
        for j in range(7):
            out[i, j] = mm[i, j] + (md[1][i] if i == j else 0.0)
    return out


@numba.njit(cache=True)
def _record_true(k, qpos, qvel, site_xpos, site_xmat, act_q, act_v, qadr, eq_a, eq_b, tip, r_des, s_q, s_qd,
                 s_tip, s_err, s_viol, s_qpos, s_axis):  # pragma: no cover - compiled
    """The recorder's ``record_true`` at sample k; returns the loop violation (as the plant computes it)."""
    for i in range(7):
        s_q[k, i] = qpos[act_q[i]]
        s_qd[k, i] = qvel[act_v[i]]
    e = 0.0
    for i in range(3):
        s_tip[k, i] = site_xpos[tip, i]
        g = r_des[i] - site_xpos[tip, i]
        e += g * g
    s_err[k] = math.sqrt(e)
    viol = _violation(site_xpos, eq_a, eq_b)
    s_viol[k] = viol
    for i in range(qadr.shape[0]):
        s_qpos[k, i] = qpos[qadr[i]]
    if s_axis.shape[0]:
        for i in range(3):
            s_axis[k, i] = site_xmat[tip, 3 * i + 2]
    return viol


@numba.njit(cache=True)
def _violation(site_xpos, eq_a, eq_b):  # pragma: no cover - compiled
    """The largest distance between the two sites of a connect (``Plant.loop_violation``'s operations)."""
    big = -np.inf
    for c in range(eq_a.shape[0]):
        g0 = site_xpos[eq_a[c], 0] - site_xpos[eq_b[c], 0]
        g1 = site_xpos[eq_a[c], 1] - site_xpos[eq_b[c], 1]
        g2 = site_xpos[eq_a[c], 2] - site_xpos[eq_b[c], 2]
        s = (g0 * g0 + g2 * g2) + g1 * g1  # numpy's einsum "ij,ij->i" on 3 columns sums in this order (tested)
        if s > big or s != s:
            big = s
    return math.sqrt(big)


@numba.njit(cache=True)
def _checks_pass(k, last, qpos, qvel, site_xpos, act_q, warn, warn_seen, eq_a, eq_b, tip, pr, q_mid, q_half,
                 max_err2, diverged, viol):  # pragma: no cover - compiled
    """The plant's checks after a step (no new MuJoCo warning, a finite state, the loops closed) and the loop's
    runaway bounds at sample ``k``."""
    for i in range(warn_seen.shape[0]):
        if warn[i] > warn_seen[i]:
            return False
    for i in range(qpos.shape[0]):
        if not math.isfinite(qpos[i]):
            return False
    for i in range(qvel.shape[0]):
        if not math.isfinite(qvel[i]):
            return False
    if _violation(site_xpos, eq_a, eq_b) > diverged:
        return False
    r = pr[min(k, last)]
    e = 0.0
    for i in range(3):
        g = site_xpos[tip, i] - r[i]
        e += g * g
    if not e <= max_err2:
        return False
    for i in range(7):
        if not abs(qpos[act_q[i]] - q_mid[i]) <= q_half[i]:
            return False
    return True


@numba.njit(cache=True)
def _observer_law(k, y, v, q_des, qd_des, a_d, geom, bodies, hw, md):  # pragma: no cover - compiled
    """dob-hw's :meth:`~vgt7sim.control.hdob.HardwareObserverControl.step` for one period (its operations in its
    order), committed only where the force needs no saturation and the model's kernel accepts the state. Returns
    ``(status, force)``: a non-zero status hands the period back with the controller's state unchanged."""
    A, B, L, K, AD, AB, nst, lag, vel, tau, X, fifo, delay, period, a_prev, started, lo, hi, s_dist, s_sat = hw[:20]
    clip = hw[20]
    first = not started[0]
    jerk = np.zeros(7)
    if not first:
        for i in range(7):
            jerk[i] = (a_d[i] - a_prev[i]) / period
    h = delay * period
    hh = 0.5 * h * h
    q_r, v_r, a_r = np.empty(7), np.empty(7), np.empty(7)
    for i in range(7):
        q_r[i] = q_des[i] + h * qd_des[i] + hh * a_d[i]
        v_r[i] = qd_des[i] + h * a_d[i]
        a_r[i] = a_d[i] + h * jerk[i]
    applied, queued = np.zeros(7), np.zeros((delay, 7))
    if not first:
        for i in range(7):
            applied[i] = fifo[0, i]
        for r in range(delay):
            for i in range(7):
                queued[r, i] = fifo[r + 1, i]
    x_before = X.copy()
    u, v_now, dist = np.empty(7), np.empty(7), np.empty(7)
    control_kernels.observer_period(first, A, B, L, K, AD, AB, nst, lag, vel, tau, X, applied, y, v, queued, q_r,
                                    v_r, a_r, jerk, u, v_now, dist)
    zero = np.zeros((7, 7))
    status, force, qdd_ref = model_kernels.computed_force(y, v_now, q_des, qd_des, u, zero, zero, geom, bodies)
    if status == 0 and md[0]:
        _with_drive(force, qdd_ref, v_now, md)
    if hw[21]:  # the motors' torque-speed line at the speed estimate
        lo, hi = np.empty(7), np.empty(7)
        stage_kernels.motor_interval(v_now, hw[25], hw[22], hw[23], hw[24], lo, hi)
    saturated = False
    for i in range(7):
        if force[i] < lo[i] or force[i] > hi[i]:
            saturated = True
    if status == 0 and saturated and clip:  # each force clipped alone, the command told what was sent
        status = _clipped(y, v_now, force, u, lo, hi, geom, bodies, md)
    elif saturated:
        status = 1
    if status != 0:
        X[:, :] = x_before
        return 1, force
    if first:
        for r in range(delay + 1):
            for i in range(7):
                fifo[r, i] = u[i]
    else:
        for r in range(delay):
            for i in range(7):
                fifo[r, i] = fifo[r + 1, i]
        for i in range(7):
            fifo[delay, i] = u[i]
    started[0] = True
    for i in range(7):
        a_prev[i] = a_d[i]
        s_dist[k, i] = dist[i]
    s_sat[k] = saturated
    return 0, force


@numba.njit(cache=True)
def _clipped(y, v_now, force, u, lo, hi, geom, bodies, md):  # pragma: no cover - compiled
    """dob-hw's ``saturation = "clip"``: ``force`` clipped to ``[lo, hi]`` and ``u`` moved by ``M^-1`` of what
    was taken off, in place; a non-zero status where the model or the solve refuses (the loop then computes it)."""
    status, mm, _, _, _, _ = model_kernels.terms_kernel(y, v_now, geom, bodies)
    if status != 0:
        return status
    if md[0]:
        mm = _with_inertia(mm, md)
    gap = np.empty((7, 1))
    for i in range(7):
        sent = min(max(force[i], lo[i]), hi[i])
        gap[i, 0] = sent - force[i]
        force[i] = sent
    delta = np.empty((7, 1))
    if not linalg._lu_solve(mm, gap, np.empty((7, 7)), delta):
        return 4
    for i in range(7):
        u[i] = u[i] + delta[i, 0]
    return 0


@numba.njit(cache=True)
def _dob_law(k, q, qd, q_d, qd_d, qdd_d, kp, kv, geom, bodies, dob, md):  # pragma: no cover - compiled
    """dob's :meth:`~vgt7sim.control.dob.DisturbanceObserverControl.step` for one period (its operations in its
    order: the estimate, eq 20 on the model's terms, the tip force that explains the estimate), committed only where
    the model accepts the state and the tip force is defined. Returns ``(status, force)``."""
    prev_qd, prev_cmd, est, started, blend, period, s_dist, s_fest = dob
    new = est.copy()
    if started[0]:
        for i in range(7):
            raw = (qd[i] - prev_qd[i]) / period - prev_cmd[i]
            new[i] = est[i] + blend * (raw - est[i])
    status, mm, vel, grav, fric, jtip = model_kernels.terms_kernel(q, qd, geom, bodies)
    force, cmd = np.empty(7), np.empty(7)
    if status != 0:
        return status, force
    if md[0]:  # the believed drive in M and C (DriveModel.added)
        mm = _with_inertia(mm, md)
        extra = np.empty(7)
        stage_kernels.drive_friction(qd, md, extra)
        for i in range(7):
            fric[i] = fric[i] + extra[i]
    for i in range(7):
        a, b = 0.0, 0.0
        for j in range(7):
            a += kp[i, j] * (q_d[j] - q[j])
            b += kv[i, j] * (qd_d[j] - qd[j])
        cmd[i] = (qdd_d[i] - new[i]) + a + b
    for i in range(7):
        f = 0.0
        for j in range(7):
            f += mm[i, j] * cmd[j]
        force[i] = f + (vel[i] + grav[i] + fric[i])
    m_est, rhs, jj = np.empty(7), np.empty((3, 1)), np.empty((3, 3))
    for i in range(7):
        f = 0.0
        for j in range(7):
            f += mm[i, j] * new[j]
        m_est[i] = f
    for i in range(3):
        f = 0.0
        for j in range(7):
            f += jtip[i, j] * m_est[j]
        rhs[i, 0] = f
        for c in range(3):
            f = 0.0
            for j in range(7):
                f += jtip[i, j] * jtip[c, j]
            jj[i, c] = f
    f_est = np.empty((3, 1))
    if not linalg._lu_solve(jj, rhs, np.empty((3, 3)), f_est):
        return 4, force
    for i in range(7):
        est[i] = new[i]
        prev_qd[i] = qd[i]
        prev_cmd[i] = cmd[i]
        s_dist[k, i] = new[i]
    for i in range(3):
        s_fest[k, i] = f_est[i, 0]
    started[0] = True
    return 0, force
