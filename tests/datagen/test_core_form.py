"""Formula.to_core: every Spot operator rewritten into ! & | X F G U, with the same language.

Equivalence is checked, not assumed: both sides are compiled through Spot into minimal DFAs, which
are canonical (states numbered breadth-first), so equal languages give equal tables; and the
textbook evaluator (an oracle independent of Spot) on the core form agrees with Spot's DFA of the
original on random traces; and the evaluator on the original agrees with Spot's DFA on every
short trace, for every operator.
"""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from ltl_datagen.automaton import compile_formula
from ltl_datagen.errors import UnsupportedFormulaError
from ltl_datagen.formula import ARITY, CORE_OPERATORS, OPERATORS, Formula, ap, node, parse
from ltl_datagen.semantics import holds

PROPS = ("a", "b", "c")


def _assert_same_language(f: Formula) -> Formula:
    g = f.to_core()
    assert g.operators() <= CORE_OPERATORS, (str(f), str(g))
    assert parse(str(g)) == g  # canonical: Spot's parse of its own text
    props = tuple(sorted(f.propositions()))
    assert compile_formula(g, props) == compile_formula(f, props), (str(f), str(g))
    return g


@pytest.mark.parametrize("text", [
    "G(a -> X b)", "a -> b", "a <-> b", "a xor b", "a R b", "a W b", "a M b", "X[!] a", "X a",
    "G(a <-> (b xor X[!] c))", "(a R b) W (c M !a)", "!(a -> X[!] b) U (b <-> c)",
    "X[!] X[!] a", "F(a M (b W c))",
])
def test_every_operator_is_rewritten_into_core_operators_with_the_same_dfa(text):
    _assert_same_language(parse(text))


@pytest.mark.parametrize("text,core", [
    ("a & X false", "a & X(a & !a)"),      # "last step": the constant no rule removes
    ("a & X[!] true", "a & !X(a & !a)"),   # "not the last step"
    ("true U a", "F a"),
    ("b W false", "G b"),
    ("b M true", "F b"),
    ("false R b", "G b"),
    ("G(a -> X[!] false)", "G !a"),
])
def test_constants_that_spot_keeps_are_folded_or_written_with_a_proposition(text, core):
    g = _assert_same_language(parse(text))
    assert compile_formula(g, ("a", "b")) == compile_formula(parse(core), ("a", "b"))
    assert "true" not in str(g) and "false" not in str(g)


def test_formula_in_core_operators_is_returned_unchanged():
    f = parse("G(a | X b) & (c U !d)")
    assert f.to_core() is f


@pytest.mark.parametrize("text,why", [
    ("true", "names no proposition"),
    ("false", "names no proposition"),
    ("X[!] true", "names no proposition"),
    ("a -> true", "names no proposition"),      # Spot folds it to true on parse
])
def test_formula_without_a_core_form_is_a_clear_error(text, why):
    with pytest.raises(UnsupportedFormulaError, match=why):
        parse(text).to_core()
    # Spot folds such trees on parse; one built by hand reaches our own folding
    with pytest.raises(UnsupportedFormulaError, match="equivalent to true"):
        node("W", ap("a"), Formula("true")).to_core()


def test_doubling_rewrites_are_capped_before_the_tree_is_built():
    text = "a"
    for p in "bcdefghijklmn":  # 13 nested <->: 2^13 copies of the innermost operands
        text = f"({text}) <-> {p}"
    t0 = time.perf_counter()
    with pytest.raises(UnsupportedFormulaError, match="elements"):
        parse(text).to_core()
    assert time.perf_counter() - t0 < 5


def _random_formula(rng: np.random.Generator, size: int) -> Formula:
    """A random tree over every operator of Spot's syntax (constants included) of ~size nodes."""
    if size <= 1:
        if rng.random() < 0.15:
            return Formula(str(rng.choice(["true", "false"])))
        return ap(str(rng.choice(PROPS)))
    op = str(rng.choice([o for o in OPERATORS if ARITY[o] > 0]))
    if ARITY[op] == 1:
        return Formula(op, (_random_formula(rng, size - 1),))
    left = int(rng.integers(1, size - 1)) if size > 2 else 1
    return Formula(op, (_random_formula(rng, left), _random_formula(rng, size - 1 - left)))


def test_random_formulas_over_all_operators_keep_their_language():
    rng = np.random.default_rng(10)
    traces = [[frozenset(p for p in PROPS if rng.random() < 0.5) for _ in range(n)]
              for n in rng.integers(1, 6, 40)]
    rewritten = refused = 0
    for _ in range(300):
        f = parse(str(_random_formula(rng, int(rng.integers(2, 10)))))  # Spot folds what it can
        props = tuple(sorted(f.propositions()))
        try:
            g = _assert_same_language(f)
        except UnsupportedFormulaError:
            # refused only when it is a constant language: one-state DFA (or no proposition)
            assert not props or compile_formula(f, props).n_states == 1, str(f)
            refused += 1
            continue
        # the textbook evaluator on the core form (no Spot) against Spot's DFA of the original
        dfa = compile_formula(f, props)
        assert [holds(g, w) for w in traces] == [dfa.accepts(w) for w in traces], (str(f), str(g))
        rewritten += not f.operators() <= CORE_OPERATORS
    assert rewritten > 150 and refused < 100


@pytest.mark.parametrize("text", [
    "a U b", "a M b", "a R b", "a W b", "X a", "X[!] a", "a -> b", "a <-> b", "a xor b",
    "F a", "G a", "(a M b) W !a", "!(b M a) U X[!] b",
])
def test_textbook_evaluator_agrees_with_spot_on_every_short_trace(text):
    """Every trace over {a, b} of 1 to 5 steps: the evaluator on the formula as typed (not its
    core form) against Spot's DFA."""
    f = parse(text)
    dfa = compile_formula(f, ("a", "b"))
    letters = [frozenset(), frozenset("a"), frozenset("b"), frozenset("ab")]
    for length in range(1, 6):
        for trace in itertools.product(range(4), repeat=length):
            sets = [letters[v] for v in trace]
            assert holds(f, sets) == dfa.accepts(sets), (text, trace)
