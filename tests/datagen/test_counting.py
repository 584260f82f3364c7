"""Uniform sampling of accepted traces (chi-square on a small case) and exact ratios."""

import itertools
from collections import Counter

import numpy as np
import pytest
from scipy import stats

from ltl_datagen.automaton import compile_formula
from ltl_datagen.counting import acceptance_ratio, accepted_count, count_table, sample_accepted
from ltl_datagen.domains import SYMBOL, Domain
from ltl_datagen.formula import parse
from ltl_datagen.semantics import holds

ABC = Domain("abc", ("a", "b", "c"), ("!", "X", "F", "G"), ("&", "|", "U"))


def test_sampler_is_uniform_over_accepted_traces():
    f = parse("a U (b & X c)")
    dfa = compile_formula(f, ("a", "b", "c"))
    horizon = 3
    accepted = [
        t
        for t in itertools.product(range(8), repeat=horizon)
        if holds(f, [{p for i, p in enumerate("abc") if (v >> i) & 1} for v in t])
    ]
    assert accepted_count(dfa, horizon, 3) == len(accepted)
    n = 40 * len(accepted)
    draws = sample_accepted(dfa, horizon, ABC, n, seed=3)
    seen = Counter(map(tuple, draws.tolist()))
    assert set(seen) <= set(accepted)
    _, p = stats.chisquare(np.array([seen[t] for t in accepted]))
    assert p > 1e-3, p


def test_ignored_propositions_are_fair_coins_and_counts_scale():
    dfa = compile_formula(parse("G a"), ("a",))
    rows = count_table(dfa, 4, SYMBOL.k)
    assert rows[4][0] == 16**4  # a fixed, the other four propositions free
    draws = sample_accepted(dfa, 4, SYMBOL, 4000, seed=1)
    assert (draws & 1).all()
    for bit in range(1, 5):
        assert abs(((draws >> bit) & 1).mean() - 0.5) < 0.05


def test_ratio_is_exact_for_counts_beyond_int64():
    count = accepted_count(compile_formula(parse("F a")), 15, 5)
    assert count == 32**15 - 16**15 and count > 2**63
    assert acceptance_ratio(count, 15, 5) == pytest.approx(1 - 2.0**-15, rel=1e-15)


def test_sampling_an_unsatisfiable_formula_is_a_clear_error():
    with pytest.raises(ValueError, match="accepts no trace"):
        sample_accepted(compile_formula(parse("a & !a")), 5, SYMBOL, 3, seed=0)


def test_sampling_is_a_pure_function_of_the_seed():
    dfa = compile_formula(parse("a U (b & X c)"), ("a", "b", "c"))
    one = sample_accepted(dfa, 6, SYMBOL, 50, seed=4)
    assert np.array_equal(one, sample_accepted(dfa, 6, SYMBOL, 50, seed=4))
    assert not np.array_equal(one, sample_accepted(dfa, 6, SYMBOL, 50, seed=5))
    # the free propositions d, e too (their coins come from the same seed)
    free = one >> 3
    assert np.array_equal(free, sample_accepted(dfa, 6, SYMBOL, 50, seed=4) >> 3)
    assert free.any()


def test_errors_name_the_problem_exactly():
    dfa = compile_formula(parse("a & b"), ("a", "b"))
    with pytest.raises(ValueError, match=r"^alphabet of 1 propositions is smaller than the "
                                         r"DFA's 2$"):
        count_table(dfa, 3, 1)
    with pytest.raises(ValueError, match=r"^the formula accepts no trace of this length$"):
        sample_accepted(compile_formula(parse("a & !a")), 5, SYMBOL, 3, seed=0)


def _reference_letters(dfa, horizon: int, n: int, seed: int) -> np.ndarray:
    """The local valuations sample_accepted draws, written with ``random.Random.randrange``."""
    import random
    from bisect import bisect_right
    from itertools import accumulate

    rows = count_table(dfa, horizon, len(dfa.propositions))
    rnd, table = random.Random(seed), dfa.table.tolist()
    out = np.empty((n, horizon), dtype=np.int64)
    for i in range(n):
        s = 0
        for t in range(horizon):
            c = list(accumulate(rows[horizon - t - 1][d] for d in table[s]))
            out[i, t] = v = bisect_right(c, rnd.randrange(c[-1]))
            s = table[s][v]
    return out


@pytest.mark.parametrize("text", ["a U (b & X c)", "G(a -> X b) & F c", "!c U (a & X X b)"])
def test_sampler_draws_what_randrange_would(text):
    # sample_accepted spells out randrange's rejection sampling for speed; corpora written
    # before that change must come out the same (the draws, and so the diversity partners)
    dfa = compile_formula(parse(text), ("a", "b", "c"))
    for seed in range(5):
        got = sample_accepted(dfa, 15, ABC, 50, seed=seed)
        assert np.array_equal(got, _reference_letters(dfa, 15, 50, seed))
