"""Poses for a calibration: candidates inside the joint limits and away from assembly singularities, and a choice
among them that the identification sees best.

**Candidates** (:func:`candidate_poses`): encoder readings drawn uniformly inside the limits shrunk by a margin
(so that the true joints, a zero offset away, stay inside), kept when both triangles of each module are far from
flat: the sines of the angles at which the legs meet (beta - gamma, alpha - theta, beta and phi) are all above
``min_sine``. Near a flat triangle the legs stop determining the platform and the closed form divides by that sine.

**Selection** (:func:`select_poses`):

* ``d-optimal``: greedy D-optimal design on the scaled identification Jacobian restricted to the directions the tip
  sees: each next pose is the candidate that most increases ``log det(J^T J)``, by the matrix determinant lemma
  ``det(A + Jc^T Jc) = det(A) det(I + Jc A^-1 Jc^T)`` (a 3 x 3 determinant per candidate);
* ``i-optimal``: greedy I-optimal design for the tool: each next pose is the one that most lowers the tip's
  predicted variance averaged over a set of joints (``task_joints``: the joints a task will drive, e.g. Case 2's
  planned path; the candidates themselves, the workspace, when not given), ``trace(W (J^T J)^-1)`` with
  ``W = mean_q T_q^T T_q`` and ``T_q`` the tip's derivative with respect to the robot's parameters at q (the
  registration, which moves no tip, left out), by the Woodbury identity (a 3 x 3 solve per candidate). It spends
  the poses on what the task's accuracy depends on rather than on every parameter alike;
* ``random``: the first N candidates (they are drawn at random).

:func:`observability` gives the indices a user compares sets by: the smallest singular value, the condition
number and the D-index ``det(J^T J)^(1/2r)`` (geometric mean of the singular values).
"""

from __future__ import annotations

import numpy as np

import vgt7sim.libm as libm
from vgt7sim.calibration.identify import identifiability
from vgt7sim.calibration.model import N_PARAMETERS, PARAMETER_SCALES, measurement_jacobian, pack
from vgt7sim.errors import CalibrationError, UnknownNameError
from vgt7sim.model.vgt import module_angles
from vgt7sim.params import Params

#: How poses may be chosen.
SELECTIONS = ("d-optimal", "i-optimal", "random")


def assembly_quality(readings: np.ndarray, params: Params) -> np.ndarray:
    """The smallest sine of the triangles' angles at each pose (N,): 0 for a flat triangle, NaN where a module
    cannot be assembled."""
    readings = np.asarray(readings, dtype=float)
    worst = np.full(len(readings), np.inf)
    for cols, mod in ((slice(0, 3), params.module1), (slice(3, 6), params.module2)):
        legs = readings[:, cols]
        ang = module_angles(legs[:, 0], legs[:, 1], legs[:, 2], mod.b, mod.d, strict=False)
        sines = np.stack([np.sin(ang.beta - ang.gamma), np.sin(ang.alpha - ang.theta), np.sin(ang.beta),
                          np.sin(ang.alpha - ang.beta)], axis=-1)
        worst = np.minimum(worst, np.abs(sines).min(axis=-1))
    return worst


def candidate_poses(params: Params, n: int, rng: np.random.Generator, *, margin: float = 0.05,
                    min_sine: float = 0.3) -> np.ndarray:
    """``n`` candidate poses as encoder readings (n, 7) [m, rad] (module docstring).

    Args:
        params: the model the poses are planned with (nominal before a calibration).
        n: how many.
        rng: the random source.
        margin: fraction of each joint's range kept clear of its limits.
        min_sine: the smallest sine of a triangle's angle accepted.
    """
    if not 0.0 <= margin < 0.5:
        raise CalibrationError(f"margin must be in [0, 0.5), got {margin!r}")
    lo = params.lower + margin * (params.upper - params.lower)
    hi = params.upper - margin * (params.upper - params.lower)
    out: list[np.ndarray] = []
    for _ in range(1000):
        draw = rng.uniform(lo, hi, (max(4 * n, 64), 7))
        good = assembly_quality(draw, params) >= min_sine
        out.extend(draw[np.nan_to_num(good, nan=False).astype(bool)])
        if len(out) >= n:
            return np.array(out[:n])
    raise CalibrationError(f"could not draw {n} poses whose triangles all have sines >= {min_sine} inside the limits "
                           f"less {margin:.0%}: lower min_sine or margin")


def _scaled_rows(readings: np.ndarray, params: Params, basis: np.ndarray, *, robot_only: bool = False) -> np.ndarray:
    """The scaled Jacobian's rows at ``readings`` in the fitted directions (N, 3, r); ``robot_only``: the tip's own
    (the registration's columns zero)."""
    x = pack(params, np.eye(3), np.zeros(3))
    _, jac = measurement_jacobian(x, readings, params)
    jac = jac * PARAMETER_SCALES
    if robot_only:
        jac[:, :, 12:] = 0.0
    return jac @ basis


def select_poses(candidates: np.ndarray, n: int, params: Params, *, selection: str = "d-optimal",
                 rng: np.random.Generator | None = None, task_joints: np.ndarray | None = None) -> np.ndarray:
    """Indices of ``n`` poses chosen among ``candidates`` (module docstring).

    Args:
        candidates: encoder readings (M, 7) [m, rad].
        n: how many to choose (at most M).
        params: the model the choice is made with.
        selection: one of :data:`SELECTIONS`.
        rng: for ``random``: the order (None: the candidates' own order).
        task_joints: for ``i-optimal``: the joints (M, 7) whose tip the poses should predict best (None: the
            candidates).
    """
    if selection not in SELECTIONS:
        raise UnknownNameError("pose selection", selection, SELECTIONS)
    if not 1 <= n <= len(candidates):
        raise CalibrationError(f"cannot choose {n} poses from {len(candidates)} candidates")
    if selection == "random":
        order = np.arange(len(candidates)) if rng is None else rng.permutation(len(candidates))
        return order[:n]
    ident = identifiability(candidates, pack(params, np.eye(3), np.zeros(3)), params, noise=1.0)
    rows = _scaled_rows(candidates, params, ident.basis)
    r = rows.shape[-1]
    info = 1e-9 * np.trace(np.einsum("nij,nik->jk", rows, rows)) / r * np.eye(r)
    weight = None
    if selection == "i-optimal":
        task = candidates if task_joints is None else np.asarray(task_joints, dtype=float)
        tips = _scaled_rows(task, params, ident.basis, robot_only=True)
        weight = np.einsum("mij,mik->jk", tips, tips) / len(tips)
    chosen: list[int] = []
    free = np.ones(len(candidates), dtype=bool)
    for _ in range(n):
        inv = np.linalg.inv(info)
        if weight is None:  # D: log det(I + Jc A^-1 Jc^T)
            gain = np.linalg.slogdet(np.eye(3) + np.einsum("nij,jk,nlk->nil", rows, inv, rows))[1]
        else:  # I: trace(W A^-1) falls by trace(S^-1 B W B^T), B = Jc A^-1, S = I + B Jc^T
            b = rows @ inv
            s = np.eye(3) + np.einsum("nir,njr->nij", b, rows)
            gain = np.einsum("nij,nji->n", np.linalg.inv(s), np.einsum("nir,rs,njs->nij", b, weight, b))
        gain[~free] = -np.inf
        k = int(np.argmax(gain))
        chosen.append(k)
        free[k] = False
        info = info + rows[k].T @ rows[k]
    return np.array(chosen)


def observability(readings: np.ndarray, params: Params, *, noise: float = 1.0) -> dict[str, float]:
    """The observability indices of a set of poses (module docstring), with the scaled Jacobian at ``params``
    (singular values in units of ``noise`` per parameter scale)."""
    ident = identifiability(readings, pack(params, np.eye(3), np.zeros(3)), params, noise=noise)
    sv = ident.singular_values[: ident.rank]
    return {"smallest_singular_value": float(sv[-1]), "condition_number": ident.condition_number,
            "d_index": libm.exp(float(np.mean(libm.log(sv)))), "rank": ident.rank, "parameters": N_PARAMETERS}
