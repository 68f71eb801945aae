"""The GA is the paper's (appendix B), checked against the paper's text, not against the code's own defaults."""

from __future__ import annotations

import numpy as np

from vgt7sim.control.ga import GASettings, minimize, sus, uniform_crossover

# Appendix B of the paper, written out here: population 50, 50 generations, 8 bits per gain element,
# uniform crossover with probability 0.6, mutation probability 0.001 per bit, stochastic universal sampling.
PAPER_POPULATION, PAPER_GENERATIONS, PAPER_BITS = 50, 50, 8
PAPER_CROSSOVER, PAPER_MUTATION = 0.6, 0.001


def test_default_settings_are_appendix_b() -> None:
    s = GASettings()
    assert (s.population, s.generations, s.bits) == (PAPER_POPULATION, PAPER_GENERATIONS, PAPER_BITS)
    assert s.crossover_rate == PAPER_CROSSOVER and s.mutation_rate == PAPER_MUTATION
    # 98 gains (Kp and Kv, 7x7 each) of 8 bits: the paper's 784 bits per individual
    res = minimize(lambda x: np.sum(x * x, axis=1), np.zeros(98), np.ones(98), rng=np.random.default_rng(0))
    assert res.best_bits.size == 784
    assert res.evaluations == PAPER_POPULATION * (PAPER_GENERATIONS + 1)


def test_mates_are_paired_at_random_after_selection() -> None:
    """SUS gives each individual floor/ceil of its expected copies; the mating pairs (0-1, 2-3, ...) must not
    follow the order of the population. With 50 equally weighted individuals, 0 mates with 1 in about
    1/49 of the draws (no shuffle: always); a heavily weighted individual mates with a copy of itself about
    as often as its share of the remaining copies says (no shuffle: in every pair)."""
    rng = np.random.default_rng(7)
    draws = 2000
    together = sum(bool(np.any((p[0::2] == 0) & (p[1::2] == 1) | (p[0::2] == 1) & (p[1::2] == 0)))
                   for p in (sus(np.ones(50), 50, rng) for _ in range(draws)))
    expected = draws / 49
    assert abs(together - expected) < 5 * np.sqrt(expected)
    w = np.ones(50)
    w[0] = 10.0 * 49 / 40  # individual 0: 10 of the 50 copies
    self_pairs = []
    for _ in range(draws):
        p = sus(w, 50, rng)
        zero_pairs = (p[0::2] == 0) | (p[1::2] == 0)
        self_pairs.append(np.sum((p[0::2] == 0) & (p[1::2] == 0)) / max(1, np.sum(zero_pairs)))
    # with a random order, the mate of a copy of 0 is another copy with probability 9/49
    expected_share = (9 / 49) / (2 - 9 / 49)  # pairs of two copies among pairs holding at least one
    assert abs(np.mean(self_pairs) - expected_share) < 0.02


def test_uniform_crossover_crosses_at_the_rate_and_swaps_half_the_bits() -> None:
    rng = np.random.default_rng(3)
    parents = np.zeros((2000, 784), np.uint8)
    parents[1::2] = 1  # every pair differs in every bit
    children = uniform_crossover(parents, PAPER_CROSSOVER, rng)
    swapped = children[0::2].mean(axis=1)  # share of bits that came from the other parent
    crossed = swapped > 0
    assert abs(crossed.mean() - PAPER_CROSSOVER) < 0.05
    assert abs(swapped[crossed].mean() - 0.5) < 0.01
