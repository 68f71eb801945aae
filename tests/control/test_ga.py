"""The genetic algorithm: known optima, SUS, operator rates, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from vgt7sim import ParameterError
from vgt7sim.control.ga import Codec, GASettings, bit_flip, minimize, selection_weights, sus, uniform_crossover


def _sphere(x: np.ndarray) -> np.ndarray:
    return ((x - 1.0) ** 2).sum(axis=1)


def _rastrigin(x: np.ndarray) -> np.ndarray:
    return 10 * x.shape[1] + (x**2 - 10 * np.cos(2 * np.pi * x)).sum(axis=1)


@pytest.mark.parametrize("seed", [4, 5, 6])
@pytest.mark.parametrize(("f", "x_star"), [(_sphere, 1.0), (_rastrigin, 0.0)])
def test_reaches_the_optimum_within_the_encoding_resolution(f, x_star, seed: int) -> None:
    lo, hi = np.full(4, -5.12), np.full(4, 5.12)
    res_step = Codec(lo, hi, 8).resolution[0]
    settings = GASettings(population=60, generations=300, mutation_rate=0.02)
    res = minimize(f, lo, hi, rng=np.random.default_rng(seed), settings=settings)
    assert np.abs(res.best - x_star).max() <= res_step
    # the best representable point (nearest grid value per gene) is what it found
    grid = lo + (hi - lo) * np.round((x_star - lo) / (hi - lo) * 255) / 255
    assert res.best_fitness <= f(np.tile(grid, (1, 4)))[0] + 1e-9
    assert np.all(np.diff(res.history) <= 0)  # elitism: the best never gets worse
    assert res.evaluations == 60 * 301


def test_plain_binary_stalls_on_a_hamming_cliff_that_gray_code_removes() -> None:
    """Why Gray is the default: the sphere optimum sits next to 0.944 = 10010111 / 0.984 = 10011000."""
    lo, hi = np.full(4, -5.12), np.full(4, 5.12)
    found = {}
    for enc in ("binary", "gray"):
        hits = 0
        for seed in range(6):
            s = GASettings(population=60, generations=300, mutation_rate=0.02, encoding=enc)
            res = minimize(_sphere, lo, hi, rng=np.random.default_rng(seed), settings=s)
            hits += np.abs(res.best - 1.0).max() <= Codec(lo, hi, 8).resolution[0]
        found[enc] = hits
    assert found["gray"] == 6 and found["binary"] < found["gray"]


@pytest.mark.parametrize("encoding", ["gray", "binary"])
def test_codec_round_trip_and_bounds(encoding: str) -> None:
    codec = Codec(np.array([0.0, -1.0, 0.0]), np.array([5000.0, 1.0, 0.0]), 8, encoding)
    x = np.array([[0.0, -1.0, 0.0], [5000.0, 1.0, 0.0], [5000 * 17 / 255, -1 + 2 * 100 / 255, 0.0]])
    np.testing.assert_allclose(codec.decode(codec.encode(x)), x, atol=1e-12)
    bits = codec.encode(x)
    assert bits.shape == (3, 24) and set(np.unique(bits)) <= {0, 1}
    if encoding == "binary":
        assert np.all(bits[1, :16] == 1)  # upper bound is all ones
    else:
        assert list(bits[1, :8]) == [1, 0, 0, 0, 0, 0, 0, 0]  # Gray code of 255
    # Gray neighbours differ in exactly one bit
    if encoding == "gray":
        g = Codec(np.zeros(1), np.full(1, 255.0), 8, "gray").encode(np.arange(256.0)[:, None])
        assert np.all(np.abs(np.diff(g.astype(int), axis=0)).sum(axis=1) == 1)


def test_sus_gives_each_individual_floor_or_ceil_of_its_expectation() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        w = rng.random(17) ** 3
        n = 50
        expected = n * w / w.sum()
        counts = np.bincount(sus(w, n, rng), minlength=17)
        assert counts.sum() == n
        assert np.all(counts >= np.floor(expected) - 1e-9) and np.all(counts <= np.ceil(expected) + 1e-9)


def test_selection_weights_favour_low_fitness_and_drop_non_finite() -> None:
    w = selection_weights(np.array([3.0, 1.0, np.inf, 2.0, np.nan]))
    assert w[1] > w[3] > w[0] == 0.0 and w[2] == 0.0 and w[4] == 0.0
    np.testing.assert_array_equal(selection_weights(np.array([np.inf, np.inf])), [1.0, 1.0])


def test_crossover_rate_and_bit_swap_probability_match_the_settings() -> None:
    rng = np.random.default_rng(1)
    pairs, nbits = 20000, 64
    parents = np.zeros((2 * pairs, nbits), np.uint8)
    parents[1::2] = 1  # complementary parents: a crossed pair always changes
    children = uniform_crossover(parents, 0.6, rng)
    crossed = np.any(children[0::2] != 0, axis=1)
    p = crossed.mean()
    assert abs(p - 0.6) < 4 * np.sqrt(0.6 * 0.4 / pairs)
    swapped = children[0::2][crossed].mean()
    assert abs(swapped - 0.5) < 4 * np.sqrt(0.25 / (crossed.sum() * nbits))
    # children keep the parents' bits between them (a swap, never a new value)
    np.testing.assert_array_equal(children[0::2] + children[1::2], 1)


def test_mutation_rate_matches_the_setting() -> None:
    rng = np.random.default_rng(2)
    x = np.zeros((500, 784), np.uint8)
    flipped = [bit_flip(x, 0.001, rng).sum() for _ in range(50)]
    n = x.size * 50
    rate = sum(flipped) / n
    assert abs(rate - 0.001) < 4 * np.sqrt(0.001 * 0.999 / n)
    y = bit_flip(np.ones((4, 8), np.uint8), 1.0, rng)
    assert y.sum() == 0


def test_same_seed_same_result_and_other_seed_differs() -> None:
    """Self-consistency by design (determinism of the random source passed in)."""
    lo, hi = np.zeros(98), np.full(98, 5000.0)
    a = minimize(_sphere, lo, hi, rng=np.random.default_rng(7))
    b = minimize(_sphere, lo, hi, rng=np.random.default_rng(7))
    c = minimize(_sphere, lo, hi, rng=np.random.default_rng(8))
    np.testing.assert_array_equal(a.best_bits, b.best_bits)
    np.testing.assert_array_equal(a.history, b.history)
    assert not np.array_equal(a.best_bits, c.best_bits)


def test_initial_individuals_are_used_and_bad_settings_rejected() -> None:
    lo, hi = np.zeros(3), np.full(3, 255.0)
    target = np.array([[17.0, 200.0, 3.0]])
    res = minimize(lambda x: np.abs(x - target).sum(1), lo, hi, rng=np.random.default_rng(0),
                   settings=GASettings(generations=0), initial=target)
    np.testing.assert_array_equal(res.best, target[0])
    with pytest.raises(ParameterError, match="population"):
        GASettings(population=7)
    with pytest.raises(ParameterError, match="mutation_rate"):
        GASettings(mutation_rate=1.5)
