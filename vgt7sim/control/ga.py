"""A binary genetic algorithm, generic over the fitness and vectorised over the population.

The paper's settings are the defaults (appendix B): 8 bits per gene decoded linearly into the
bounds, stochastic universal sampling (SUS), uniform crossover with probability 0.6, bit-flip
mutation with probability 0.001 per bit, population 50, 50 generations, the best individual
kept (elitism). The random source is always passed in; a run takes all of its draws from it first
(:class:`Draws`), so that the compiled operators (:mod:`vgt7sim.control.kernels`, the default) and the
numpy reference here consume one stream and make identical decisions.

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

from vgt7sim.control import kernels
from vgt7sim.errors import ParameterError, UnknownNameError

#: The largest GA a run may ask for (the paper's is 50 x 50): 100 x as many evaluations is already seconds a period.
MAX_POPULATION = 1000
MAX_GENERATIONS = 1000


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
        for name in ("population", "generations", "bits"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise ParameterError(f"GA {name} must be an integer, got {v!r}")
        if not (2 <= self.population <= MAX_POPULATION) or self.population % 2:
            raise ParameterError(f"GA population must be an even number in [2, {MAX_POPULATION}], got {self.population!r}")
        if not 0 <= self.generations <= MAX_GENERATIONS:
            raise ParameterError(f"GA generations must be in [0, {MAX_GENERATIONS}], got {self.generations!r}")
        if not 1 <= self.bits <= 30:
            raise ParameterError(f"GA bits per gene must be in [1, 30], got {self.bits!r}")
        for name in ("crossover_rate", "mutation_rate"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (0.0 <= v <= 1.0):
                raise ParameterError(f"GA {name} must be a number in [0, 1], got {v!r}")
        if not isinstance(self.elitism, bool):
            raise ParameterError(f"GA elitism must be True or False, got {self.elitism!r}")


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


@dataclass(frozen=True)
class Draws:
    """Every random number one GA run consumes, drawn up front from the run's generator.

    Drawing them first lets the compiled loop (:mod:`vgt7sim.control.kernels`) and the numpy reference
    consume one stream and make identical decisions. G generations, P individuals, B bits each:

    Attributes:
        initial: the initial population's bits, (P, B) of 0/1.
        offset: SUS pointer offsets in [0, 1), (G,).
        keys: mating-order keys (the order is ``argsort(keys)``, a uniform random permutation), (G, P).
        cross: crossover draws in [0, 1), pair i crossed when below the rate, (G, P / 2).
        swap: packed swap masks, bit j of pair i swaps where bit j of ``swap[g, i]`` (MSB first) is 1,
            (G, P / 2, ceil(B / 8)) uint8.
        flips: sorted flat positions ``g P B + i B + j`` of the mutated bits (a Bernoulli process of the
            mutation rate over every bit of every generation), int64.
    """

    initial: np.ndarray
    offset: np.ndarray
    keys: np.ndarray
    cross: np.ndarray
    swap: np.ndarray
    flips: np.ndarray

    @classmethod
    def sample(cls, rng: np.random.Generator, settings: GASettings, nbits: int) -> Draws:
        """The draws of one run of ``settings`` on chromosomes of ``nbits`` bits."""
        p, g, half, nbytes = settings.population, settings.generations, settings.population // 2, (nbits + 7) // 8
        initial = np.unpackbits(_random_bytes(rng, p * nbytes).reshape(p, nbytes), axis=1, count=nbits)
        u = rng.random(g * (1 + p + half))
        offset, keys, cross = u[:g], u[g:g + g * p].reshape(g, p), u[g + g * p:].reshape(g, half)
        swap = _random_bytes(rng, g * half * nbytes).reshape(g, half, nbytes)
        return cls(initial=initial, offset=offset, keys=keys, cross=cross, swap=swap,
                   flips=_bernoulli_positions(rng, settings.mutation_rate, g * p * nbits))


def _random_bytes(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` fair random bytes (uint8), from 64-bit integers (the fastest public draw of numpy's Generator)."""
    words = rng.integers(0, np.iinfo(np.uint64).max, size=(n + 7) // 8, dtype=np.uint64, endpoint=True)
    return words.view(np.uint8)[:n]


def _bernoulli_positions(rng: np.random.Generator, rate: float, size: int) -> np.ndarray:
    """Sorted positions in [0, size) of a Bernoulli(rate) process: cumulative sums of geometric gaps."""
    if rate <= 0.0 or size == 0:
        return np.zeros(0, np.int64)
    if rate >= 1.0:
        return np.arange(size, dtype=np.int64)
    mean = size * rate
    gaps = rng.geometric(rate, size=int(mean + 10.0 * np.sqrt(mean) + 16))
    while gaps.sum() <= size:  # rare: draw on until the process leaves [0, size)
        gaps = np.concatenate((gaps, rng.geometric(rate, size=gaps.size)))
    pos = np.cumsum(gaps) - 1
    return pos[pos < size]


def sus_drawn(weights: np.ndarray, n: int, offset: float, keys: np.ndarray) -> np.ndarray:
    """Stochastic universal sampling from given draws: ``n`` indices at the pointers ``(offset + i) / n``,
    in the random order ``argsort(keys)`` (so that mating pairs are random).

    Each individual i gets floor(e_i) or ceil(e_i) copies, e_i = n w_i / sum(w).
    """
    w = np.asarray(weights, dtype=float)
    total = float(np.cumsum(w)[-1])  # a sequential sum (numpy's sum is pairwise), as the compiled operators add
    if not (np.isfinite(total) and total > 0) or w.min() < 0:
        raise ParameterError("SUS weights must be finite, non-negative and not all zero")
    cum = np.cumsum(w / total)
    cum[-1] = 1.0
    pointers = (offset + np.arange(n)) / n
    idx = np.minimum(np.searchsorted(cum, pointers, side="right"), len(w) - 1)
    return idx[np.argsort(keys, kind="stable")]


def crossover_drawn(parents: np.ndarray, rate: float, cross: np.ndarray, swap: np.ndarray) -> np.ndarray:
    """Uniform crossover of consecutive pairs (0-1, 2-3, ...) from given draws: pair i is crossed when
    ``cross[i] < rate``, and then bit j swaps where bit j of the packed mask ``swap[i]`` is 1."""
    children = parents.copy()
    n = len(parents) // 2
    a, b = children[0:2 * n:2], children[1:2 * n:2]          # views: updated in place
    mask = np.unpackbits(swap[:n], axis=1, count=parents.shape[1])
    diff = (a ^ b) & mask & (cross[:n] < rate).astype(np.uint8)[:, None]  # bits that swap and differ
    a ^= diff
    b ^= diff
    return children


def flip_drawn(chromosomes: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """A copy of ``chromosomes`` with the bits at the (distinct) flat ``positions`` flipped."""
    out = chromosomes.copy()
    out.reshape(-1)[positions] ^= 1
    return out


def sus(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """:func:`sus_drawn` with its draws taken from ``rng``."""
    return sus_drawn(weights, n, rng.random(), rng.random(n))


def uniform_crossover(parents: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    """:func:`crossover_drawn` with its draws taken from ``rng``: each bit of a crossed pair swaps with
    probability 1/2."""
    n, nbytes = len(parents) // 2, (parents.shape[1] + 7) // 8
    return crossover_drawn(parents, rate, rng.random(n), _random_bytes(rng, n * nbytes).reshape(n, nbytes))


def bit_flip(chromosomes: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Flip each bit independently with probability ``rate`` (positions drawn as a Bernoulli process)."""
    return flip_drawn(chromosomes, _bernoulli_positions(rng, rate, chromosomes.size))


def _reference_generation(pop: np.ndarray, f: np.ndarray, draws: Draws, gen: int, first_flip: int,
                          rate: float) -> tuple[np.ndarray, int]:
    """The numpy reference of :func:`vgt7sim.control.kernels.next_generation`."""
    n = len(pop)
    parents = pop[sus_drawn(selection_weights(f), n, draws.offset[gen], draws.keys[gen])]
    children = crossover_drawn(parents, rate, draws.cross[gen], draws.swap[gen])
    size, base = pop.size, gen * pop.size
    stop = int(np.searchsorted(draws.flips, base + size, side="left"))
    return flip_drawn(children, draws.flips[first_flip:stop] - base), stop


OPERATORS = ("compiled", "reference")


def minimize(fitness: Callable[[np.ndarray], np.ndarray], lower, upper, *, rng: np.random.Generator,
             settings: GASettings | None = None, initial: np.ndarray | None = None,
             operators: str = "compiled") -> GAResult:
    """Minimise ``fitness`` over the box [lower, upper] with the binary GA.

    Args:
        fitness: (population, genes) decoded values -> (population,) fitness (lower is better).
        lower, upper: gene bounds, shape (genes,).
        rng: the random source (all of a run's draws are taken from it first, :class:`Draws`).
        settings: GA settings (paper's defaults if None).
        initial: decoded individuals (k, genes) placed in the initial population (the rest random).
        operators: ``"compiled"`` (numba, :mod:`vgt7sim.control.kernels`) or ``"reference"`` (numpy); both
            make identical decisions for one ``rng`` state (tested).
    """
    if operators not in OPERATORS:
        raise UnknownNameError("GA operators", operators, OPERATORS)
    s = settings or GASettings()
    codec = Codec(np.asarray(lower, float), np.asarray(upper, float), s.bits, s.encoding)
    pop, draws = initial_population(codec, s, rng, initial)
    nbits = pop.shape[1]
    compiled = operators == "compiled"
    if compiled:  # packed bytes (np.packbits): the compiled operators move 8 bits at a time
        pop = np.packbits(pop, axis=1)

        def decode(c: np.ndarray) -> np.ndarray:
            return kernels.decode(c, codec.lower, codec.upper, codec.bits, codec.gray)
    else:
        decode = codec.decode

    def evaluate(c: np.ndarray) -> np.ndarray:
        f = np.asarray(fitness(decode(c)), dtype=float).reshape(s.population)
        return np.where(np.isfinite(f), f, np.inf)

    f = evaluate(pop)
    i_best = int(np.argmin(f))
    best_bits, best_f = pop[i_best].copy(), float(f[i_best])
    history = [best_f]
    k = 0
    for gen in range(s.generations):
        if compiled:
            children, k = kernels.next_generation(pop, nbits, f, draws.offset[gen], draws.keys[gen], draws.cross[gen],
                                              draws.swap[gen], draws.flips, k, gen * s.population * nbits,
                                              s.crossover_rate)
        else:
            children, k = _reference_generation(pop, f, draws, gen, k, s.crossover_rate)
        fc = evaluate(children)
        if s.elitism:  # the best so far replaces the worst child
            worst = int(np.argmax(fc))
            if best_f < fc[worst]:
                children[worst], fc[worst] = best_bits, best_f
        pop, f = children, fc
        i_best = int(np.argmin(f))
        if f[i_best] < best_f or not s.elitism:
            best_bits, best_f = pop[i_best].copy(), float(f[i_best])
        history.append(best_f)
    if compiled:
        best_bits = np.unpackbits(best_bits, count=nbits)
    return GAResult(best=codec.decode(best_bits[None])[0], best_bits=best_bits, best_fitness=best_f,
                    history=np.array(history), evaluations=s.population * (s.generations + 1))


def initial_population(codec: Codec, settings: GASettings, rng: np.random.Generator,
                       initial: np.ndarray | None = None, *,
                       initial_bits: np.ndarray | None = None) -> tuple[np.ndarray, Draws]:
    """The draws of one run and its initial population: random bits, the first rows replaced by the individuals
    ``initial`` (k, genes) (encoded) or ``initial_bits`` (k, genes * bits) of 0/1 (as they are)."""
    draws = Draws.sample(rng, settings, codec.genes * codec.bits)
    pop = draws.initial.copy()
    init = codec.encode(initial) if initial is not None else initial_bits
    if init is not None:
        init = init[: settings.population]
        pop[: len(init)] = init
    return pop, draws
