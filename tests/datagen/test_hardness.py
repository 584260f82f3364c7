"""The hardness filter, and the cheap pre-filter never changing which formulas are accepted."""

import numpy as np

from ltl_datagen.bitparallel import constant_traces, evaluate
from ltl_datagen.domains import SYMBOL
from ltl_datagen.formula import parse
from ltl_datagen.hardness import HardnessConfig, judge
from ltl_datagen.trees import sample_trees

CFG = HardnessConfig()


def test_each_rejection_reason():
    assert judge(parse("a & !a"), SYMBOL, CFG).reason == "trivial automaton"
    assert judge(parse("F a"), SYMBOL, CFG).reason == "constant sequence accepted"
    assert judge(parse("!a & X a & X X !a"), SYMBOL, CFG).reason == "acceptance ratio too high"
    assert judge(parse("G(a -> X !a) & G(!a -> X a) & X false"), SYMBOL, CFG).reason in (
        "no accepted trace",
        "trivial automaton",
    )


def test_a_hard_formula_is_accepted_with_its_exact_ratio():
    v = judge(parse("G(a <-> X !a) & G(b <-> X !b) & (a U b)"), SYMBOL, CFG)
    assert v.accepted, v.reason
    assert v.ratio <= 1e-3 and v.count == int(v.ratio * 32**15 + 0.5)


def test_ratio_threshold_is_an_option():
    f = parse("(a & X(b & X c)) & G(a -> X !a)")
    loose = judge(f, SYMBOL, HardnessConfig(max_accept_ratio=0.9))
    strict = judge(f, SYMBOL, HardnessConfig(max_accept_ratio=1e-6))
    assert loose.accepted and not strict.accepted
    assert strict.reason == "acceptance ratio too high"


def test_constant_prefilter_rejects_only_formulas_the_exact_filter_rejects():
    rng = np.random.default_rng(9)
    batch = sample_trees(rng.integers(3, 11, 1500), SYMBOL, rng)
    const = evaluate(batch, constant_traces(SYMBOL, 15), 15, SYMBOL).any(axis=1)
    assert 0.9 < const.mean() < 1.0
    for i in np.flatnonzero(const)[:300]:
        v = judge(batch.to_formula(int(i), SYMBOL).canonicalize(), SYMBOL, CFG)
        assert not v.accepted and v.reason in ("constant sequence accepted", "trivial automaton")
    for i in np.flatnonzero(~const)[:100]:
        v = judge(batch.to_formula(int(i), SYMBOL).canonicalize(), SYMBOL, CFG)
        assert v.reason != "constant sequence accepted"
