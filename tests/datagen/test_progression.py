"""LTLf progression is exact: checked against the DFA by exact counting and trace by trace."""

import numpy as np
import pytest

from ltl_datagen.automaton import compile_formula, domain_propositions
from ltl_datagen.corpus import read_corpus
from ltl_datagen.counting import count_table, sample_accepted
from ltl_datagen.domains import SYMBOL
from ltl_datagen.errors import UnsupportedFormulaError
from ltl_datagen.formula import Formula, parse
from ltl_datagen.progression import (
    FALSE,
    TRUE,
    accepts,
    conj,
    disj,
    holds_at_last,
    progress,
    simplify,
    state_formulas,
)
from ltl_datagen.semantics import holds

HORIZON = 6


def _letter(v: int, props) -> frozenset[str]:
    return frozenset(p for i, p in enumerate(props) if (v >> i) & 1)


def _count(f: Formula, props, length: int) -> int:
    """Accepted traces of exactly ``length`` over ``props`` (exact, through f's own DFA)."""
    if f == TRUE:
        return (1 << len(props)) ** length
    if f == FALSE:
        return 0
    dfa = compile_formula(f, props)
    return count_table(dfa, length, len(props))[length][0]


def test_progression_by_hand():
    ab = frozenset({"a", "b"})
    assert progress(parse("a U b"), frozenset({"a"})) == parse("a U b")
    assert progress(parse("a U b"), frozenset({"b"})) == TRUE
    assert progress(parse("a U b"), frozenset()) == FALSE
    assert progress(parse("G(a | X b)"), frozenset()) == simplify(parse("b & G(a | X b)"))
    assert progress(parse("F(a & X b)"), ab) == simplify(parse("b | F(a & X b)"))
    assert progress(parse("X false"), ab) == FALSE  # but at the last position X false holds:
    assert holds_at_last(parse("X false"), ab)
    assert not holds_at_last(simplify(parse("X[!] a").to_core()), ab)
    assert simplify(parse("a & !a")) == FALSE and simplify(parse("true U (b | b)")) == parse("F b")


def test_simplify_keeps_the_language(random_formulas):
    for f in random_formulas(300, (1, 14), 3):
        g = simplify(f)
        props = sorted(f.propositions() | {"a"})
        for length in (1, 2, 5):
            assert _count(g, props, length) == _count(f, props, length), (f, g)


def test_progression_agrees_with_the_semantics_on_random_traces(random_formulas):
    rng = np.random.default_rng(0)
    props = SYMBOL.propositions
    for f in random_formulas(200, (1, 15), 4):
        for _ in range(6):
            length = int(rng.integers(1, 9))
            trace = [_letter(int(v), props) for v in rng.integers(0, 32, length)]
            assert accepts(f, trace) == holds(f, [set(x) for x in trace]), (f, trace)


def test_progressed_formulas_leave_exactly_the_continuations_of_the_dfa_state(random_formulas):
    """The lemma of the module docstring, on random prefixes: counting the continuations of the
    remaining length through the progressed formula's own DFA gives the DFA row of the state the
    prefix reaches."""
    rng = np.random.default_rng(1)
    for f in random_formulas(150, (2, 14), 5):
        props = tuple(sorted(f.propositions()))
        dfa = compile_formula(f, props)
        rows = count_table(dfa, HORIZON, len(props))
        g, q = simplify(f), 0
        for t in range(1, HORIZON):
            v = int(rng.integers(0, 1 << len(props)))
            g, q = progress(g, _letter(v, props)), int(dfa.table[q, v])
            assert _count(g, props, HORIZON - t) == rows[HORIZON - t][q], (f, t, g)


@pytest.mark.parametrize("split", ["train", "test-16-20"])
def test_state_formulas_on_accepted_prefixes_of_corpus_formulas(small_corpus, split):
    corpus = read_corpus(small_corpus)
    horizon = corpus.horizon
    for i in corpus.split_indices(split)[:10].tolist():
        f = corpus.record(i).formula
        props = domain_propositions(f, SYMBOL)
        dfa = compile_formula(f, props)
        rows = count_table(dfa, horizon, len(props))
        reps = state_formulas(f, dfa)
        assert len(reps) == dfa.n_states
        for q, g in enumerate(reps):  # every representative, at every remaining length
            for left in (1, 3, horizon - 1):
                assert _count(g, props, left) == rows[left][q], (f, q, g)
        # accepted traces: progression along them ends in the accepting verdict
        traces = sample_accepted(dfa, horizon, SYMBOL, 5, seed=i, rows=rows)
        for trace in traces:
            letters = [_letter(int(v), SYMBOL.propositions) for v in trace]
            assert accepts(f, letters)
            g, q = simplify(f), 0
            local = dfa.local_valuations(np.asarray(trace), SYMBOL)
            for t, v in enumerate(local[:-1].tolist(), start=1):
                g, q = progress(g, letters[t - 1]), int(dfa.table[q, v])
                assert _count(g, props, horizon - t) == _count(reps[q], props, horizon - t)


def _state_formulas_letter_by_letter(formula: Formula, dfa) -> list[str]:
    """The definition of :func:`state_formulas`, one :func:`progress` per state and letter:
    breadth first, each new state's smallest (size, printed form) progression of the previous
    layer's representatives; dead states false, the accepting sink true."""
    n, width = dfa.table.shape
    sink = dfa.accepting & (dfa.table == np.arange(n)[:, None]).all(axis=1)

    def settle(q, g):
        return FALSE if dfa.dead[q] else TRUE if sink[q] else g

    out = [None] * n
    out[0] = settle(0, simplify(formula))
    layer = [0]
    while layer:
        found = {}
        for q in layer:
            for v in range(width):
                d = int(dfa.table[q, v])
                if out[d] is None:
                    g = settle(d, progress(out[q], _letter(v, dfa.propositions)))
                    if d not in found or (g.size, str(g)) < (found[d].size, str(found[d])):
                        found[d] = g
        for d, g in found.items():
            out[d] = g
        layer = sorted(found)
    return [str(g) for g in out]


# Craft-like formulas: many propositions, the closer-until shape, negated until, nested F/G
_WIDE = ["((c_a U a) U !(F (c_b U b) U d)) & F ((c_e U e) | f) & (c_d U d)",
         "G (!a | F ((c_b U b) & F (c_c U c))) & (!d U (c_e U e))",
         "F ((c_a U a) & X ((c_b U b) U !(c_c U c))) | G !a",
         "!(F a U G b) & (c U (d & F !e)) & X f"]


@pytest.mark.parametrize("split", ["train", "test-16-20"])
def test_state_formulas_all_letters_at_once_equal_letter_by_letter(small_corpus, split):
    corpus = read_corpus(small_corpus)
    formulas = [corpus.record(i).formula for i in corpus.split_indices(split)[:12].tolist()]
    if split == "train":
        formulas += [parse(text) for text in _WIDE]
    for f in formulas:
        props = sorted(f.propositions())
        dfa = compile_formula(f, props)
        assert [str(g) for g in state_formulas(f, dfa)] == _state_formulas_letter_by_letter(
            f, dfa), str(f)


def test_a_chain_with_an_operand_and_its_negation_folds():
    a, b = parse("a"), parse("b")
    na, gab = parse("!a"), parse("G (a U b)")
    assert conj(a, na) == FALSE and disj(na, a) == TRUE
    assert conj(b, na, parse("c & a")) == FALSE  # through a nested chain, either order
    assert disj(parse("!(G (a U b))"), b, gab) == TRUE
    assert conj(a, parse("!b")) == parse("!b & a")  # sorted by printed form; no fold


def test_dead_and_accepting_sink_states_are_false_and_true():
    f = parse("G !a & F b")
    dfa = compile_formula(f, ("a", "b"))
    reps = state_formulas(f, dfa)
    assert [reps[q] for q in np.flatnonzero(dfa.dead)] == [FALSE]
    assert TRUE not in reps  # G !a never becomes true
    g = parse("a U b")
    assert set(state_formulas(g, compile_formula(g, ("a", "b")))) == {g, TRUE, FALSE}


def test_operators_outside_the_core_are_refused_with_the_fix():
    with pytest.raises(UnsupportedFormulaError, match="to_core"):
        progress(parse("a R b"), frozenset())
    with pytest.raises(UnsupportedFormulaError, match="to_core"):
        simplify(parse("a -> X b"))
    with pytest.raises(ValueError, match="non-empty"):
        accepts(parse("a"), [])
