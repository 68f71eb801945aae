"""Per-joint linear models of the sampled loop: what a controller that knows its hardware designs with, and what the
stability analysis (:mod:`vgt7sim.analysis`) composes.

Under computed-force control the controller's model is exact to about 1 %, so each joint moves as a double
integrator driven by the commanded acceleration ``a``: ``q'' = a + d``. A drive with a first-order force lag of
time constant ``tau`` turns that into ``q'' = f + d``, ``tau f' = a - f``. :func:`joint_plant` discretises it exactly
under the zero-order hold of one control period. :class:`LinearJoint` is a discrete state space
``x+ = A x + B y``, ``u = C x + D y``; :func:`linear_map` reads one off any linear step function.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from vgt7sim.control.base import HardwareInfo


@dataclass(frozen=True)
class LinearJoint:
    """A discrete-time state space ``x_k+1 = A x_k + B y_k``, ``u_k = C x_k + D y_k`` (one joint).

    For a controller the input ``y`` is the measured ``[q, q-dot]`` of the joint and the output ``u`` its
    commanded acceleration, the desired motion set to zero (the loop's stability does not depend on it).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def states(self) -> int:
        return self.A.shape[0]


def linear_map(step: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]], n_state: int, n_in: int,
               ) -> LinearJoint:
    """The state space of a linear ``step(x, y) -> (x_next, u)``, read off its response to unit vectors."""
    cols_x = [step(e, np.zeros(n_in)) for e in np.eye(n_state)] if n_state else []
    cols_y = [step(np.zeros(n_state), e) for e in np.eye(n_in)]
    n_out = np.atleast_1d(cols_y[0][1]).size
    A = np.array([c[0] for c in cols_x]).T.reshape(n_state, n_state)
    C = np.array([np.atleast_1d(c[1]) for c in cols_x]).T.reshape(n_out, n_state)
    B = np.array([c[0] for c in cols_y]).T.reshape(n_state, n_in)
    D = np.array([np.atleast_1d(c[1]) for c in cols_y]).T.reshape(n_out, n_in)
    return LinearJoint(A, B, C, D)


def zoh(a: np.ndarray, b: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact discretisation of ``x' = a x + b u`` with ``u`` held over ``period``."""
    n, m = a.shape[0], b.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    e = expm(big * period)
    return e[:n, :n], e[:n, n:]


def joint_plant(tau: float, period: float, *, disturbance: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One joint under computed-force control, discretised at the control period.

    States ``[q, v]`` (``tau = 0``) or ``[q, v, f]`` (a drive lag of time constant ``tau`` [s]), plus a constant
    disturbance acceleration ``d`` last if ``disturbance``; the input is the commanded acceleration held over the
    period. Returns ``(A, B)`` with ``B`` of shape (n, 1).
    """
    lag = tau > 0
    n = (3 if lag else 2) + (1 if disturbance else 0)
    a = np.zeros((n, n))
    b = np.zeros((n, 1))
    a[0, 1] = 1.0
    if lag:
        a[1, 2] = 1.0
        a[2, 2] = -1.0 / tau
        b[2, 0] = 1.0 / tau
    else:
        b[1, 0] = 1.0
    if disturbance:
        a[1, n - 1] = 1.0
    return zoh(a, b, period)


def continuous_poles(natural_frequency_hz: float, n: int, *, damping: float = 0.8,
                     extra_hz: float | None = None) -> np.ndarray:
    """A pattern of ``n`` distinct continuous poles [rad/s] at about ``natural_frequency_hz``: a pair of damping
    ``damping``, then real poles (the first at ``extra_hz`` if given), each 15 % faster than the last."""
    w = 2.0 * np.pi * natural_frequency_hz
    poles = [complex(-damping * w, w * np.sqrt(1 - damping**2)), complex(-damping * w, -w * np.sqrt(1 - damping**2))]
    speed = 2.0 * np.pi * extra_hz if extra_hz is not None else 1.3 * w
    while len(poles) < n:
        poles.append(complex(-speed, 0.0))
        speed *= 1.15
    return np.array(poles[:n])


def difference_blend(cutoff_hz: float, period: float) -> float:
    """``beta`` of a filtered difference: the exact discretisation of a first-order low pass at ``period``."""
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * period)


def sub_stepped_plant(tau: float, period: float, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """One joint as the plant integrates it: ``substeps`` semi-implicit Euler steps of ``h = period / substeps``
    (``v += h a``, then ``q += h v``: MuJoCo's Euler and discrete integrators) with the command held, the lag's
    state integrated exactly and its value at each sub-step's start applied (MuJoCo's ``filterexact``).

    Unlike :func:`joint_plant` (the continuous joint under the hold, whose position responds to a period's
    acceleration with ``T^2 / 2`` now and ``T^2 / 2`` a period later: a zero at z = -1), this one gives
    ``(1 + 1/n) T^2 / 2`` and ``(1 - 1/n) T^2 / 2``: some response at half the control rate, which a controller with
    much gain there turns into a divergence. States as :func:`joint_plant`'s; returns ``(A, B)``.
    """
    h = period / substeps
    lag = tau > 0
    n = 3 if lag else 2
    a = np.eye(n)
    b = np.zeros((n, 1))
    if lag:
        r = math.exp(-h / tau)
        a_s = np.array([[1.0, h, h * h], [0.0, 1.0, h], [0.0, 0.0, r]])
        b_s = np.array([[0.0], [0.0], [1.0 - r]])
    else:
        a_s = np.array([[1.0, h], [0.0, 1.0]])
        b_s = np.array([[h * h], [h]])
    for _ in range(substeps):
        a, b = a_s @ a, a_s @ b + b_s
    return a, b


def loop_systems(ctl: LinearJoint, info: HardwareInfo, joint: int, period: float,
                 plant: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, LinearJoint]:
    """The closed loop's state matrix and the open loop broken at the controller's output (input: the command that
    enters the hardware, output: the controller's command), for one joint (the plant's states first: ``[q, v]`` or
    ``[q, v, f]``). ``plant``: the joint's ``(A, B)`` (default: :func:`joint_plant`, the continuous joint)."""
    tau = float(info.lag_time_constant[joint])
    ap, bp = joint_plant(tau, period) if plant is None else plant
    npl = ap.shape[0]
    dly = int(info.delay_periods)
    kind = info.velocity
    beta = difference_blend(info.velocity_cutoff_hz, period) if kind == "filtered" else 1.0
    ns = 0 if kind == "true" else 2  # the last measured q and the last estimate
    nc = ctl.states
    n = npl + dly + ns + nc

    def parts(s: np.ndarray):
        xp, buf, xs, xc = s[:npl], s[npl:npl + dly], s[npl + dly:npl + dly + ns], s[npl + dly + ns:]
        q = xp[0]
        if kind == "true":
            v = xp[1]
        else:
            v = (1.0 - beta) * xs[1] + beta * (q - xs[0]) / period
        y = np.array([q, v])
        u = float((ctl.C @ xc + ctl.D @ y)[0])
        return xp, buf, xc, y, u, (np.array([q, v]) if ns else np.zeros(0))

    def advance(s: np.ndarray, w: float):
        xp, buf, xc, y, u, xs_next = parts(s)
        a = buf[0] if dly else w
        buf_next = np.concatenate([buf[1:], [w]]) if dly else buf
        return np.concatenate([ap @ xp + bp[:, 0] * a, buf_next, xs_next, ctl.A @ xc + ctl.B @ y]), u

    def closed(s: np.ndarray, _y: np.ndarray):
        _, _, _, _, u, _ = parts(s)
        return advance(s, u)[0], np.zeros(1)

    a_cl = linear_map(closed, n, 1).A
    open_loop = linear_map(lambda s, w: advance(s, float(w[0])), n, 1)
    return a_cl, open_loop


def response(sys: LinearJoint, z: np.ndarray) -> np.ndarray:
    """The frequency response of a single-input single-output system at the points ``z``: ``C (zI - A)^-1 B + D``
    (through the eigenvectors of A where they are well conditioned, else one batched solve)."""
    lam, vec = np.linalg.eig(sys.A)
    if np.linalg.cond(vec) < 1e8:
        left = sys.C @ vec
        right = np.linalg.solve(vec, sys.B)
        return (left[0][None, :] * right[:, 0][None, :] / (z[:, None] - lam[None, :])).sum(axis=1) + sys.D[0, 0]
    eye = np.eye(sys.states)
    x = np.linalg.solve(z[:, None, None] * eye[None] - sys.A[None], np.broadcast_to(sys.B, (len(z), *sys.B.shape)))
    return (sys.C[None] @ x)[:, 0, 0] + sys.D[0, 0]


def margins(open_loop: LinearJoint, period: float, points: int = 4000) -> tuple[float, float, float]:
    """Gain margin [dB], phase margin [deg] and gain crossover [Hz] of ``L = -G`` (``G``: the open loop, whose
    output closes onto its input), on a log grid from 0.01 Hz to half the control rate."""
    nyq = 0.5 / period
    f = np.geomspace(1e-2, nyq * (1 - 1e-9), points)
    big_l = -response(open_loop, np.exp(2j * np.pi * f * period))
    mag = np.abs(big_l)
    phase = np.unwrap(np.angle(big_l))
    gm, pm, fc = math.inf, math.inf, math.nan
    above = mag > 1.0
    for i in np.flatnonzero(above[:-1] != above[1:]):  # gain crossovers
        t = (0.0 - np.log(mag[i])) / (np.log(mag[i + 1]) - np.log(mag[i]))
        ph = phase[i] + t * (phase[i + 1] - phase[i])
        margin = ((math.degrees(ph) + 360.0) % 360.0) - 180.0  # 180 deg + the phase, wrapped to (-180, 180]
        if abs(margin) < abs(pm) or math.isinf(pm):
            pm, fc = margin, float(f[i] + t * (f[i + 1] - f[i]))
    wrapped = (phase + np.pi) / (2 * np.pi)  # integer crossings: phase = -180 deg (mod 360)
    cross = np.floor(wrapped)
    for i in np.flatnonzero(cross[:-1] != cross[1:]):  # phase crossovers
        t = (cross[i + 1] if cross[i + 1] > cross[i] else cross[i]) - wrapped[i]
        t = t / (wrapped[i + 1] - wrapped[i])
        m = mag[i] * (mag[i + 1] / mag[i]) ** t
        if m < 1.0:  # how far the gain may grow (a crossover above 1: how far it may shrink, not reported)
            gm = min(gm, -20.0 * math.log10(m))
    return gm, pm, fc
