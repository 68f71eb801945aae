"""Identification: the geometric parameters, the encoders' zero offsets and the tracker's registration from the
encoder readings and the tracker's readings at a set of poses, by nonlinear least squares on the controller's
kinematics with the analytic Jacobian of :mod:`vgt7sim.calibration.model`.

Steps (:func:`identify`):

1. **Registration alone**: the nominal model's tips at the readings against the tracker's points, in closed form
   (:func:`kabsch`, the least-squares rotation and translation), so that the full fit starts a few micrometres, not
   centimetres, from its answer.
2. **Identifiability** (:func:`identifiability`): the singular values of the Jacobian scaled by the tracker's noise
   (rows) and by each parameter's expected size (columns, :data:`~vgt7sim.calibration.model.PARAMETER_SCALES`). A
   direction whose singular value is zero to rounding (the twist encoder's offset: the tip lies on the twist axis)
   no tip measurement can see; it is named and fixed at its nominal value, not left to wander. The condition number
   of the rest is reported, with its weakest combination (a common offset of one module's three legs, which trades
   against the registration and h1).
3. **The fit** in the identifiable directions only, Levenberg-Marquardt (``scipy.optimize.least_squares``,
   ``method="lm"``). A pose that cannot be assembled at a trial point costs a constant and adds no gradient, so it
   penalises only itself and the step that caused it is rejected.
4. **Uncertainty**: the covariance ``s^2 (J^T J)^-1`` with ``s`` the residuals' own RMS (the fit's standard
   deviations), and the same with the tracker's stated noise (what the poses promise before any measurement, used to
   refuse a fit that would mean nothing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from vgt7sim.calibration.model import (
    DISPLAY,
    N_PARAMETERS,
    PARAMETER_NAMES,
    PARAMETER_SCALES,
    measurement_jacobian,
    pack,
    predict,
    unpack,
)
from vgt7sim.errors import CalibrationError
from vgt7sim.params import Params

#: Why a parameter may be unidentifiable from the tip alone, for the report.
REASONS = {"psi3_offset": "the tip lies on the twist axis, so no tip measurement sees the twist encoder's zero"}
#: A singular value below this fraction of the largest is a direction no measurement sees (zero to rounding).
NULL_RTOL = 1e-9
#: The residual, in units of the tracker's noise, of a pose that cannot be assembled at a trial point.
UNASSEMBLED_PENALTY = 1e4
#: A fit means nothing when the poses and the noise leave a geometric parameter more uncertain than this many times
#: the error a calibration expects to find (its scale).
MEANINGLESS = 1.0
#: The geometric parameters and the offsets (the registration is a nuisance: only its fit matters).
_ROBOT = slice(0, 12)


def describe(direction: np.ndarray, *, terms: int = 4, floor: float = 0.1, names=PARAMETER_NAMES) -> str:
    """A unit direction of the scaled parameters (named ``names``) as its largest terms, e.g. ``0.59 s1_offset +
    0.53 v1_offset``; after the first, none below ``floor``."""
    order = np.argsort(-np.abs(direction))
    parts = []
    for i in order[:terms]:
        if abs(direction[i]) < floor and parts:
            break
        parts.append(f"{direction[i]:+.2f} {names[i]}")
    text = " ".join(parts).lstrip("+")
    return text


@dataclass(frozen=True)
class Identifiability:
    """What a set of poses lets a fit see (module docstring, step 2).

    Attributes:
        singular_values: of the scaled Jacobian, descending, the unseen ones included (zero to rounding); in units of
            the tracker's noise per parameter scale.
        basis: (18, r) orthonormal directions of the scaled parameters that the fit adjusts.
        fixed: each direction no measurement sees, described (:func:`describe`) with its reason when known.
        condition_number: largest over smallest singular value of the directions fitted.
        weakest: the direction with the smallest singular value fitted, described.
        std_expected: each parameter's standard deviation the poses promise at the stated noise [its unit] (0 for a
            fixed one).
        visible: how many parameters, of those not fixed by request, move a tip at these poses at all.
    """

    singular_values: np.ndarray
    basis: np.ndarray
    fixed: tuple[str, ...]
    condition_number: float
    weakest: str
    std_expected: np.ndarray
    visible: int

    @property
    def rank(self) -> int:
        """How many directions the fit adjusts."""
        return int(self.basis.shape[1])


def _jacobian(x: np.ndarray, readings: np.ndarray, base: Params) -> np.ndarray:
    m, jac = measurement_jacobian(x, readings, base)
    bad = ~np.isfinite(m).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise CalibrationError(f"pose {k} (readings {np.round(readings[k], 6).tolist()}) cannot be assembled with the "
                               "model's geometry; choose poses inside the joint limits, away from flat triangles")
    return jac


def identifiability(readings: np.ndarray, x: np.ndarray, base: Params, *, noise: float,
                    fix: tuple[str, ...] = ()) -> Identifiability:
    """The identifiability of the parameters from tracker readings at ``readings`` (N, 7), at the point ``x``.

    Args:
        readings: encoder readings of the poses (N, 7) [m, rad].
        x: the parameter vector where the Jacobian is taken (18,).
        base: the parameters that are not calibrated.
        noise: the tracker's noise per axis [m] (> 0; it scales the singular values, not the directions).
        fix: parameters to hold at their value by name (besides the ones nothing sees).
    """
    fix = tuple(dict.fromkeys(fix))  # each once
    unknown = [f for f in fix if f not in PARAMETER_NAMES]
    if unknown:
        raise CalibrationError(f"cannot fix {unknown[0]!r}: not a calibration parameter; they are "
                               f"{', '.join(PARAMETER_NAMES)}")
    jac = _jacobian(x, readings, base).reshape(-1, N_PARAMETERS) * PARAMETER_SCALES / noise
    keep = np.array([n not in fix for n in PARAMETER_NAMES])
    visible = int(np.count_nonzero(np.abs(jac[:, keep]).max(axis=0) > 0))
    _, sv, vt = np.linalg.svd(jac[:, keep], full_matrices=True)
    sv = np.concatenate((sv, np.zeros(int(keep.sum()) - len(sv))))  # fewer rows than columns: the rest is zero
    full = np.zeros((N_PARAMETERS, int(keep.sum())))
    full[keep] = vt.T
    seen = sv > NULL_RTOL * sv[0]
    basis, null = full[:, seen], full[:, ~seen]
    fixed = [f"{n} (fixed by request)" for n in fix]
    for v in null.T:
        text = describe(v)
        single = PARAMETER_NAMES[int(np.argmax(np.abs(v)))]
        reason = REASONS.get(single) if abs(v).max() > 0.999 else None
        fixed.append(f"{text}" + (f" ({reason})" if reason else " (a combination the poses cannot see)"))
    s_fit = sv[seen]
    if len(s_fit) == 0:
        raise CalibrationError("the poses see no parameter at all")
    cov = (basis / s_fit**2) @ basis.T  # scaled parameters, unit noise
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None)) * PARAMETER_SCALES
    return Identifiability(singular_values=sv, basis=basis, fixed=tuple(fixed),
                           condition_number=float(s_fit[0] / s_fit[-1]), weakest=describe(basis[:, -1]),
                           std_expected=std, visible=visible)


def check_design(readings: np.ndarray, x: np.ndarray, base: Params, *, noise: float,
                 fix: tuple[str, ...] = (), what: str | None = None) -> Identifiability:
    """The identifiability of a set of poses, refused when the fit could not mean anything: fewer equations than
    parameters a tip can see, or a tracker noise that leaves a geometric parameter more uncertain than the error it
    is meant to correct (a calibration checks its poses so before measuring any). ``what``: what makes the noise,
    for the message (default: the tracker).

    Raises:
        CalibrationError: naming the count, or the condition number, the weakest direction and the parameter.
    """
    n = len(readings)
    fix = tuple(dict.fromkeys(fix))
    ident = identifiability(readings, x, base, noise=noise if noise > 0 else 1e-6, fix=fix)
    seen = ident.visible
    if 3 * n < seen:
        raise CalibrationError(f"{n} poses give {3 * n} equations for the {seen} parameters a tip can see; use at "
                               f"least {math.ceil(seen / 3)} poses (tens in practice: 50 reach micrometres)")
    worst = int(np.argmax(ident.std_expected[_ROBOT] / PARAMETER_SCALES[_ROBOT]))
    ratio = ident.std_expected[worst] / PARAMETER_SCALES[worst]
    if noise > 0 and ratio > MEANINGLESS:
        unit, k = DISPLAY[worst]
        raise CalibrationError(
            f"{what or f'a tracker noise of {noise * 1e6:g} um'} makes this fit meaningless: the scaled "
            "identification Jacobian's "
            f"condition number is {ident.condition_number:.3g} (its weakest direction {ident.weakest}), so {n} poses "
            f"would determine {PARAMETER_NAMES[worst]} only to +-{ident.std_expected[worst] * k:.3g} {unit}, more than "
            f"the {PARAMETER_SCALES[worst] * k:g} {unit} error it is meant to correct; use more or better-chosen poses "
            "or a better tracker")
    return ident


def kabsch(points: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation Q and translation c that best map ``points`` (N, 3) onto ``targets`` (N, 3) in least squares
    (``targets ~ points Q^T + c``), in closed form (the SVD of the cross-covariance, with the reflection removed)."""
    pc, tc = points.mean(axis=0), targets.mean(axis=0)
    h = (points - pc).T @ (targets - tc)
    u, _, vt = np.linalg.svd(h)
    sign = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rot = vt.T @ np.diag([1.0, 1.0, sign]) @ u.T
    return rot, tc - rot @ pc


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`.

    Attributes:
        x: the identified parameter vector (18,) (:data:`~vgt7sim.calibration.model.PARAMETER_NAMES`).
        std: each parameter's standard deviation from the fit [its unit] (0 for a fixed one).
        params: the calibrated model: ``base`` with the identified geometry and encoder offsets.
        rotation, translation: the identified registration ({0} to the tracker's frame).
        identifiability: what the poses let the fit see.
        residual_rms: RMS of the fit's residuals per axis [m].
        residual_max: the largest residual distance of a pose [m].
        evaluations: function evaluations of the fit.
        poses: how many poses.
        noise: the tracker's stated noise [m].
    """

    x: np.ndarray
    std: np.ndarray
    params: Params
    rotation: np.ndarray
    translation: np.ndarray
    identifiability: Identifiability
    residual_rms: float
    residual_max: float
    evaluations: int
    poses: int
    noise: float

    def table(self, truth: np.ndarray | None = None) -> list[dict]:
        """One row per parameter: name, unit, estimate, standard deviation and (given the truth) the error."""
        rows = []
        for i, name in enumerate(PARAMETER_NAMES):
            unit, k = DISPLAY[i]
            row = {"parameter": name, "unit": unit, "estimate": self.x[i] * k, "std": self.std[i] * k}
            if truth is not None:
                row["error"] = (self.x[i] - truth[i]) * k
            rows.append(row)
        return rows


def _check_inputs(readings, measurements, noise) -> tuple[np.ndarray, np.ndarray, float]:
    readings = np.asarray(readings, dtype=float)
    measurements = np.asarray(measurements, dtype=float)
    if readings.ndim != 2 or readings.shape[1] != 7:
        raise CalibrationError(f"readings must have shape (N, 7), got {readings.shape}")
    if measurements.shape != (len(readings), 3):
        raise CalibrationError(f"tracker readings must have shape ({len(readings)}, 3), one per pose, got "
                               f"{measurements.shape}")
    for name, a in (("readings", readings), ("tracker readings", measurements)):
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            raise CalibrationError(f"{name} of pose {int(np.flatnonzero(bad)[0])} are not finite")
    if isinstance(noise, bool) or not isinstance(noise, int | float) or not (math.isfinite(noise) and noise >= 0):
        raise CalibrationError(f"tracker noise must be a finite number >= 0 [m], got {noise!r}")
    return readings, measurements, float(noise)


def identify(readings, measurements, base: Params | None = None, *, noise: float = 10e-6,
             fix: tuple[str, ...] = (), max_evaluations: int = 500) -> Identification:
    """Identify the geometry, the encoder offsets and the registration (module docstring).

    Args:
        readings: the encoders' readings at each pose (N, 7) [m, rad].
        measurements: the tracker's reading of the tip at each pose, in its frame (N, 3) [m].
        base: the nominal model the fit starts from (and whose other parameters it keeps); nominal if None.
        noise: the tracker's stated noise per axis [m]; 0 for an exact tracker (the fit then scales by 1 um).
        fix: parameters held at ``base`` 's values, by name.
        max_evaluations: bound on the fit's function evaluations.

    Raises:
        CalibrationError: too few poses for the parameters the poses see, a pose the model cannot assemble, non-finite
            input, or a noise that leaves a parameter more uncertain than the error it is meant to correct.
    """
    readings, measurements, noise = _check_inputs(readings, measurements, noise)
    base = base or Params.nominal()
    n = len(readings)
    if 3 * n < 6:
        raise CalibrationError(f"{n} poses give {3 * n} equations; even the registration alone needs 6: use at least "
                               "2 poses, and for the geometry at least 6 (tens in practice)")
    x_nominal = pack(base, np.eye(3), np.zeros(3))
    tips = predict(x_nominal, readings, base)
    bad = ~np.isfinite(tips).all(axis=1)
    if bad.any():
        _jacobian(x_nominal, readings, base)  # names the pose
    rot, trans = kabsch(tips, measurements)
    x0 = pack(base, rot, trans)
    scale_noise = noise if noise > 0 else 1e-6
    ident = check_design(readings, x0, base, noise=noise, fix=fix)
    basis = PARAMETER_SCALES[:, None] * ident.basis  # parameter change per unit of z

    def residual(z):
        m = predict(x0 + basis @ z, readings, base)
        res = (m - measurements) / scale_noise
        res[~np.isfinite(res).all(axis=1)] = UNASSEMBLED_PENALTY
        return res.ravel()

    def jacobian(z):
        m, jac = measurement_jacobian(x0 + basis @ z, readings, base)
        jac = jac @ basis / scale_noise
        jac[~np.isfinite(m).all(axis=1)] = 0.0
        return jac.reshape(3 * n, -1)

    sol = least_squares(residual, np.zeros(ident.rank), jac=jacobian, method="lm", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15, max_nfev=max_evaluations)
    x = x0 + basis @ sol.x
    res = residual(sol.x).reshape(n, 3) * scale_noise
    if np.abs(res).max() >= UNASSEMBLED_PENALTY * scale_noise * 0.5:
        raise CalibrationError("the fit ended where some poses cannot be assembled; the starting model is too far "
                               "from the robot")
    dof = max(3 * n - ident.rank, 1)
    s2 = float(np.sum(res**2)) / dof / scale_noise**2
    jr = jacobian(sol.x)
    cov_z = s2 * np.linalg.pinv(jr.T @ jr)
    std = np.sqrt(np.clip(np.diag(basis @ cov_z @ basis.T), 0.0, None))
    g = unpack(x, base)
    return Identification(x=x, std=std, params=g.params, rotation=g.rotation, translation=g.translation,
                          identifiability=ident, residual_rms=float(np.sqrt(np.mean(res**2))),
                          residual_max=float(np.sqrt((res**2).sum(axis=1)).max()), evaluations=int(sol.nfev),
                          poses=n, noise=noise)
