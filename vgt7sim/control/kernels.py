"""Compiled (numba) kernels of the GA and the SCM's fitness: the switching controller's hot path.

* :func:`decode`: packed chromosomes (``np.packbits`` of the bit strings: an 8-bit gene is one byte, and the
  operators move 8 bits at a time) -> genes, Gray-coded or plain binary (MSB first);
* :func:`next_generation`: selection weights, stochastic universal sampling, the random mating order, uniform
  crossover and bit-flip mutation, from random numbers drawn beforehand (:class:`vgt7sim.control.ga.Draws`);
* :func:`predicted_fitness`: the SCM's predicted tip-error norm of every candidate, by propagating the error
  period by period (``e-ddot = -Kp e - Kv e-dot + delta``, zero-order hold) instead of squaring the 15x15
  one-period map: the same numbers up to rounding at a fifth of the arithmetic;
* :func:`scm_activation`: one whole GA run on that fitness, without returning to Python between generations (its
  genes decoded straight into the fitness's layout, a gene per row: :func:`decode_columns`, :func:`fitness_columns`).

CFC's law in one call is :func:`vgt7sim.model.kernels.computed_force`, beside the terms it uses: numba's cache
is invalidated by a change of a kernel's own file only, so a kernel never calls one of another file.

The numpy operators of :mod:`vgt7sim.control.ga` and :class:`vgt7sim.control.scm.ErrorPredictor` are the
reference: the tests hold the compiled GA to identical decisions (the same chromosomes, generation by generation)
at a given seed, and the compiled fitness to the squaring predictor within rounding.
Compiled with ``cache=True`` and ``nogil=True`` (the GA may run on its own core beside the loop).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_OPTS = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_OPTS)
def decode(packed, lower, upper, bits, gray):  # pragma: no cover - compiled
    """Packed chromosomes (n, ceil(genes * bits / 8)) uint8 (``np.packbits`` of the 0/1 string, MSB first) ->
    (n, genes) values ``lower + (upper - lower) * (k / (2^bits - 1))``."""
    return np.ascontiguousarray(decode_columns(packed, lower, upper, bits, gray).T)


@njit(**_OPTS)
def decode_columns(packed, lower, upper, bits, gray):  # pragma: no cover - compiled
    """:func:`decode` with a gene per row: (genes, n), the layout the fitness reads (its candidates innermost)."""
    n = packed.shape[0]
    genes = lower.shape[0]
    levels = (1 << bits) - 1
    table = bits <= 16                                # a table of what each bit pattern stands for
    value = np.empty((levels + 1) if table else 0)
    for k in range(value.shape[0]):
        value[k] = _binary(k, bits, gray) / levels
    out = np.empty((genes, n))
    for g in range(genes):
        lo, span, row = lower[g], upper[g] - lower[g], out[g]
        for i in range(n):
            if bits == 8:
                k = np.int64(packed[i, g])
            else:
                k = np.int64(0)
                for b in range(g * bits, (g + 1) * bits):
                    k = (k << 1) | ((packed[i, b >> 3] >> (7 - (b & 7))) & 1)
            frac = value[k] if table else _binary(k, bits, gray) / levels
            row[i] = lo + span * frac
    return out


@njit(**_OPTS)
def _binary(k, bits, gray):  # pragma: no cover - compiled
    """The integer a ``bits``-bit pattern ``k`` stands for: itself, or its Gray decoding (g ^ g >> 1 ^ g >> 2 ...)."""
    if gray:
        shift = 1
        while shift < bits:
            k ^= k >> shift
            shift <<= 1
    return k


@njit(**_OPTS)
def selection_weights(f):  # pragma: no cover - compiled
    """``max(f) - f`` over the finite fitness values, 0 for the others (all 1 if none is finite; the finite
    ones 1 if every finite value is equal)."""
    n = f.shape[0]
    fmax, any_ok = -np.inf, False
    for i in range(n):
        if math.isfinite(f[i]):
            any_ok = True
            fmax = max(fmax, f[i])
    w = np.zeros(n)
    if not any_ok:
        w[:] = 1.0
        return w
    total = 0.0
    for i in range(n):
        if math.isfinite(f[i]):
            w[i] = fmax - f[i]
        total += w[i]
    if total <= 0.0:
        for i in range(n):
            w[i] = 1.0 if math.isfinite(f[i]) else 0.0
    return w


@njit(**_OPTS)
def next_generation(pop, nbits, f, offset, keys, cross, swap, flips, first_flip, base,
                    crossover_rate):  # pragma: no cover - compiled
    """Children of the packed population ``pop`` (P, ceil(nbits / 8)) with fitness ``f`` (P,): SUS with pointer
    ``offset`` in [0, 1), mating order ``argsort(keys)``, pair i crossed when ``cross[i] < crossover_rate``
    (the bits set in the packed mask ``swap[i]`` swap), then the bits at flat positions ``flips[first_flip:] -
    base`` below P * nbits flipped (position i nbits + j: bit j of individual i).

    Returns ``(children, next_flip)``: the index into ``flips`` of the first position for the next generation.
    """
    n, nbytes = pop.shape
    w = selection_weights(f)
    total = 0.0
    for i in range(n):  # sequential sums, as numpy's cumsum (plain loops: they compile in a fraction of the time)
        total += w[i]
    cum, acc = np.empty(n), 0.0
    for i in range(n):
        acc += w[i] / total
        cum[i] = acc
    cum[n - 1] = 1.0
    idx, j = np.empty(n, np.int64), 0
    for i in range(n):  # the first cum above each pointer (pointers increase: one pass)
        pointer = (offset + i) / n
        while j < n and cum[j] <= pointer:
            j += 1
        idx[i] = min(j, n - 1)
    order = _stable_argsort(keys)
    children = np.empty_like(pop)
    for i in range(n):  # (a byte loop: array assignment takes seconds to compile)
        src = pop[idx[order[i]]]
        for t in range(nbytes):
            children[i, t] = src[t]
    for i in range(n // 2):
        if cross[i] < crossover_rate:
            a, b, m = children[2 * i], children[2 * i + 1], swap[i]
            for t in range(nbytes):
                d = (a[t] ^ b[t]) & m[t]
                a[t] ^= d
                b[t] ^= d
    k, size = first_flip, n * nbits
    while k < flips.shape[0] and flips[k] - base < size:
        pos = flips[k] - base
        j = pos % nbits
        children[pos // nbits, j >> 3] ^= np.uint8(1 << (7 - (j & 7)))
        k += 1
    return children, k


@njit(**_OPTS)
def _stable_argsort(keys):  # pragma: no cover - compiled
    """``np.argsort(keys, kind="stable")`` by insertion (a population is small)."""
    n = keys.shape[0]
    order = np.arange(n)
    for i in range(1, n):
        o, k, j = order[i], keys[order[i]], i
        while j > 0 and keys[order[j - 1]] > k:
            order[j] = order[j - 1]
            j -= 1
        order[j] = o
    return order


@njit(**_OPTS)
def predicted_fitness(genes, e, ed, delta, jac, period, steps, weights,
                      force_weight, mass_matrix, force_offset, qdd_des):  # pragma: no cover - compiled
    """SCM fitness of candidates ``genes`` (P, 98) = (Kp row-major, Kv row-major) [m].

    The joint error (e, e-dot) (7,) is propagated with ``a = delta - Kp e - Kv e-dot``, ``e += T e-dot + T^2 a / 2``,
    ``e-dot += T a`` for ``steps[-1]`` periods T; the fitness is ``sqrt(sum_i weights[i] |J e(steps[i])|^2)``
    (``steps`` increasing, in periods) plus, when ``force_weight`` > 0, ``force_weight |M (q-ddot_d + Kp e + Kv
    e-dot) + force_offset|`` [m/N * N] (``force_offset`` = C - the previous period's force). Non-finite -> inf.
    The candidates advance in lockstep (the innermost loops run over them, which the compiler vectorises).
    """
    return fitness_columns(np.ascontiguousarray(genes.T), e, ed, delta, jac, period, steps, weights, force_weight,
                           mass_matrix, force_offset, qdd_des)


@njit(**_OPTS)
def fitness_columns(g, e, ed, delta, jac, period, steps, weights, force_weight, mass_matrix, force_offset,
                    qdd_des):  # pragma: no cover - compiled
    """:func:`predicted_fitness` of the candidates' genes a gene per row, ``g`` (98, P) (:func:`decode_columns`)."""
    n = g.shape[1]
    half_t2 = 0.5 * period * period
    x, xd, acc = np.empty((7, n)), np.empty((7, n)), np.empty((7, n))
    x_next, xd_next = np.empty((7, n)), np.empty((7, n))      # the next period's, then swapped in
    total = np.zeros(n)
    for i in range(7):
        for p in range(n):
            x[i, p] = e[i]
        xd[i, :] = ed[i]
    s = 0
    for k in range(1, steps[-1] + 1):
        x0, x1, x2, x3, x4, x5, x6 = x[0], x[1], x[2], x[3], x[4], x[5], x[6]
        y0, y1, y2, y3, y4, y5, y6 = xd[0], xd[1], xd[2], xd[3], xd[4], xd[5], xd[6]
        for i in range(7):  # a = delta - sum_j (Kp e + Kv e-dot), j in order, the sum in a register (written out)
            r, di, xi, yi, xni, yni = 7 * i, delta[i], x[i], xd[i], x_next[i], xd_next[i]
            p0, p1, p2, p3, p4, p5, p6 = g[r], g[r + 1], g[r + 2], g[r + 3], g[r + 4], g[r + 5], g[r + 6]
            v0, v1, v2, v3, v4, v5, v6 = g[49 + r], g[50 + r], g[51 + r], g[52 + r], g[53 + r], g[54 + r], g[55 + r]
            for p in range(n):
                a = di
                a -= p0[p] * x0[p] + v0[p] * y0[p]
                a -= p1[p] * x1[p] + v1[p] * y1[p]
                a -= p2[p] * x2[p] + v2[p] * y2[p]
                a -= p3[p] * x3[p] + v3[p] * y3[p]
                a -= p4[p] * x4[p] + v4[p] * y4[p]
                a -= p5[p] * x5[p] + v5[p] * y5[p]
                a -= p6[p] * x6[p] + v6[p] * y6[p]
                xni[p] = xi[p] + (period * yi[p] + half_t2 * a)
                yni[p] = yi[p] + period * a
        x, x_next, xd, xd_next = x_next, x, xd_next, xd
        if k == steps[s]:
            for r in range(3):
                tip = np.zeros(n)
                for j in range(7):
                    c, xj = jac[r, j], x[j]
                    for p in range(n):
                        tip[p] += c * xj[p]
                w = weights[s]
                for p in range(n):
                    total[p] += w * tip[p] * tip[p]
            s += 1
    out = np.empty(n)
    for p in range(n):
        out[p] = math.sqrt(total[p])
    if force_weight > 0.0:  # each candidate's sums in the order of its own loop, the candidates innermost
        change, c = np.zeros(n), np.empty(n)
        for i in range(7):
            ai, qi = acc[i], qdd_des[i]
            for p in range(n):
                ai[p] = qi
            for j in range(7):
                gp, gv, ej, edj = g[7 * i + j], g[49 + 7 * i + j], e[j], ed[j]
                for p in range(n):
                    ai[p] += gp[p] * ej + gv[p] * edj
        for i in range(7):
            fi = force_offset[i]
            for p in range(n):
                c[p] = fi
            for j in range(7):
                mij, aj = mass_matrix[i, j], acc[j]
                for p in range(n):
                    c[p] += mij * aj[p]
            for p in range(n):
                change[p] += c[p] * c[p]
        for p in range(n):
            out[p] += force_weight * math.sqrt(change[p])
    for p in range(n):
        if not math.isfinite(out[p]):
            out[p] = np.inf
    return out


@njit(**_OPTS)
def scm_activation(pop, offset, keys, cross, swap, flips, lower, upper, bits, gray, crossover_rate, elitism,
                   e, ed, delta, jac, period, steps, weights, force_weight, mass_matrix, force_offset,
                   qdd_des):  # pragma: no cover - compiled
    """One GA run of the SCM on :func:`predicted_fitness`: the loop of :func:`vgt7sim.control.ga.minimize`
    compiled whole. ``pop`` is the initial population, packed (:func:`decode`); the draws are the arrays of
    :class:`~vgt7sim.control.ga.Draws`.

    Returns ``(best (packed), best_fitness, history (generations + 1,))``.
    """
    generations = offset.shape[0]
    n, nbits = pop.shape[0], lower.shape[0] * bits
    f = fitness_columns(decode_columns(pop, lower, upper, bits, gray), e, ed, delta, jac, period, steps, weights,
                        force_weight, mass_matrix, force_offset, qdd_des)
    i_best = int(np.argmin(f))
    best_bits, best_f = pop[i_best].copy(), f[i_best]
    history = np.empty(generations + 1)
    history[0] = best_f
    k = 0
    for gen in range(generations):
        children, k = next_generation(pop, nbits, f, offset[gen], keys[gen], cross[gen], swap[gen], flips, k,
                                      gen * n * nbits, crossover_rate)
        fc = fitness_columns(decode_columns(children, lower, upper, bits, gray), e, ed, delta, jac, period, steps,
                             weights, force_weight, mass_matrix, force_offset, qdd_des)
        if elitism:
            worst = int(np.argmax(fc))
            if best_f < fc[worst]:
                for t in range(best_bits.shape[0]):  # (byte loops: array assignment is slow to compile)
                    children[worst, t] = best_bits[t]
                fc[worst] = best_f
        pop, f = children, fc
        i_best = int(np.argmin(f))
        if f[i_best] < best_f or not elitism:
            best_bits, best_f = pop[i_best].copy(), f[i_best]
        history[gen + 1] = best_f
    return best_bits, best_f, history


@njit(**_OPTS)
def observer_period(first, A, B, L, K, AD, AB, n, lag, vel, tau, X, applied, y, v, queued, q_r, v_r, a_r, jerk,
                    u, v_now, dist):  # pragma: no cover - compiled
    """dob-hw's estimate, prediction and law for the 7 joints in one call (:meth:`vgt7sim.control.hdob.
    HardwareObserverControl.step`, the same operations in the same order, joint by joint: its group matrices are
    applied column by column). Per joint ``j`` with ``n[j]`` states: ``A``, ``AD`` (7, 4, 4), ``B`` (7, 4), ``L``
    (7, 4, 2), ``K`` (7, 3), ``AB`` (7, D, 4); the state ``X`` (7, 4) updated in place (``first``: started at the
    measured position); ``queued`` (D, 7) the accelerations on their way, oldest first. Writes ``u``, ``v_now``,
    ``dist``."""
    xn = np.empty(4)
    pred = np.empty(4)
    for j in range(7):
        nj = n[j]
        if first:
            for r in range(nj):
                X[j, r] = 0.0
            X[j, 0] = y[j]
        else:
            for r in range(nj):
                s = 0.0
                for c in range(nj):
                    s += A[j, r, c] * X[j, c]
                xn[r] = s + B[j, r] * applied[j]
            i0 = y[j] - xn[0]
            i1 = v[j] - xn[1]
            for r in range(nj):
                s = 0.0
                s += L[j, r, 0] * i0
                if vel[j]:
                    s += L[j, r, 1] * i1
                X[j, r] = xn[r] + s
        for r in range(nj):
            s = 0.0
            for c in range(nj):
                s += AD[j, r, c] * X[j, c]
            pred[r] = s
        for k in range(queued.shape[0]):
            for r in range(nj):
                pred[r] = pred[r] + AB[j, k, r] * queued[k, j]
        d = pred[nj - 1]
        e0 = pred[0] - q_r[j]
        e1 = pred[1] - v_r[j]
        ff = a_r[j] - d
        s = 0.0
        s += K[j, 0] * e0
        s += K[j, 1] * e1
        if lag[j]:
            e2 = pred[2] - ff
            ff = ff + tau[j] * jerk[j]
            s += K[j, 2] * e2
        u[j] = ff - s
        v_now[j] = X[j, 1]
        dist[j] = X[j, nj - 1]
