"""Dynamic identification of the drive train and the payload: least squares on the model's regressor.

The plant obeys eq 15 with the drive (:mod:`vgt7sim.hardware.drive`) and the payload added::

    F = M0(q) q-ddot + C0(q, q-dot) + m_p phi_p(q, q-dot, q-ddot)
        + diag(q-ddot) m + diag(q-dot) b + diag(tanh(q-dot / v_c)) F_c

``M0, C0`` the known rigid model (every body of the MJCF: the ``full`` set, the legs' viscous friction included),
``m, b, F_c`` (7,) each the drives' reflected inertia, viscous and dry friction, ``m_p`` the payload's mass at its
known offset (``phi_p``: what a kilogram there adds, exactly linear in it). Each joint's row is linear in the 22
unknowns: the regressor ``Y`` (:func:`regressor`). The fit (:func:`fit`):

1. the data: the encoders' readings and the commanded force, both through the same zero-phase low pass; q-dot and
   q-ddot by central differences of the filtered readings; the command shifted by the actuator's delay (``D T``,
   the hold's ``T / 2`` and the lag's time constant), so that it stands for the force applied;
2. rows where a joint moves slower than :data:`STICTION_SPEED` or its command was clipped (beyond a force limit
   the hardware declares: the force applied is not the command) are dropped, and so are those within 1.5 cut-off
   periods of one (the low pass spreads a slow sample into them): there MuJoCo's dry friction holds anything below
   ``F_c`` (the joint sticks) and the ``tanh`` does not describe it;
3. identifiability: the SVD of ``Y`` with each column scaled to unit norm (as the geometric calibration's), its
   condition number and weakest direction;
4. bounded least squares (every parameter >= 0: a physically consistent drive), each joint's rows weighted by the
   inverse of its residual RMS from a first pass; the standard deviations from the weighted normal matrix, times
   the residuals' correlation time (:func:`correlation_time`: the low pass makes neighbouring rows one sample).

Pure numpy and scipy on the controller's model: never reaches MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d
from scipy.optimize import lsq_linear
from scipy.signal import butter, sosfiltfilt

import vgt7sim.libm as libm
from vgt7sim.calibration.identify import describe
from vgt7sim.errors import CalibrationError
from vgt7sim.lti import HardwareModel
from vgt7sim.lti.simulate import chain_output
from vgt7sim.model.dynamics import COULOMB_VELOCITY, DynamicsModel
from vgt7sim.params import Params, Payload

JOINTS = ("s1", "v1", "p1", "s2", "v2", "p2", "twist")
TERMS = ("inertia", "viscous", "coulomb")
#: The 22 unknowns, in the regressor's column order.
PARAMETER_NAMES = tuple(f"{term}_{j}" for term in TERMS for j in JOINTS) + ("payload_mass",)
#: Units of each parameter, legs then twist.
UNITS = {"inertia": ("kg", "kg m^2"), "viscous": ("N s/m", "N m s/rad"), "coulomb": ("N", "N m")}
#: Below this speed of a joint its rows are dropped (step 2 of the module docstring) [m/s, rad/s].
STICTION_SPEED = 5.0 * COULOMB_VELOCITY


def payload_offset(params: Params) -> tuple[float, float, float]:
    """Where the identified payload sits in {3} [m]: the model's own payload's place if it has one, else the tool tip
    (as the ``payload_mass`` mismatch factor places it)."""
    return tuple(params.payload.offset) if params.payload.mass > 0 else (0.0, 0.0, params.h1)


def regressor(params: Params, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Y, F0)`` at N states: the regressor (N, 7, 22) and the known rigid model's force (N, 7) [N, N m]
    (module docstring). The payload sits at :func:`payload_offset`; the model's own payload mass is ignored."""
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    where = payload_offset(params)
    empty = params.replace(payload=Payload(0.0, where))
    unit = params.replace(payload=Payload(1.0, where))
    f0 = DynamicsModel(empty, "full").inverse(q, qd, qdd, check=False)
    phi = DynamicsModel(unit, "full").inverse(q, qd, qdd, check=False) - f0
    n = len(q)
    y = np.zeros((n, 7, 22))
    j = np.arange(7)
    y[:, j, j] = qdd
    y[:, j, 7 + j] = qd
    y[:, j, 14 + j] = libm.tanh(qd / COULOMB_VELOCITY)
    y[:, :, 21] = phi
    return y, f0


def scaled_svd(y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(singular values, right singular vectors (22, 22) as rows, column norms)`` of ``y`` (rows, 22) with each
    column scaled to unit norm."""
    norms = np.linalg.norm(y, axis=0)
    if not (norms > 0).all():
        dead = [PARAMETER_NAMES[i] for i in np.flatnonzero(norms <= 0)]
        raise CalibrationError(f"the excitation does not move {', '.join(dead)}: no row of the regressor sees it")
    _, s, vt = np.linalg.svd(y / norms, full_matrices=False)
    return s, vt, norms


def condition_number(params: Params, q, qd, qdd) -> float:
    """The scaled regressor's condition number for a motion (what an excitation is chosen by)."""
    y, _ = regressor(params, q, qd, qdd)
    s, _, _ = scaled_svd(_rows(y, qd)[0])
    return float(s[0] / s[-1])


def _rows(y: np.ndarray, qd: np.ndarray, rhs: np.ndarray | None = None, guard: int = 0,
          usable: np.ndarray | None = None):
    slow = np.abs(qd) < STICTION_SPEED  # (N, 7)
    if usable is not None:
        slow |= ~usable
    if guard:  # and every row that the low pass spreads a slow sample's (sticking) force into
        slow = maximum_filter1d(slow.astype(np.uint8), size=2 * guard + 1, axis=0).astype(bool)
    keep = ~slow
    rows = y[keep]
    return rows, (None if rhs is None else rhs[keep]), np.nonzero(keep)[1]


def smooth(x: np.ndarray, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    """``x`` (N, ...) through a 4th-order zero-phase Butterworth low pass at ``cutoff_hz``."""
    if not 0 < cutoff_hz < 0.5 * rate_hz:
        raise CalibrationError(f"the low pass's cut-off must be in (0, {0.5 * rate_hz:g}) Hz, got {cutoff_hz!r}")
    return sosfiltfilt(butter(4, cutoff_hz, fs=rate_hz, output="sos"), x, axis=0)


def prepare(t: np.ndarray, q: np.ndarray, command: np.ndarray, *, delay, cutoff_hz: float = 8.0,
            trim: float = 0.5, clipped: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """Step 1 of the module docstring: ``(q, q-dot, q-ddot, F, usable)`` at the samples kept, from readings ``q``
    (N, 7) and commands (N, 7) at the times ``t`` (N,), the force applied ``delay`` [s] (one or (7,)) behind the
    command. The readings pass a low pass at ``4 cutoff_hz`` before they are differenced; :func:`fit` filters the
    regressor and the force alike at ``cutoff_hz``. ``clipped`` (N, 7): commands the hardware did not pass as they
    were, by a rule the fit does not model; ``usable`` marks the others, shifted as the force is. (The force that a
    declared actuator applies can be given instead of the command, with ``delay=0``: :func:`applied_force`.)"""
    t, q, command = (np.asarray(x, dtype=float) for x in (t, q, command))
    if not (t.ndim == 1 and q.shape == (len(t), 7) and command.shape == (len(t), 7) and len(t) > 100):
        raise CalibrationError(f"identification data: times (N,), readings and commands (N, 7), N > 100; got "
                               f"{t.shape}, {q.shape}, {command.shape}")
    if not (np.isfinite(q).all() and np.isfinite(command).all()):
        raise CalibrationError("identification data hold non-finite readings or commands")
    dt = float(np.mean(np.diff(t)))
    qs = smooth(q, 1.0 / dt, 4.0 * cutoff_hz)
    qd = np.gradient(qs, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    delay = np.broadcast_to(np.asarray(delay, dtype=float), (7,))
    if not (np.isfinite(delay).all() and (delay >= 0).all() and delay.max() < trim):
        raise CalibrationError(f"the actuator's delay must be in [0, {trim:g}) s per joint, got {delay.tolist()}")
    applied = np.stack([np.interp(t - delay[j], t, command[:, j]) for j in range(7)], axis=1)
    bad = np.zeros((len(t), 7)) if clipped is None else np.asarray(clipped, dtype=float).reshape(len(t), 7)
    usable = np.stack([np.interp(t - delay[j], t, bad[:, j]) for j in range(7)], axis=1) == 0.0
    keep = (t >= t[0] + trim) & (t <= t[-1] - trim)
    return qs[keep], qd[keep], qdd[keep], applied[keep], usable[keep]


def applied_force(command: np.ndarray, stages: HardwareModel, *, substeps: int, limit=np.inf) -> np.ndarray:
    """The force (N, 7) the plant applies about each sample time, from the commands (N, 7) held over each period,
    through the actuator stages' own linear models (``stages``: :func:`vgt7sim.lti.hardware_model` of the hardware,
    the period stages once a period, the sub-step stages in each of the ``substeps``, as the plant runs them:
    :func:`vgt7sim.lti.simulate.chain_output`, primed in the steady state of the first command as the plant is),
    the limit ``limit`` (7,) applied to the result in every sub-step (MuJoCo's ``forcerange``), averaged over each
    period, and the averages of the two periods about a sample time taken (what a central difference of the
    positions sees)."""
    command = np.asarray(command, dtype=float)
    n = len(command)
    force = chain_output(stages, command, substeps)
    limit = np.broadcast_to(np.asarray(limit, dtype=float), (7,))
    means = np.clip(force, -limit, limit).reshape(n, substeps, 7).mean(axis=1)  # period k: [t_k, t_k+1)
    return 0.5 * (np.concatenate((means[:1], means[:-1])) + means)


@dataclass(frozen=True)
class DriveFit:
    """What :func:`fit` found.

    Attributes:
        values: the 22 parameters (:data:`PARAMETER_NAMES`) [their units].
        std: their standard deviations [the same units].
        singular_values: of the scaled regressor, descending.
        condition_number: largest over smallest of them.
        weakest: the direction of the smallest, described.
        residual_rms: each joint's residual RMS after the fit (7,) [N, N m].
        rows: the equations used.
    """

    values: np.ndarray
    std: np.ndarray
    singular_values: np.ndarray
    condition_number: float
    weakest: str
    residual_rms: np.ndarray
    rows: int

    def field(self, term: str) -> np.ndarray:
        """The seven values of ``inertia``, ``viscous`` or ``coulomb``."""
        i = TERMS.index(term)
        return self.values[7 * i:7 * i + 7].copy()

    @property
    def payload_mass(self) -> float:
        return float(self.values[21])

    def as_dict(self) -> dict:
        return {"values": dict(zip(PARAMETER_NAMES, self.values.tolist(), strict=True)),
                "std": dict(zip(PARAMETER_NAMES, self.std.tolist(), strict=True)),
                "condition_number": self.condition_number, "weakest": self.weakest,
                "residual_rms": self.residual_rms.tolist(), "rows": self.rows}


def correlation_time(resid: np.ndarray, joint: np.ndarray, max_lag: int = 2000) -> float:
    """The integrated correlation time of residuals (in samples, >= 1): ``1 + 2 sum_k rho_k`` of each joint's series
    (its rows in time order), summed while the autocorrelation stays positive (Geyer's initial positive sequence,
    simplified), weighted by each joint's number of rows. Least squares on such residuals has ``tau`` times the
    variance that white ones would give."""
    total, count = 0.0, 0
    for j in np.unique(joint):
        r = resid[joint == j]
        r = r - r.mean()
        n = len(r)
        if n < 4 or not r.any():
            continue
        spec = np.fft.rfft(r, 2 * n)
        acf = np.fft.irfft(spec * np.conj(spec))[:min(n, max_lag)]
        acf = acf / acf[0]
        positive = np.flatnonzero(acf[1:] <= 0)
        stop = 1 + (int(positive[0]) if positive.size else len(acf) - 1)
        total += n * (1.0 + 2.0 * float(np.sum(acf[1:stop])))
        count += n
    return max(1.0, total / count) if count else 1.0


def fit(params: Params, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, force: np.ndarray,
        usable: np.ndarray | None = None, *, rate_hz: float, cutoff_hz: float = 8.0) -> DriveFit:
    """Steps 2-4 of the module docstring on prepared data (:func:`prepare`) sampled at ``rate_hz``: the regressor
    and the force through the same low pass at ``cutoff_hz`` (so the dry friction's steps are filtered alike on
    both sides), the rows of slow joints and of commands not usable (``usable`` False: clipped) dropped with the
    rows the low pass spreads them into.

    Raises:
        CalibrationError: too few rows, or a parameter no row sees.
    """
    y, f0 = regressor(params, q, qd, qdd)
    y = smooth(y, rate_hz, cutoff_hz)
    guard = int(np.ceil(1.5 * rate_hz / cutoff_hz))
    rows, rhs, joint = _rows(y, qd, smooth(np.asarray(force, dtype=float) - f0, rate_hz, cutoff_hz), guard, usable)
    if len(rows) < 10 * 22:
        raise CalibrationError(f"only {len(rows)} equations with the joints moving faster than {STICTION_SPEED:g} m/s "
                               f"(rad/s): at least {10 * 22} are needed; excite longer or faster")
    s, vt, norms = scaled_svd(rows)
    weights = np.ones(7)
    for _ in range(2):  # unweighted, then each joint weighted by its residual RMS
        w = weights[joint]
        a = rows * w[:, None] / norms
        sol = lsq_linear(a, rhs * w, bounds=(0.0, np.inf), method="bvls")
        x = sol.x / norms
        resid = rhs - rows @ x
        rms = np.array([np.sqrt(np.mean(resid[joint == j] ** 2)) if (joint == j).any() else 0.0 for j in range(7)])
        weights = 1.0 / np.maximum(rms, 1e-12 + 1e-9 * rms.max())
    normal = (a.T @ a)
    # the weighted residuals have unit variance, but they are low-passed and so correlated over many rows: each
    # counts for 1 / tau of an independent one (tau: their integrated correlation time, in rows)
    cov = np.linalg.pinv(normal) / np.outer(norms, norms) * correlation_time(resid * w, joint)
    return DriveFit(values=x, std=np.sqrt(np.clip(np.diag(cov), 0.0, None)), singular_values=s,
                    condition_number=float(s[0] / s[-1]),
                    weakest=describe(vt[-1], terms=3, floor=0.0, names=PARAMETER_NAMES), residual_rms=rms,
                    rows=len(rows))
