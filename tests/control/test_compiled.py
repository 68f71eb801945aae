"""The compiled GA and SCM fitness against their numpy references: identical decisions, equal numbers."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import ParameterError, Params, UnknownNameError
from vgt7sim.control import kernels
from vgt7sim.control.base import Observation, Setup
from vgt7sim.control.ga import Codec, GASettings, initial_population, minimize
from vgt7sim.control.scm import ErrorPredictor, SwitchingControl
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.tasks.cases import case_study


def _rastrigin(x: np.ndarray) -> np.ndarray:
    return 10 * x.shape[1] + (x**2 - 10 * np.cos(2 * np.pi * x)).sum(axis=1)


@pytest.mark.parametrize(("settings", "genes"), [
    (GASettings(), 98),                                                    # the paper's GA on the SCM's genes
    (GASettings(population=20, generations=40, mutation_rate=0.02), 5),
    (GASettings(population=20, generations=40, bits=5, encoding="binary", crossover_rate=0.9), 7),  # 35 bits
    (GASettings(population=8, generations=30, bits=11, elitism=False, mutation_rate=0.05), 3),
])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_ga_makes_the_reference_decisions(settings: GASettings, genes: int, seed: int) -> None:
    lo, hi = np.full(genes, -5.12), np.full(genes, 5.12)
    a = minimize(_rastrigin, lo, hi, rng=np.random.default_rng(seed), settings=settings)
    b = minimize(_rastrigin, lo, hi, rng=np.random.default_rng(seed), settings=settings, operators="reference")
    np.testing.assert_array_equal(a.best_bits, b.best_bits)
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.best, b.best)
    assert a.history[-1] < a.history[0]  # and it optimises


def test_compiled_decode_equals_the_codec() -> None:
    rng = np.random.default_rng(3)
    for bits, enc in ((8, "gray"), (8, "binary"), (5, "gray"), (13, "binary"), (20, "gray"), (17, "binary")):
        codec = Codec(rng.uniform(-3, 0, 6), rng.uniform(0, 3, 6), bits, enc)
        chrom = rng.integers(0, 2, (40, 6 * bits), dtype=np.uint8)
        got = kernels.decode(np.packbits(chrom, axis=1), codec.lower, codec.upper, bits, codec.gray)
        np.testing.assert_array_equal(got, codec.decode(chrom))


def test_unknown_operators_are_named() -> None:
    with pytest.raises(UnknownNameError, match="reference"):
        minimize(_rastrigin, np.zeros(2), np.ones(2), rng=np.random.default_rng(0), operators="fast")


def _candidates(rng: np.random.Generator, n: int = 50) -> np.ndarray:
    cs = case_study(2)
    eye = np.eye(7)
    kp = np.empty((n, 7, 7))
    kv = np.empty((n, 7, 7))
    kp[:20], kv[:20] = cs.kp * eye, cs.kv * eye                           # stable: the fixed gains ...
    kp[:20] += rng.uniform(0, 0.05 * cs.kp_bounds[1], (20, 7, 7)) * (1 - eye)  # ... with couplings
    kp[20:], kv[20:] = rng.uniform(*cs.kp_bounds, (n - 20, 7, 7)), rng.uniform(*cs.kv_bounds, (n - 20, 7, 7))
    return np.concatenate((kp.reshape(n, 49), kv.reshape(n, 49)), axis=1)


def _state(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    return (rng.normal(0, 1e-4, 7), rng.normal(0, 1e-3, 7), rng.normal(0, 0.5, 7), rng.normal(0, 0.3, (3, 7)))


@pytest.mark.parametrize("horizon", [1, 8, 64])
def test_compiled_fitness_equals_the_squaring_predictor(horizon: int) -> None:
    """Propagating the error period by period gives the numbers of squaring the one-period map."""
    rng = np.random.default_rng(horizon)
    pred = ErrorPredictor(1e-3, horizon)
    for _ in range(5):
        genes = _candidates(rng)
        e, ed, delta, jac = _state(rng)
        ref = pred.gene_fitness(e, ed, delta, jac)(genes)
        got = kernels.predicted_fitness(genes, *pred.kernel_args(e, ed, delta, jac))
        stable = np.isfinite(ref) & (ref < 1.0)
        assert stable[:20].all() and (horizon < 64 or stable.sum() < 50)
        np.testing.assert_allclose(got[stable], ref[stable], rtol=1e-12)
        # unstable candidates: the same enormous (or infinite) numbers
        big = ~stable
        assert np.all(got[big] > 1.0)
        both = big & np.isfinite(ref) & np.isfinite(got)
        np.testing.assert_allclose(got[both], ref[both], rtol=1e-6)


def _controller(backend: str = "compiled", **options) -> SwitchingControl:
    cs = case_study(2)
    setup = Setup(kp=cs.kp * np.eye(7), kv=cs.kv * np.eye(7), kp_bounds=cs.kp_bounds, kv_bounds=cs.kv_bounds,
                  threshold=1e-9, rng=np.random.default_rng(11), options={"backend": backend, **options})
    return SwitchingControl(DynamicsModel(Params.nominal()), 1e-3, setup)


def _obs(rng: np.random.Generator, params: Params, t: float = 0.0) -> Observation:
    q = params.q_home + rng.uniform(-0.01, 0.01, 7)
    return Observation(t=t, q=q, qd=rng.uniform(-0.05, 0.05, 7), q_des=q + rng.normal(0, 2e-4, 7),
                       qd_des=rng.normal(0, 1e-3, 7), qdd_des=rng.normal(0, 0.1, 7), r_des=np.zeros(3))


@pytest.mark.parametrize("force_weight", [0.0, 1e-5])
def test_scm_activation_equals_the_python_loop_on_the_same_fitness(params: Params, force_weight: float) -> None:
    """The whole compiled GA run decides as the numpy GA loop does on the compiled fitness, bit for bit."""
    rng = np.random.default_rng(5)
    ctl = _controller(force_weight=force_weight)
    obs = _obs(rng, params)
    terms = ctl.model.terms(obs.q, obs.qd)
    e, ed, delta = obs.q_des - obs.q, obs.qd_des - obs.qd, rng.normal(0, 0.5, 7)
    f_prev = rng.normal(0, 50, 7)
    args = ctl.predictor.kernel_args(e, ed, delta, terms.tip_jacobian, force_weight=force_weight,
                                     mass_matrix=terms.mass_matrix, force_offset=terms.bias - f_prev,
                                     qdd_des=obs.qdd_des)
    initial = ctl._fixed[None]
    ref = minimize(lambda g: kernels.predicted_fitness(g, *args), ctl.lower, ctl.upper, rng=np.random.default_rng(9),
                   settings=ctl.ga, initial=initial, operators="reference")
    pop, d = initial_population(ctl._codec, ctl.ga, np.random.default_rng(9), initial)
    best, best_f, history = kernels.scm_activation(np.packbits(pop, axis=1), d.offset, d.keys, d.cross, d.swap, d.flips,
                                               ctl.lower, ctl.upper, 8, True, ctl.ga.crossover_rate, True, *args)
    np.testing.assert_array_equal(np.unpackbits(best, count=784), ref.best_bits)
    np.testing.assert_array_equal(history, ref.history)
    assert best_f == ref.best_fitness


def test_compiled_force_penalty_equals_the_reference_penalty(params: Params) -> None:
    rng = np.random.default_rng(6)
    ctl = _controller(force_weight=1e-5)
    obs = _obs(rng, params)
    terms = ctl.model.terms(obs.q, obs.qd)
    ctl._prev_force = rng.normal(0, 50, 7)
    e, ed, delta = obs.q_des - obs.q, obs.qd_des - obs.qd, rng.normal(0, 0.5, 7)
    genes = _candidates(rng)
    ref = ctl._force_change_penalty(ctl.predictor.gene_fitness(e, ed, delta, terms.tip_jacobian), obs, terms)(genes)
    got = kernels.predicted_fitness(genes, *ctl.predictor.kernel_args(
        e, ed, delta, terms.tip_jacobian, force_weight=1e-5, mass_matrix=terms.mass_matrix,
        force_offset=terms.bias - ctl._prev_force, qdd_des=obs.qdd_des))
    ok = np.isfinite(ref) & (ref < 1e3)
    assert ok[:20].all()
    np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-12)


def test_scm_backends_choose_the_same_gains(params: Params) -> None:
    rng = np.random.default_rng(7)
    obs = [_obs(rng, params, 1e-3 * k) for k in range(3)]
    chosen = {}
    for backend in ("compiled", "reference"):
        ctl = _controller(backend)
        chosen[backend] = [ctl.step(o).diagnostics["kp_norm"] for o in obs]
    np.testing.assert_allclose(chosen["compiled"], chosen["reference"], rtol=1e-12)
    with pytest.raises(ParameterError, match="option backend = 'numba' is not one of compiled, reference"):
        _controller("numba")


def test_ga_latency_applies_the_gains_chosen_latency_periods_earlier(params: Params) -> None:
    rng = np.random.default_rng(8)
    obs = [_obs(rng, params, 1e-3 * k) for k in range(8)]
    fixed_norm = float(np.linalg.norm(case_study(2).kp * np.eye(7)))
    for latency in (0, 3):
        ctl = _controller(latency=latency)
        picks: list[float] = []
        choose = ctl.choose_gains

        def recording(*a, choose=choose, picks=picks):
            genes, f = choose(*a)
            picks.append(float(np.linalg.norm(genes[:49])))
            return genes, f

        ctl.choose_gains = recording  # type: ignore[method-assign]
        applied = [ctl.step(o).diagnostics["kp_norm"] for o in obs]
        expected = [fixed_norm] * latency + picks[: len(obs) - latency]
        np.testing.assert_allclose(applied, expected, rtol=1e-12)
        assert len(set(np.round(picks, 6))) > 1  # the GA's choices change from period to period
    for bad in (-1, 1.5, True):
        with pytest.raises(ParameterError, match="latency"):
            _controller(latency=bad)


@pytest.mark.parametrize("body_set", ["lumped", "full"])
def test_compiled_cfc_equals_the_numpy_law(params: Params, body_set: str) -> None:
    """CFC's one-call kernel gives eq 20 as the numpy route does; the full body set takes the numpy route."""
    from vgt7sim.control.cfc import ComputedForceControl

    rng = np.random.default_rng(12)
    model = DynamicsModel(params, body_set)
    assert (model.kernel_inputs is None) == (body_set == "full")
    cs = case_study(1)
    kp = cs.kp * np.eye(7) + rng.uniform(0, 50, (7, 7))
    ctl = ComputedForceControl(model, 1e-3, Setup(kp=kp, kv=cs.kv))
    for _ in range(20):
        o = _obs(rng, params)
        ref, _, _ = ctl.computed_force(o.q, o.qd, o.q_des, o.qd_des, o.qdd_des, ctl.kp, ctl.kv)
        got = ctl.step(o).force
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_a_latency_run_is_deterministic_and_differs_from_no_latency(tmp_path) -> None:
    """Same seed and latency: the same run, array for array; another latency: another run (the GA did act)."""
    from vgt7sim import RunSpec, run

    def once(latency: int):
        spec = RunSpec(case=2, controller="scm", forces=True, duration=0.15, seed=3,
                       controller_options={"latency": latency})
        return run(spec).series

    a, b, c = once(2), once(2), once(0)
    assert a["scm_active"].sum() > 10
    for key in ("err", "force", "kp_norm", "predicted"):
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["kp_norm"], c["kp_norm"])


def test_the_cli_sets_the_ga_latency_on_the_scm_family_only(tmp_path) -> None:
    import json

    from vgt7sim.cli import main

    out = tmp_path / "res"
    assert main(["run", "--case", "2", "--forces", "--duration", "0.05", "--ga-latency", "3", "--ga-horizon", "8",
                 "--no-figures", "--out", str(out)]) == 0
    options = {s["controller"]: s["controller_options"] for s in json.loads((out / "summary.json").read_text())}
    assert options["scm"] == {"horizon": 8, "latency": 3} and options["scm-smooth"] == {"horizon": 8, "latency": 3}
    assert options["cfc"] == {} and options["dob"] == {}
