"""Exact counts of accepted traces and exactly uniform sampling of them.

``N_t(s)`` = number of traces of length ``t`` over the domain's ``2**k`` valuations that lead
from state ``s`` to acceptance. ``N_0(s) = [s accepting]`` and
``N_{t+1}(s) = 2**(k-m) * sum_v N_t(table[s, v])`` where ``v`` ranges over the ``2**m`` local
valuations (the ``k-m`` propositions the formula ignores multiply every step). Counts exceed 2**63
(32**15 > 2**75), so they are Python ints; ratios are computed from the exact integers.

The same tables give uniform sampling: from state ``s`` with ``t`` steps left, take local valuation
``v`` with probability ``N_{t-1}(table[s, v]) / N_t(s)``, then fill the ignored propositions with
fair coin flips.
"""

from __future__ import annotations

import random
from bisect import bisect_right
from fractions import Fraction
from itertools import accumulate

import numpy as np

from .automaton import DFA
from .domains import Domain


def count_table(dfa: DFA, horizon: int, k: int) -> list[list[int]]:
    """``rows[t][s] = N_t(s)`` for ``t = 0..horizon`` (exact Python ints)."""
    m = len(dfa.propositions)
    if k < m:
        raise ValueError(f"alphabet of {k} propositions is smaller than the DFA's {m}")
    factor = 1 << (k - m)
    n = dfa.n_states
    # Multiplicity matrix: how many local valuations lead from s to s'.
    mult = np.zeros((n, n), dtype=np.int64)
    np.add.at(mult, (np.repeat(np.arange(n), dfa.table.shape[1]), dfa.table.reshape(-1)), 1)
    edges = [[(int(d), int(mult[s, d])) for d in np.flatnonzero(mult[s])] for s in range(n)]
    rows = [[int(a) for a in dfa.accepting]]
    for _ in range(horizon):
        prev = rows[-1]
        rows.append([factor * sum(w * prev[d] for d, w in edges[s]) for s in range(n)])
    return rows


def accepted_count(dfa: DFA, horizon: int, k: int) -> int:
    """Number of accepted traces of length exactly ``horizon`` over ``2**k`` valuations."""
    return count_table(dfa, horizon, k)[horizon][0]


def acceptance_ratio(count: int, horizon: int, k: int) -> float:
    """``count / (2**k)**horizon`` as float64: the success rate of a uniformly random agent."""
    return float(Fraction(count, 1 << (k * horizon)))


def sample_accepted(
    dfa: DFA,
    horizon: int,
    domain: Domain,
    n: int,
    seed: int,
    rows: list[list[int]] | None = None,
) -> np.ndarray:
    """``n`` traces drawn uniformly (with replacement) from the accepted length-``horizon`` traces.

    Returns domain valuations, shape ``(n, horizon)``. Raises ``ValueError`` if none is accepted.
    """
    k = domain.k
    rows = count_table(dfa, horizon, k) if rows is None else rows
    if rows[horizon][0] == 0:
        raise ValueError("the formula accepts no trace of this length")
    getrandbits = random.Random(seed).getrandbits
    table = dfa.table.tolist()
    # (left, s) -> (cumulative counts over local valuations, their total, its bit length)
    cumulative: dict[tuple[int, int], tuple[list[int], int, int]] = {}
    local = np.empty((n, horizon), dtype=np.int64)
    for i in range(n):
        s = 0
        for t in range(horizon):
            left = horizon - t - 1
            entry = cumulative.get((left, s))
            if entry is None:
                c = list(accumulate(rows[left][d] for d in table[s]))
                entry = cumulative[(left, s)] = (c, c[-1], c[-1].bit_length())
            c, total, bits = entry
            # random.Random.randrange(total), spelled out (the draws of CPython's _randbelow:
            # rejection sampling on getrandbits(bit length)) to save its two calls per letter
            r = getrandbits(bits)
            while r >= total:
                r = getrandbits(bits)
            v = bisect_right(c, r)  # P(v) = N_left(table[s, v]) / N(s)
            local[i, t] = v
            s = table[s][v]
    bits = dfa.gather_bits(domain.propositions)
    out = np.zeros((n, horizon), dtype=np.int64)
    for j, b in enumerate(bits):
        out |= ((local >> j) & 1) << int(b)
    free = [b for b in range(k) if b not in set(bits.tolist())]
    if free:
        coins = np.random.default_rng(seed).integers(0, 2, (n, horizon, len(free)))
        for j, b in enumerate(free):
            out |= coins[:, :, j] << b
    return out
