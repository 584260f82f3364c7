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


def test_two_piece_option_rejects_one_valuation_then_a_constant():
    from ltl_datagen.automaton import compile_formula
    from ltl_datagen.hardness import two_piece_accepted

    # accepted exactly by traces starting with a, then !a forever: no constant, but two pieces
    f = parse("a & X G !a & G(b -> X b) & !b & F b")
    dfa = compile_formula(f, ("a", "b"))
    assert not judge(f, SYMBOL, CFG).reason.startswith("constant")
    assert two_piece_accepted(dfa, 15, SYMBOL)
    v = judge(f, SYMBOL, HardnessConfig(reject_two_piece=True))
    assert v.reason == "two-piece sequence accepted"
    hard = parse("G(a <-> X !a) & G(b <-> X !b) & (a U b)")
    assert not two_piece_accepted(compile_formula(hard, ("a", "b")), 15, SYMBOL)
    assert judge(hard, SYMBOL, HardnessConfig(reject_two_piece=True)).accepted


def test_stats_blind_agent_finds_the_best_two_piece_trace(tmp_path):
    from ltl_datagen.corpus import read_corpus, write_formula_list
    from ltl_datagen.stats import split_stats

    formulas = ["a & X G !a", "a & X G !a & c", "b & X G !b", "!a & X G a & d"]
    write_formula_list(tmp_path / "c.parquet", {"train": formulas}, SYMBOL)
    s = split_stats(read_corpus(tmp_path / "c.parquet"), "train")
    assert s.blind_share == 0.75  # {a,b,c} then {} solves the first three
