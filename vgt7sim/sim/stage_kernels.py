"""The compiled period's hardware stages (numba): the task's force on the tool, the encoders, the computation
delay, MuJoCo's drives in closed form and the drive motors' sub-steps, each the operations of its Python part
(:mod:`vgt7sim.sim.period_kernels` calls them; :mod:`vgt7sim.sim.rollout` holds them to the loop)."""

from __future__ import annotations

import math

import numba
import numpy as np

from vgt7sim.sim import mjstep


@numba.njit(cache=True)
def tool_force(res, f0, v_min, draw, tool):  # pragma: no cover - compiled
    """Eq 16's force (:func:`vgt7sim.tasks.forces.external_force`'s operations) from the site's velocity ``res``
    (6,) (angular, then linear) and this period's uniform draw (3,), into ``tool``."""
    v0, v1, v2 = res[3], res[4], res[5]
    speed = math.sqrt(0.0 + v0 * v0 + v1 * v1 + v2 * v2)
    if speed >= v_min:
        tool[0], tool[1], tool[2] = -f0 * v0 / speed, -f0 * v1 / speed, -f0 * v2 / speed
    else:
        tool[0], tool[1], tool[2] = 0.0, 0.0, 0.0
    for i in range(3):
        tool[i] = tool[i] + draw[i]


@numba.njit(cache=True)
def apply_tool(site_xpos, xipos, xfrc, tip, ee, tool):  # pragma: no cover - compiled
    """The tool force at the tip as a force and a moment on the end effector's centre of mass (``Plant.apply``)."""
    ax = site_xpos[tip, 0] - xipos[ee, 0]
    ay = site_xpos[tip, 1] - xipos[ee, 1]
    az = site_xpos[tip, 2] - xipos[ee, 2]
    fx, fy, fz = tool[0], tool[1], tool[2]
    xfrc[ee, 0], xfrc[ee, 1], xfrc[ee, 2] = fx, fy, fz
    xfrc[ee, 3], xfrc[ee, 4], xfrc[ee, 5] = ay * fz - az * fy, az * fx - ax * fz, ax * fy - ay * fx


@numba.njit(cache=True)
def measure(k, t, q_true, qd_true, sensor, q, qd):  # pragma: no cover - compiled
    """What the sensor reads at sample k into ``q``, ``qd`` (:class:`~vgt7sim.hardware.sensors.Encoders`'
    operations, its noise this sample's draw; the ideal sensor: the true joints); False where no time has passed
    since the last reading (the loop names it). Nothing is kept here (:func:`_commit_measurement`)."""
    encoders, offset, has_offset, noise, noisy, res, quantized, difference, normals, prev_t, prev = sensor[:11]
    for i in range(7):
        x = q_true[i]
        if encoders:
            if has_offset:
                x = x + offset[i]
            if noisy:
                x = x + normals[k, i] * noise[i]
            if quantized[i]:
                x = np.rint(x / res[i]) * res[i]
        q[i] = x
        qd[i] = qd_true[i]
    if encoders and difference:
        if prev_t[1] == 0.0:  # no earlier reading
            for i in range(7):
                qd[i] = 0.0
        else:
            dt = t - prev_t[0]
            if not dt > 0.0:
                return False
            for i in range(7):
                qd[i] = (q[i] - prev[0, i]) / dt
    return True


@numba.njit(cache=True)
def commit_measurement(t, sensor, q, qd):  # pragma: no cover - compiled
    """The encoders keep this sample's reading for the next velocity."""
    prev_t, prev = sensor[9], sensor[10]
    prev_t[0], prev_t[1] = t, 1.0
    for i in range(7):
        prev[0, i] = q[i]
        prev[1, i] = qd[i]


@numba.njit(cache=True)
def delayed(force, drive):  # pragma: no cover - compiled
    """The force the actuators apply this period: the command of ``delay`` periods ago
    (:class:`~vgt7sim.hardware.actuators.ComputationDelay`'s queue, primed with the first command), or this one."""
    delay, queue, primed = drive[0], drive[1], drive[2]
    if delay == 0:
        return force
    if not primed[0]:
        for r in range(delay):
            for i in range(7):
                queue[r, i] = force[i]
        primed[0] = True
    out = queue[0].copy()
    for r in range(delay - 1):
        for i in range(7):
            queue[r, i] = queue[r + 1, i]
    for i in range(7):
        queue[delay - 1, i] = force[i]
    return out


@numba.njit(cache=True)
def drive_start(k, applied, drive):  # pragma: no cover - compiled
    """Before a period's step: the lagged drives primed at the run's first force (``Plant.prime``), then each one's
    activation at the period's start kept (``Plant.step``)."""
    drives, lagged, act_adr, act, start = drive[3], drive[5], drive[6], drive[7], drive[8]
    if not drives:
        return
    if k == 0:
        for i in range(7):
            if lagged[i]:
                act[act_adr[i]] = applied[i]
    for i in range(7):
        if lagged[i]:
            start[i] = act[act_adr[i]]


@numba.njit(cache=True)
def drive_forces(k, c, applied, drive, s_force):  # pragma: no cover - compiled
    """The force the drives applied over the period, its mean into ``s_force[k]``, and where a limit bound
    (``Plant._drive_forces``' operations: the lag's closed form from the activation at the period's start)."""
    drives, any_lag, start, limit, neg, bound, decay, mean_decay, mean, s_lim = drive[3], drive[4], *drive[8:16]
    if not drives:
        for i in range(7):
            s_force[k, i] = applied[i]
        return
    if not any_lag:
        for i in range(7):
            s_force[k, i] = min(max(c[i], neg[i]), limit[i])
            s_lim[k, i] = abs(c[i]) >= bound[i]
        return
    inside = True
    for i in range(7):
        inside = inside and max(abs(start[i]), abs(c[i])) < bound[i]
    if inside:
        for i in range(7):
            s_force[k, i] = c[i] + (start[i] - c[i]) * mean_decay[i]
            s_lim[k, i] = False
        return
    for i in range(7):
        gap = start[i] - c[i]
        total, hit = 0.0, False
        for n in range(decay.shape[0]):
            level = decay[n, i] * gap + c[i]
            level = max(min(level, limit[i]), neg[i])
            total += mean[n] * level
            hit = hit or abs(level) >= bound[i]
        s_force[k, i] = total
        s_lim[k, i] = hit


@numba.njit(cache=True)
def drive_friction(qd, md, out):  # pragma: no cover - compiled
    """The friction of the drive the controller's model believes (``DriveModel.friction``: viscous, then dry
    through libm's tanh) at ``qd`` into ``out``."""
    viscous, coulomb, vc = md[2], md[3], md[4]
    for i in range(7):
        out[i] = viscous[i] * qd[i] + coulomb[i] * math.tanh(qd[i] / vc)


@numba.njit(cache=True)
def motor_interval(v, limit, kt, voltage, resistance, lo, hi):  # pragma: no cover - compiled
    """``DriveLimits.interval``: the force limits and the motors' torque-speed line at the speeds ``v``."""
    for i in range(7):
        a = -kt[i] * (voltage + kt[i] * v[i]) / resistance
        b = kt[i] * (voltage - kt[i] * v[i]) / resistance
        low = max(-limit[i], a)
        lo[i] = low
        hi[i] = max(min(limit[i], b), low)


@numba.njit(cache=True)
def motor_period(step, m_ptr, d_ptr, ctrl, qvel, act_v, n_sub, motor, k, s_force, s_lim, tnow,
                 timestep):  # pragma: no cover - compiled
    """A period of sub-steps with the drive motors' clamp before each (``Plant._step_each`` through
    :func:`vgt7sim.sim.mjstep.motor_substeps`), the mean force and the limits that bound into the series; False
    where the clamp's force was not finite (its time and sub-step in ``motor[9]``: the loop names it)."""
    kt, voltage, resistance, act_force, bound, total, limited, screw, fail = motor[1:]
    command = ctrl.copy()
    for i in range(7):
        total[i] = 0.0
        limited[i] = False
    t0 = tnow[0]
    s = mjstep.motor_substeps(step, m_ptr, d_ptr, ctrl, qvel, act_v, screw, screw, act_force, bound, command, kt,
                              voltage, resistance, n_sub, total, limited)
    for _ in range(n_sub if s < 0 else s):
        tnow[0] += timestep
    if s >= 0:
        fail[0], fail[1] = t0, s
        return False
    for i in range(7):
        s_force[k, i] = total[i] / n_sub
        s_lim[k, i] = limited[i]
    return True
