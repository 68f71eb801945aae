"""A binary genetic algorithm, generic over the fitness and vectorised over the population.

The paper's settings are the defaults (appendix B): 8 bits per gene decoded linearly into the
bounds, stochastic universal sampling (SUS), uniform crossover with probability 0.6, bit-flip
mutation with probability 0.001 per bit, population 50, 50 generations, the best individual
kept (elitism). The random source is always passed in.

One choice is ours: the bit strings are Gray-coded by default (``encoding="gray"``), so that
neighbouring values differ in one bit. Plain binary (``encoding="binary"``) has Hamming cliffs
(127 = 01111111 and 128 = 10000000 differ in every bit) on which the GA stalls one grid step
from an optimum; the tests show both.

The GA *minimises* ``fitness``, which takes a (population, genes) array of decoded values and
returns (population,) values; non-finite values count as the worst.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vgt7sim.errors import ParameterError, UnknownNameError


@dataclass(frozen=True)
class GASettings:
    """Settings of :func:`minimize` (defaults: the paper's appendix B).

    Attributes:
        population: individuals per generation.
        generations: generations after the initial one.
        bits: bits per gene.
        crossover_rate: probability that a pair of parents is crossed.
        mutation_rate: probability that a bit flips.
        elitism: keep the best individual found so far.
        encoding: ``"gray"`` (default) or ``"binary"`` bit strings.
    """

    population: int = 50
    generations: int = 50
    bits: int = 8
    crossover_rate: float = 0.6
    mutation_rate: float = 0.001
    elitism: bool = True
    encoding: str = "gray"

    def __post_init__(self) -> None:
        if self.encoding not in ("gray", "binary"):
            raise UnknownNameError("GA encoding", self.encoding, ("gray", "binary"))
        if self.population < 2 or self.population % 2:
            raise ParameterError(f"GA population must be an even number >= 2, got {self.population!r}")
        if self.generations < 0:
            raise ParameterError(f"GA generations must be >= 0, got {self.generations!r}")
        if not 1 <= self.bits <= 30:
            raise ParameterError(f"GA bits per gene must be in [1, 30], got {self.bits!r}")
        for name in ("crossover_rate", "mutation_rate"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise ParameterError(f"GA {name} must be in [0, 1], got {v!r}")


@dataclass(frozen=True)
class GAResult:
    """Outcome of :func:`minimize`.

    Attributes:
        best: decoded genes of the best individual, shape (genes,).
        best_bits: its chromosome, shape (genes * bits,) of 0/1.
        best_fitness: its fitness.
        history: best fitness after each generation (generations + 1,).
        evaluations: number of fitness evaluations (individuals).
    """

    best: np.ndarray
    best_bits: np.ndarray
    best_fitness: float
    history: np.ndarray
    evaluations: int


def _gray_to_binary_table() -> np.ndarray:
    g = np.arange(256)
    b = g.copy()
    for shift in (1, 2, 4):
        b ^= b >> shift
    return b.astype(np.uint8)


_GRAY_TO_BINARY_8 = _gray_to_binary_table()


class Codec:
    """Linear encoding of real genes in [lower, upper] with ``bits`` bits each (MSB first),
    Gray-coded or plain binary."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray, bits: int, encoding: str = "gray") -> None:
        self.gray = encoding == "gray"
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        if self.lower.shape != self.upper.shape or self.lower.ndim != 1:
            raise ParameterError(f"gene bounds must be two (genes,) arrays, got {self.lower.shape} and {self.upper.shape}")
        if np.any(~np.isfinite(self.lower)) or np.any(~np.isfinite(self.upper)) or np.any(self.upper < self.lower):
            raise ParameterError("gene bounds must be finite with lower <= upper")
        self.bits = bits
        self.genes = self.lower.size
        self.levels = (1 << bits) - 1
        self._weights = (1 << np.arange(bits - 1, -1, -1)).astype(float)

    @property
    def resolution(self) -> np.ndarray:
        """Spacing of the representable values of each gene."""
        return (self.upper - self.lower) / self.levels

    def decode(self, chromosomes: np.ndarray) -> np.ndarray:
        """(n, genes * bits) of 0/1 -> (n, genes) real values."""
        if self.bits == 8:  # one byte per gene, MSB first: packbits gives the integers directly
            ints = np.packbits(chromosomes, axis=1)
            if self.gray:
                ints = _GRAY_TO_BINARY_8[ints]
        else:
            ints = (chromosomes.reshape(chromosomes.shape[0], self.genes, self.bits) @ self._weights).astype(np.int64)
            if self.gray:  # binary = g ^ (g >> 1) ^ (g >> 2) ^ ...
                shift = 1
                while shift < self.bits:
                    ints = ints ^ (ints >> shift)
                    shift <<= 1
        return self.lower + (self.upper - self.lower) * (ints / self.levels)

    def encode(self, values: np.ndarray) -> np.ndarray:
        """(n, genes) real values -> nearest chromosomes (n, genes * bits)."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        span = np.where(self.upper > self.lower, self.upper - self.lower, 1.0)
        ints = np.rint(np.clip((values - self.lower) / span, 0.0, 1.0) * self.levels).astype(np.int64)
        if self.gray:
            ints = ints ^ (ints >> 1)
        shifts = np.arange(self.bits - 1, -1, -1)
        return ((ints[..., None] >> shifts) & 1).reshape(values.shape[0], -1).astype(np.uint8)


def selection_weights(fitness: np.ndarray) -> np.ndarray:
    """Non-negative SUS weights for minimisation: ``max(f) - f`` (linear scaling), 0 for non-finite f.

    If every finite fitness is equal (or none is finite) all individuals weigh the same.
    """
    f = np.asarray(fitness, dtype=float)
    ok = np.isfinite(f)
    if not ok.any():
        return np.ones_like(f)
    w = np.where(ok, f[ok].max() - np.where(ok, f, 0.0), 0.0)
    if w.sum() <= 0.0:
        return ok.astype(float)
    return w


def sus(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Stochastic universal sampling: ``n`` indices drawn with n equally spaced pointers.

    Each individual i gets floor(e_i) or ceil(e_i) copies, e_i = n w_i / sum(w).
    The returned order is shuffled (so that mating pairs are random).
    """
    w = np.asarray(weights, dtype=float)
    total = w.sum()
    if not (np.isfinite(total) and total > 0) or w.min() < 0:
        raise ParameterError("SUS weights must be finite, non-negative and not all zero")
    cum = np.cumsum(w / total)
    cum[-1] = 1.0
    pointers = (rng.random() + np.arange(n)) / n
    idx = np.searchsorted(cum, pointers, side="right")
    return rng.permutation(np.minimum(idx, len(w) - 1))


def _random_bits(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Fair random bits (0/1 uint8) of the given 2-D shape, from random bytes."""
    rows, cols = shape
    packed = rng.integers(0, 256, size=(rows, (cols + 7) // 8), dtype=np.uint8)
    return np.unpackbits(packed, axis=1, count=cols)


def uniform_crossover(parents: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Cross consecutive pairs (0-1, 2-3, ...) with probability ``rate``; each bit swaps with probability 1/2."""
    children = parents.copy()
    n = len(parents) // 2
    a, b = children[0:2 * n:2], children[1:2 * n:2]          # views: updated in place
    crossed = (rng.random(n) < rate).astype(np.uint8)
    diff = (a ^ b) & _random_bits(rng, a.shape) & crossed[:, None]  # bits that swap and differ
    a ^= diff
    b ^= diff
    return children


def bit_flip(chromosomes: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Flip each bit independently with probability ``rate``.

    Drawn as a binomial number of flips at uniformly chosen distinct positions, which has the
    same distribution as one Bernoulli draw per bit and costs O(flips) instead of O(bits).
    """
    out = chromosomes.copy()
    total = out.size
    k = int(rng.binomial(total, rate))
    if k:
        flat = out.reshape(-1)
        if 20 * k > total:  # many flips: a uniform k-subset from a permutation
            pos = rng.permutation(total)[:k]
        else:
            while True:  # k distinct positions, uniformly (k << total, so a redraw is rare)
                pos = rng.integers(0, total, size=k)
                if np.unique(pos).size == k:
                    break
        flat[pos] ^= 1
    return out


def minimize(fitness: Callable[[np.ndarray], np.ndarray], lower, upper, *, rng: np.random.Generator,
             settings: GASettings | None = None, initial: np.ndarray | None = None) -> GAResult:
    """Minimise ``fitness`` over the box [lower, upper] with the binary GA.

    Args:
        fitness: (population, genes) decoded values -> (population,) fitness (lower is better).
        lower, upper: gene bounds, shape (genes,).
        rng: the random source.
        settings: GA settings (paper's defaults if None).
        initial: decoded individuals (k, genes) placed in the initial population (the rest random).
    """
    s = settings or GASettings()
    codec = Codec(np.asarray(lower, float), np.asarray(upper, float), s.bits, s.encoding)
    nbits = codec.genes * s.bits
    pop = rng.integers(0, 2, size=(s.population, nbits), dtype=np.uint8)
    if initial is not None:
        init = codec.encode(initial)[: s.population]
        pop[: len(init)] = init
    values = codec.decode(pop)
    f = np.asarray(fitness(values), dtype=float).reshape(s.population)
    f = np.where(np.isfinite(f), f, np.inf)
    evaluations = s.population
    i_best = int(np.argmin(f))
    best_bits, best_f = pop[i_best].copy(), float(f[i_best])
    history = [best_f]
    for _ in range(s.generations):
        parents = pop[sus(selection_weights(f), s.population, rng)]
        children = bit_flip(uniform_crossover(parents, s.crossover_rate, rng), s.mutation_rate, rng)
        values = codec.decode(children)
        fc = np.asarray(fitness(values), dtype=float).reshape(s.population)
        fc = np.where(np.isfinite(fc), fc, np.inf)
        evaluations += s.population
        if s.elitism:  # the best so far replaces the worst child
            worst = int(np.argmax(fc))
            if best_f < fc[worst]:
                children[worst], fc[worst] = best_bits, best_f
        pop, f = children, fc
        i_best = int(np.argmin(f))
        if f[i_best] < best_f or not s.elitism:
            best_bits, best_f = pop[i_best].copy(), float(f[i_best])
        history.append(best_f)
    return GAResult(best=codec.decode(best_bits[None])[0], best_bits=best_bits, best_fitness=best_f,
                    history=np.array(history), evaluations=evaluations)
