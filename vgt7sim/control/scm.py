"""The switching control method (SCM): computed-force control with GA-tuned gains above a threshold.

The controller sees only what a real controller would (measurements and its own model); never imports MuJoCo.

SCM: CFC with the fixed diagonal gains; while the controller's estimate of the tip error
``|r_d - P(q)|`` exceeds the threshold, a genetic algorithm chooses full 7x7 Kp and Kv at every
control step. Its fitness is a *prediction* of the tip error the candidate gains would give
(:class:`ErrorPredictor`):

* Under CFC the joint error obeys ``e-ddot = -Kp e - Kv e-dot + delta``, where ``delta`` is the
  part of the acceleration the model does not explain (model mismatch, external forces).
  ``delta`` is estimated from the last control period as ``q-ddot_ref - (q-dot_k - q-dot_{k-1}) / T``
  (a time-delay disturbance estimate) and held over the horizon.
* The error is propagated with the exact zero-order-hold map of the 1 kHz loop over a horizon
  of ``horizon`` periods (:data:`DEFAULT_HORIZON`, 16 ms, by default), for the whole population at once, and
  mapped to the tip with the model's Jacobian, ``e_tip = J e``.
* Fitness: the Euclidean norm of the predicted tip errors over the horizon (sampled at
  1, 2, 4, ... periods, each weighted by the time it stands for).

Why 16 periods, measured against the plant: ``docs/results/ga.md`` ("The predictor's horizon").

A one-step prediction cannot tell bounded gains apart (the gains move the error by
``T^2 Kp e / 2``, 0.25 % of it at Kp = 5000 and T = 1 ms); over a horizon comparable to the
closed-loop time constants the predicted errors of good and bad gains differ by orders of
magnitude, and unstable candidates are recognised as such.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from typing import ClassVar

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control import kernels
from vgt7sim.control.base import STANDARD_DIAGNOSTICS, Action, Diagnostic, Observation, Setup
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.control.ga import Codec, GASettings, initial_population, minimize
from vgt7sim.errors import ParameterError
from vgt7sim.lti import linear_map
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.options import Option

#: the GA's prediction horizon [control periods] (see the module docstring for how it was chosen)
DEFAULT_HORIZON = 16


class ErrorPredictor:
    """Predicted tip error of candidate gain pairs over a horizon (see the module docstring).

    Args:
        period: control period T [s].
        horizon: prediction horizon in periods (rounded up to a power of two).
    """

    def __init__(self, period: float, horizon: int = DEFAULT_HORIZON) -> None:
        if horizon < 1:
            raise ParameterError(f"prediction horizon must be >= 1 period, got {horizon!r}")
        self.period = float(period)
        self.levels = int(np.ceil(np.log2(horizon)))
        self.horizon = 1 << self.levels
        steps = 1 << np.arange(self.levels + 1)                  # 1, 2, 4, ..., horizon
        self.steps = steps
        self._steps = steps.astype(np.int64)
        self.weights = np.diff(np.concatenate(([0], steps))).astype(float)  # time each sample stands for
        t = self.period
        base = np.eye(15)
        base[:7, 7:14] = t * np.eye(7)
        self._base = base
        self._c = (0.5 * t * t, t)

    def transition(self, kp: np.ndarray, kv: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """One-period maps of the augmented error state [e, e-dot, 1], shape (P, 15, 15)."""
        half_t2, t = self._c
        a = np.repeat(self._base[None], kp.shape[0], axis=0)
        gains = np.concatenate((kp, kv), axis=2)                 # (P, 7, 14): acceleration = -[Kp Kv] x + delta
        a[:, :7, :14] -= half_t2 * gains
        a[:, 7:14, :14] -= t * gains
        a[:, :7, 14] = half_t2 * delta
        a[:, 7:14, 14] = t * delta
        return a

    def tip_errors(self, kp: np.ndarray, kv: np.ndarray, e: np.ndarray, ed: np.ndarray, delta: np.ndarray,
                   jac: np.ndarray) -> np.ndarray:
        """Predicted tip errors J e at 1, 2, 4, ... periods, shape (P, levels + 1, 3) [m]."""
        a = self.transition(kp, kv, delta)
        x0 = np.concatenate((e, ed, [1.0]))
        out = np.empty((kp.shape[0], self.levels + 1, 3))
        with np.errstate(over="ignore", invalid="ignore"):
            for i in range(self.levels + 1):
                if i:
                    a = la.matmul(a, a)
                out[:, i] = la.matmul(la.matmul(a[:, :7, :], x0), jac.T)
        return out

    def fitness(self, kp: np.ndarray, kv: np.ndarray, e: np.ndarray, ed: np.ndarray, delta: np.ndarray,
                jac: np.ndarray) -> np.ndarray:
        """Euclidean norm of the predicted tip-error trajectory, shape (P,) [m]."""
        errs = self.tip_errors(kp, kv, e, ed, delta, jac)
        with np.errstate(over="ignore", invalid="ignore"):
            sq = np.einsum("pik,pik->pi", errs, errs)
            f = np.sqrt(la.matmul(sq, self.weights))
        return np.where(np.isfinite(f), f, np.inf)


    def gene_fitness(self, e: np.ndarray, ed: np.ndarray, delta: np.ndarray, jac: np.ndarray):
        """The GA's fitness: genes (P, 98) = (Kp row-major, Kv row-major) -> predicted error (P,) [m]."""

        def fitness(genes: np.ndarray) -> np.ndarray:
            return self.fitness(genes[:, :49].reshape(-1, 7, 7), genes[:, 49:].reshape(-1, 7, 7), e, ed, delta, jac)

        return fitness

    def kernel_args(self, e: np.ndarray, ed: np.ndarray, delta: np.ndarray, jac: np.ndarray, *,
                    force_weight: float = 0.0, mass_matrix: np.ndarray | None = None,
                    force_offset: np.ndarray | None = None, qdd_des: np.ndarray | None = None) -> tuple:
        """The arguments after ``genes`` of :func:`vgt7sim.control.kernels.predicted_fitness`: the same fitness,
        propagated period by period in compiled code (equal to :meth:`fitness` within rounding; tested)."""
        z7 = np.zeros(7)
        return (np.asarray(e, float), np.asarray(ed, float), np.asarray(delta, float), np.ascontiguousarray(jac, float),
                self.period, self._steps, self.weights, float(force_weight),
                np.zeros((7, 7)) if mass_matrix is None else np.ascontiguousarray(mass_matrix, float),
                z7 if force_offset is None else np.asarray(force_offset, float),
                z7 if qdd_des is None else np.asarray(qdd_des, float))


#: the SCM's GA back ends (:class:`SwitchingControl`'s ``backend``)
BACKENDS = ("compiled", "reference")


def _non_negative(x: object) -> str | None:
    return None if x >= 0 else "must be >= 0"  # type: ignore[operator]


def _fraction(x: object) -> str | None:
    return None if 0 < x <= 1 else "must be in (0, 1]"  # type: ignore[operator]


#: The longest prediction horizon and GA latency [control periods]: a second at 1 kHz, beyond every time constant of
#: the error dynamics (a GA run's cost grows with the horizon: about 8 ms at 16 periods here).
MAX_HORIZON = 1024
MAX_LATENCY = 1000


def _horizon(x: object) -> str | None:
    return None if 1 <= x <= MAX_HORIZON else f"must be in [1, {MAX_HORIZON}]"  # type: ignore[operator]


def _latency(x: object) -> str | None:
    return None if 0 <= x <= MAX_LATENCY else f"must be in [0, {MAX_LATENCY}]"  # type: ignore[operator]


def _positive_or_none(x: object) -> str | None:
    return None if x is None or x > 0 else "must be > 0"  # type: ignore[operator]


class SwitchingControl(ComputedForceControl):
    """The switching control method: CFC, with GA-tuned full gain matrices above the threshold.

    Built as every controller is, ``SwitchingControl(model, period, setup)``: the fixed (CFC) gains, the GA's
    bounds of every element of Kp and Kv (``setup.kp_bounds``, ``setup.kv_bounds``), the threshold
    (``setup.threshold`` unless the option sets one) and the GA's random source (``setup.rng``) come from the
    setup. Its options (``setup.options``, :attr:`options`):

    * ``threshold``: switching threshold on the estimated tip error [m], > 0 (None: the setup's);
    * ``ga``: GA settings (:class:`~vgt7sim.control.ga.GASettings`, the paper's by default);
    * ``horizon``: prediction horizon [control periods];
    * ``warm_start``: seed each GA run with the previous step's best gains (besides the fixed ones);
    * ``force_weight``: W [m/N] of the change of actuator force in the GA's fitness: a candidate's fitness is its
      predicted tip-error norm plus ``W |F(candidate) - F(previous period)|`` (0: the paper's SCM);
    * ``blend``: the gains applied move a fraction ``blend`` of the way from the last applied gains to the chosen
      ones each period, 0 < blend <= 1 (1: the paper's SCM, the chosen gains at once);
    * ``latency``: GA latency L [control periods], an integer >= 0: the gains the GA chose from the state of
      period k are applied from period k + L, as when the GA runs on its own core beside the loop; until
      they arrive the fixed gains apply, and a result still on its way when the error falls below the
      threshold is dropped (0: the paper's SCM, the chosen gains at once);
    * ``backend``: ``"compiled"`` (the GA and the fitness in numba, :mod:`vgt7sim.control.kernels`) or
      ``"reference"`` (the numpy GA on :meth:`ErrorPredictor.fitness`, squaring the one-period map);
      the two agree up to the rounding of the fitness (tested).
    """

    name = "scm"
    diagnostics: ClassVar[dict[str, Diagnostic]] = {**STANDARD_DIAGNOSTICS, "ga_time": Diagnostic(unit="s", timing=True)}
    options: ClassVar[dict[str, Option]] = {
        "threshold": Option(None, (float,), "m", "switching threshold on the estimated tip error (None: the case's)",
                            nullable=True, check=_positive_or_none),
        "ga": Option(GASettings(), (GASettings,), "", "the GA's settings (the paper's by default)"),
        "horizon": Option(DEFAULT_HORIZON, (int,), "control periods", "the GA's prediction horizon",
                          check=_horizon),
        "warm_start": Option(True, (bool,), "", "seed each GA run with the previous best gains"),
        "force_weight": Option(0.0, (float,), "m/N", "weight of the change of force in the GA's fitness",
                               check=_non_negative),
        "blend": Option(1.0, (float,), "", "fraction of the way to the GA's gains applied each period",
                        check=_fraction),
        "latency": Option(0, (int,), "control periods", "periods until the GA's gains apply",
                          check=_latency),
        "backend": Option("compiled", (str,), "", "the GA's implementation", choices=BACKENDS),
    }

    def __init__(self, model: DynamicsModel, period: float, setup: Setup) -> None:
        super().__init__(model, period, setup)
        o = self.opts
        threshold = setup.threshold if o["threshold"] is None else o["threshold"]
        if threshold is None or not (np.isfinite(threshold) and threshold > 0):
            raise ParameterError(f"SCM threshold must be a finite number > 0 [m], got {threshold!r}")
        if setup.rng is None:
            raise ParameterError("SCM needs a random source for its GA: Setup(rng=numpy.random.default_rng(seed))")
        for name, (lo, hi) in (("kp_bounds", setup.kp_bounds), ("kv_bounds", setup.kv_bounds)):
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
                raise ParameterError(f"SCM {name} must satisfy 0 <= lower <= upper (finite), got {(lo, hi)!r}")
        self.threshold = float(threshold)
        self.latency = int(o["latency"])
        self.backend = str(o["backend"])
        self.force_weight = float(o["force_weight"])
        self.blend = float(o["blend"])
        self.rng = setup.rng
        self.ga = o["ga"]
        self.predictor = ErrorPredictor(self.period, int(o["horizon"]))
        self.warm_start = bool(o["warm_start"])
        kp_bounds, kv_bounds = setup.kp_bounds, setup.kv_bounds
        self.lower = np.concatenate((np.full(49, kp_bounds[0]), np.full(49, kv_bounds[0])))
        self.upper = np.concatenate((np.full(49, kp_bounds[1]), np.full(49, kv_bounds[1])))
        self._fixed = np.concatenate((self.kp.ravel(), self.kv.ravel()))
        self._codec = Codec(self.lower, self.upper, self.ga.bits, self.ga.encoding)
        self._fixed_bits = self._codec.encode(self._fixed[None])[0]
        self.reset()

    def reset(self) -> None:
        self._prev_qd = None
        self._prev_qdd_ref = None
        self._prev_force = None
        self._best = None
        self._best_bits: np.ndarray | None = None  # the chromosome of _best (encoding it again gives these bits)
        self._applied = (self.kp, self.kv)
        self._pending: deque[np.ndarray] = deque()  # the GA's choices still on their way (latency)

    def choose_gains(self, obs: Observation, terms, delta: np.ndarray) -> tuple[np.ndarray, float]:
        """One GA run from the state of ``obs``: ``(best genes (98,), predicted fitness [m])``."""
        e, ed = obs.q_des - obs.q, obs.qd_des - obs.qd
        penalty = self.force_weight > 0 and self._prev_force is not None
        if self.backend == "reference":
            initial = np.array([self._fixed] + ([self._best] if self.warm_start and self._best is not None else []))
            fitness = self.predictor.gene_fitness(e, ed, delta, terms.tip_jacobian)
            if penalty:
                fitness = self._force_change_penalty(fitness, obs, terms)
            res = minimize(fitness, self.lower, self.upper, rng=self.rng, settings=self.ga, initial=initial,
                           operators="reference")
            return res.best, res.best_fitness
        args = self.predictor.kernel_args(e, ed, delta, terms.tip_jacobian, **({
            "force_weight": self.force_weight, "mass_matrix": terms.mass_matrix,
            "force_offset": terms.bias - self._prev_force, "qdd_des": obs.qdd_des} if penalty else {}))
        warm = self.warm_start and self._best_bits is not None
        bits0 = np.stack([self._fixed_bits, self._best_bits]) if warm else self._fixed_bits[None]
        pop, d = initial_population(self._codec, self.ga, self.rng, initial_bits=bits0)
        best, best_f, _ = kernels.scm_activation(np.packbits(pop, axis=1), d.offset, d.keys, d.cross, d.swap, d.flips,
                                             self.lower, self.upper, self.ga.bits, self._codec.gray,
                                             self.ga.crossover_rate, self.ga.elitism, *args)
        self._best_bits = np.unpackbits(best, count=pop.shape[1])
        return self._codec.decode(self._best_bits[None])[0], float(best_f)

    def _arrived(self, genes: np.ndarray | None) -> np.ndarray | None:
        """The GA result that applies this period under the latency: the one chosen ``latency`` periods ago
        (None while none has arrived); ``genes`` is this period's result (None: the switch is off)."""
        if genes is None:
            self._pending.clear()
            return None
        if self.latency == 0:
            return genes
        self._pending.append(genes)
        return self._pending.popleft() if len(self._pending) > self.latency else None

    def _force_change_penalty(self, fitness, obs: Observation, terms):
        """``fitness`` plus ``W |F(candidate) - F(previous)|`` for each candidate of the population [m]."""
        e, ed = obs.q_des - obs.q, obs.qd_des - obs.qd
        m, bias, f_prev, w = terms.mass_matrix, terms.bias, self._prev_force, self.force_weight

        def penalised(genes: np.ndarray) -> np.ndarray:
            kp, kv = genes[:, :49].reshape(-1, 7, 7), genes[:, 49:].reshape(-1, 7, 7)
            qdd = obs.qdd_des + la.matmul(kp, e) + la.matmul(kv, ed)                     # (P, 7)
            change = la.matmul(qdd, m.T) + bias - f_prev
            return fitness(genes) + w * np.sqrt(np.einsum("pi,pi->p", change, change))

        return penalised

    def _applied_gains(self, kp: np.ndarray, kv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The gains applied this period: the target ones at once (blend = 1) or a step towards them."""
        if self.blend == 1.0:
            return kp, kv
        b, (kp0, kv0) = self.blend, self._applied
        return kp0 + b * (kp - kp0), kv0 + b * (kv - kv0)

    def disturbance(self, qd: np.ndarray) -> np.ndarray:
        """Estimate of the unexplained acceleration delta from the last period [m/s^2, rad/s^2]."""
        if self._prev_qd is None:
            return np.zeros(7)
        return self._prev_qdd_ref - (qd - self._prev_qd) / self.period

    def step(self, obs: Observation) -> Action:
        """Forces for one control period: CFC, with GA-chosen gains while the estimated error is too large."""
        q, qd, q_d, qd_d, qdd_d, r_d = obs.q, obs.qd, obs.q_des, obs.qd_des, obs.qdd_des, obs.r_des
        delta = self.disturbance(qd)
        tip = tip_jets(q, np.zeros(7), self.model.params, check=False).pos
        estimate = la.norm(np.asarray(r_d) - tip)
        kp, kv = self.kp, self.kv
        active, ga_time, evals, predicted = False, 0.0, 0, float("nan")
        terms, chosen = None, None
        if estimate > self.threshold:
            terms = self.model.terms(q, qd, check=False)
            start = time.perf_counter()
            chosen, predicted = self.choose_gains(obs, terms, delta)
            ga_time = time.perf_counter() - start
            self._best = chosen
            active, evals = True, self.ga.population * (self.ga.generations + 1)
        genes = self._arrived(chosen)
        if genes is not None:
            kp, kv = genes[:49].reshape(7, 7), genes[49:].reshape(7, 7)
        kp, kv = self._applied_gains(kp, kv)
        self._applied = (kp, kv)
        force, qdd_ref = self.law(q, qd, q_d, qd_d, qdd_d, kp, kv, terms)
        self._prev_qd = np.array(qd, dtype=float)
        self._prev_qdd_ref = qdd_ref
        self._prev_force = force
        fixed = kp is self.kp and kv is self.kv
        return Action(force=force, diagnostics={
            "scm_active": active, "ga_evaluations": evals, "predicted": predicted, "ga_time": ga_time,
            "kp_norm": self._kp_norm if fixed else la.norm(kp),
            "kv_norm": self._kv_norm if fixed else la.norm(kv)})


    #: What the linear analysis of :meth:`linear_variants` does not cover.
    linear_note = ("the full gain matrices its GA switches to are not covered: it predicts their error without the "
                   "hardware's delay and lag, and may pick gains that diverge on it")

    def linear_variants(self) -> dict[str, object]:
        """The linear models the analysis checks: the fixed gains, and the largest diagonal gains of the GA's search
        box (the GA switches among full matrices within it; the two bracket what it may choose)."""
        kp_max, kv_max = self.setup.kp_bounds[1], self.setup.kv_bounds[1]

        def largest(joint: int):
            return linear_map(lambda x, y: (x, np.array([-kp_max * y[0] - kv_max * y[1]])), 0, 2)

        return {"fixed gains": self.linear_joint, "largest gains of the search": largest}


class SmoothSwitchingControl(SwitchingControl):
    """SCM whose forces stay bounded: the applied gains move ``blend`` (10 %) of the way to the GA's choice each
    period; the blend and why the fitness's force weight is not used: ``docs/results/scm-smooth.md``."""

    name = "scm-smooth"
    options: ClassVar[dict[str, Option]] = {**SwitchingControl.options,
                                            "blend": dataclasses.replace(SwitchingControl.options["blend"], default=0.1)}
