"""Does the SCM's fitness separate good gains from bad? A check against the MuJoCo plant.

From a state of a real run (by default Case 2 with forces at t = 0.3 s, where CFC leaves an
error well above the threshold), a set of candidate gain pairs is scored twice:

* *predicted*: :class:`vgt7sim.control.scm.ErrorPredictor`, exactly as the GA sees it;
* *actual*: the plant is restored to the saved state (and the disturbance generator to its
  saved state) and run for the horizon with the candidate gains held, measuring the same
  norm of the tip errors at 1, 2, 4, ... periods on MuJoCo's tip site.

The rank correlation of the two (Spearman) says how well the prediction orders candidates;
the same is computed for a one-period prediction, which cannot tell bounded gains apart.
Reads MuJoCo (through the plant) only to validate; the controllers never do.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from scipy.stats import spearmanr

from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.scm import ErrorPredictor, SwitchingControl
from vgt7sim.errors import DivergenceError
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.loop import ClosedLoop, RunSpec
from vgt7sim.tasks.cases import case_study


@dataclass(frozen=True)
class FitnessValidation:
    """Predicted vs measured fitness of candidate gains at one state.

    Attributes:
        kinds: what each candidate is (``fixed``, ``diag x0.3``, ``random full`` ...).
        predicted: fitness predicted over the horizon [m], (n,).
        actual: the same norm measured on the plant [m] (inf if the plant diverged), (n,).
        one_step: fitness predicted over one period [m], (n,).
        no_disturbance: fitness predicted over the horizon without the disturbance estimate [m], (n,).
        spearman: rank correlation of predicted and actual.
        spearman_one_step: rank correlation of the one-step prediction and actual.
        t_state: time of the state [s].
        horizon: horizon [periods].
    """

    kinds: tuple[str, ...]
    predicted: np.ndarray
    actual: np.ndarray
    one_step: np.ndarray
    no_disturbance: np.ndarray
    spearman: float
    spearman_one_step: float
    t_state: float
    horizon: int


def candidate_gains(case: int, rng: np.random.Generator, n_random: int = 8):
    """Candidate (kind, Kp, Kv): the fixed gains, diagonal scalings, random full matrices."""
    cs = case_study(case)
    eye = np.eye(7)
    out = [("fixed", cs.kp * eye, cs.kv * eye)]
    for f in (0.02, 0.05, 0.1, 0.3, 0.6):
        out.append((f"diag x{f:g}", f * cs.kp * eye, f * cs.kv * eye))
    for _ in range(n_random):  # the GA's initial distribution: every element uniform in the bounds
        out.append(("random full", rng.uniform(*cs.kp_bounds, (7, 7)), rng.uniform(*cs.kv_bounds, (7, 7))))
    for _ in range(n_random):  # near the fixed gains: small random couplings
        kp = cs.kp * eye + rng.uniform(0, 0.05 * cs.kp_bounds[1], (7, 7)) * (1 - eye)
        kv = cs.kv * eye + rng.uniform(0, 0.05 * cs.kv_bounds[1], (7, 7)) * (1 - eye)
        out.append(("fixed + coupling", kp, kv))
    return out


def validate_fitness(*, case: int = 2, forces: bool = True, t_state: float = 0.3, seed: int = 0,
                     horizon: int = 64, n_random: int = 8) -> FitnessValidation:
    """Score candidate gains by prediction and on the plant (see the module docstring)."""
    cs = case_study(case)
    spec = RunSpec(case=case, controller="scm", forces=forces, seed=seed, threshold=1e9)  # never switches
    traj = plan(cs.trajectory, spec.model_params or Params.nominal())
    loop = ClosedLoop(spec, traj)
    k_state = int(round(t_state / spec.settings.control_period))
    for _ in range(k_state):
        loop.advance()
    ctl: SwitchingControl = loop.controller  # type: ignore[assignment]
    plant = loop.plant
    q, qd = plant.q, plant.qd
    k = loop.k
    e, ed = traj.q[k] - q, traj.qd[k] - qd
    delta = ctl.disturbance(qd)
    jac = loop.model.terms(q, qd, check=False).tip_jacobian
    pred = ErrorPredictor(spec.settings.control_period, horizon)
    one = ErrorPredictor(spec.settings.control_period, 1)
    cands = candidate_gains(case, np.random.default_rng(seed + 1), n_random)
    kps = np.array([c[1] for c in cands])
    kvs = np.array([c[2] for c in cands])
    predicted = pred.fitness(kps, kvs, e, ed, delta, jac)
    no_disturbance = pred.fitness(kps, kvs, e, ed, np.zeros(7), jac)
    one_step = one.fitness(kps, kvs, e, ed, delta, jac)
    state = plant.get_state()
    rng_state = copy.deepcopy(loop.force_rng.bit_generator.state)
    actual = np.empty(len(cands))
    for i, (_, kp, kv) in enumerate(cands):
        plant.set_state(state)
        loop.force_rng.bit_generator.state = copy.deepcopy(rng_state)
        loop.k = k
        trial = ComputedForceControl(loop.model, kp, kv)
        errs = []
        try:
            for j in range(1, pred.horizon + 1):
                loop.advance(trial)
                if j in pred.steps:
                    errs.append(np.linalg.norm(traj.r[k + j] - plant.tip) ** 2)
            actual[i] = float(np.sqrt(np.dot(errs, pred.weights)))
        except DivergenceError:
            actual[i] = np.inf
    finite = np.isfinite(actual)
    rho = float(spearmanr(np.where(finite, actual, 1e300), np.where(np.isfinite(predicted), predicted, 1e300))[0])
    rho1 = float(spearmanr(np.where(finite, actual, 1e300), one_step)[0])
    return FitnessValidation(kinds=tuple(c[0] for c in cands), predicted=predicted, actual=actual, one_step=one_step,
                             no_disturbance=no_disturbance,
                             spearman=rho, spearman_one_step=rho1, t_state=k * spec.settings.control_period,
                             horizon=pred.horizon)
