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

from dataclasses import dataclass

import numpy as np
from scipy.stats import spearmanr

from vgt7sim.control.base import Setup
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.scm import ErrorPredictor, SwitchingControl
from vgt7sim.errors import DivergenceError
from vgt7sim.params import Params
from vgt7sim.planning.planner import plan
from vgt7sim.sim.loop import ClosedLoop
from vgt7sim.sim.spec import RunSpec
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


@dataclass(frozen=True)
class MeasuredCandidates:
    """Candidate gains scored on the plant from one saved state of a run (what a fitness is judged against).

    Attributes:
        kinds: what each candidate is, (n,).
        kp, kv: the candidates' gains, (n, 7, 7) each.
        actual: the norm of the tip errors at 1, 2, 4, ... ``horizon`` periods measured on the plant with the
            candidate held [m] (inf if the plant diverged), (n,).
        e, ed: joint error and its rate at the state (7,) [m, rad; m/s, rad/s].
        delta: the SCM's disturbance estimate at the state (7,) [m/s^2, rad/s^2].
        jac: the controller model's tip Jacobian at the state (3, 7).
        period: control period [s].
        t_state: time of the state [s].
        horizon: the measured horizon [periods].
    """

    kinds: tuple[str, ...]
    kp: np.ndarray
    kv: np.ndarray
    actual: np.ndarray
    e: np.ndarray
    ed: np.ndarray
    delta: np.ndarray
    jac: np.ndarray
    period: float
    t_state: float
    horizon: int

    @property
    def genes(self) -> np.ndarray:
        """The candidates as the GA's genes (n, 98): Kp then Kv, row-major."""
        return np.concatenate((self.kp.reshape(-1, 49), self.kv.reshape(-1, 49)), axis=1)


def measure_candidates(*, case: int = 2, forces: bool = True, t_state: float = 0.3, seed: int = 0,
                       horizon: int = 64, n_random: int = 8) -> MeasuredCandidates:
    """Run to ``t_state`` under CFC, then score each candidate of :func:`candidate_gains` on the plant from there."""
    cs = case_study(case)
    spec = RunSpec(case=case, controller="scm", forces=forces, seed=seed,
                   controller_options={"threshold": 1e9})  # never switches
    traj = plan(cs.path, spec.model_params or Params.nominal())
    loop = ClosedLoop(spec, traj)
    for _ in range(int(round(t_state / spec.settings.control_period))):
        loop.advance()
    ctl: SwitchingControl = loop.controller  # type: ignore[assignment]
    plant = loop.plant
    q, qd = plant.q, plant.qd
    k = loop.k
    pred = ErrorPredictor(spec.settings.control_period, horizon)
    cands = candidate_gains(case, np.random.default_rng(seed + 1), n_random)
    state = loop.get_state()
    actual = np.empty(len(cands))
    for i, (_, kp, kv) in enumerate(cands):
        loop.set_state(state)
        trial = ComputedForceControl(loop.model, spec.settings.control_period, Setup(kp=kp, kv=kv))
        errs = []
        try:
            for j in range(1, pred.horizon + 1):
                loop.advance(trial)
                if j in pred.steps:
                    errs.append(np.linalg.norm(traj.r[k + j] - plant.tip) ** 2)
            actual[i] = float(np.sqrt(np.dot(errs, pred.weights)))
        except DivergenceError:
            actual[i] = np.inf
    return MeasuredCandidates(kinds=tuple(c[0] for c in cands), kp=np.array([c[1] for c in cands]),
                              kv=np.array([c[2] for c in cands]), actual=actual, e=traj.q[k] - q, ed=traj.qd[k] - qd,
                              delta=ctl.disturbance(qd), jac=loop.model.terms(q, qd, check=False).tip_jacobian,
                              period=spec.settings.control_period, t_state=k * spec.settings.control_period,
                              horizon=pred.horizon)


def rank_correlation(predicted: np.ndarray, actual: np.ndarray) -> float:
    """Spearman's rank correlation of a prediction with the plant's measure (non-finite values rank last)."""
    big = 1e300
    return float(spearmanr(np.where(np.isfinite(actual), actual, big), np.where(np.isfinite(predicted), predicted, big))[0])


def validate_fitness(*, case: int = 2, forces: bool = True, t_state: float = 0.3, seed: int = 0,
                     horizon: int = 64, n_random: int = 8) -> FitnessValidation:
    """Score candidate gains by prediction and on the plant (see the module docstring)."""
    m = measure_candidates(case=case, forces=forces, t_state=t_state, seed=seed, horizon=horizon, n_random=n_random)
    pred, one = ErrorPredictor(m.period, horizon), ErrorPredictor(m.period, 1)
    predicted = pred.fitness(m.kp, m.kv, m.e, m.ed, m.delta, m.jac)
    no_disturbance = pred.fitness(m.kp, m.kv, m.e, m.ed, np.zeros(7), m.jac)
    one_step = one.fitness(m.kp, m.kv, m.e, m.ed, m.delta, m.jac)
    return FitnessValidation(kinds=m.kinds, predicted=predicted, actual=m.actual, one_step=one_step,
                             no_disturbance=no_disturbance, spearman=rank_correlation(predicted, m.actual),
                             spearman_one_step=rank_correlation(one_step, m.actual), t_state=m.t_state,
                             horizon=m.horizon)
