"""The hardness filter, and the cheap pre-filter never changing which formulas are accepted."""

import math

import numpy as np
import pytest

from ltl_datagen.bitparallel import constant_traces, evaluate
from ltl_datagen.domains import CRAFT, SYMBOL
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
    assert s.blind.share == 0.75  # {a,b,c} then {} solves the first three
    assert s.skeletons == 3  # "a & X G !a" and "b & X G !b" share theirs


# Ten literals fixed at positions 0 and 1 (no constant sequence: a, then !a): ratio 2**-10, just
# below the default 1e-3. Adding the disjoint 15-literal case gives 2**-10 + 2**-15, just above.
TEN = "a & X !a & b & X !b & c & X !c & d & X !d & e & X !e"
FIFTEEN = "!a & X a & b & X !b & c & X !c & d & X !d & e & X !e & X X (a & b & c & d & e)"


def test_a_ratio_just_below_the_default_threshold_is_accepted_with_its_exact_count():
    assert HardnessConfig().max_accept_ratio == 1e-3
    v = judge(parse(TEN), SYMBOL, CFG)
    assert v.accepted, v.reason
    assert v.count == 2**65 and v.ratio == 2.0**-10  # 32**15 traces, 10 of 75 bits fixed
    assert v.rows is not None and v.rows[15][0] == v.count


def test_a_ratio_just_above_the_default_threshold_is_rejected():
    v = judge(parse(f"({TEN}) | ({FIFTEEN})"), SYMBOL, CFG)
    assert v.reason == "acceptance ratio too high"
    assert v.count == 2**65 + 2**60 and v.ratio == 2.0**-10 + 2.0**-15
    assert 1e-3 < v.ratio < 1.01e-3


def test_a_ratio_equal_to_the_threshold_is_accepted_and_one_ulp_above_is_not():
    ratio = 2.0**-10 + 2.0**-15
    f = parse(f"({TEN}) | ({FIFTEEN})")
    assert judge(f, SYMBOL, HardnessConfig(max_accept_ratio=ratio)).accepted
    below = HardnessConfig(max_accept_ratio=float(np.nextafter(ratio, 0)))
    assert judge(f, SYMBOL, below).reason == "acceptance ratio too high"


def test_the_smallest_automaton_allowed_is_two_states():
    # "a" has 3 states (start, accepting sink, dead sink); a 1-state automaton is "true"/"false"
    assert judge(parse("a & !a"), SYMBOL, HardnessConfig(reject_constant=False)).reason == (
        "trivial automaton")
    v = judge(parse(TEN), SYMBOL, HardnessConfig(min_states=40))
    assert v.reason == "trivial automaton" and v.dfa is not None and v.dfa.n_states < 40
    assert judge(parse(TEN), SYMBOL, HardnessConfig(min_states=v.dfa.n_states)).accepted


def test_no_accepted_trace_is_its_own_reason_with_a_zero_count():
    # satisfiable, but only by traces of 16 positions or more (15 strong nexts)
    no_room = HardnessConfig(reject_constant=False)
    v = judge(parse("a & " + "X[!] " * 15 + "true"), SYMBOL, no_room)
    assert v.reason == "no accepted trace" and v.count == 0 and v.ratio == 0.0
    v = judge(parse("a & " + "X[!] " * 14 + "true"), SYMBOL, no_room)  # exactly 15: a fixed
    assert v.reason == "acceptance ratio too high" and v.ratio == 0.5


def test_constant_acceptance_is_checked_over_the_whole_horizon():
    from ltl_datagen.automaton import compile_formula
    from ltl_datagen.hardness import constant_accepted

    # "a" at every one of the first 15 positions, then false: no constant of length 16 or more
    steps = ["X " * i + "a" for i in range(15)]
    f = parse(" & ".join([*steps, "X " * 15 + "false"]))
    dfa = compile_formula(f, ("a",))
    assert constant_accepted(dfa, 15, SYMBOL)
    assert not constant_accepted(dfa, 16, SYMBOL)
    assert not constant_accepted(compile_formula(parse(TEN), SYMBOL.propositions), 15, SYMBOL)


def test_rejections_are_cached_by_renaming_and_never_change_the_verdict():
    from ltl_datagen import hardness
    from ltl_datagen.hardness import pattern_key

    hardness._REJECTED.clear()  # corpora made earlier in this process may hold the pattern
    assert pattern_key(parse("F b & G !c")) == pattern_key(parse("F a & G !e"))
    assert pattern_key(parse("F b & G !c")) != pattern_key(parse("F b & G !b"))
    first = judge(parse("b & X !b & F c"), SYMBOL, CFG)
    again = judge(parse("d & X !d & F e"), SYMBOL, CFG)
    assert first.reason == again.reason == "acceptance ratio too high"
    assert again.cached and not first.cached and again.dfa is None
    assert not judge(parse(TEN), SYMBOL, CFG).cached  # accepted formulas are never cached


def test_pattern_key_is_the_printed_formula_with_its_propositions_renamed():
    """The key renames printed words, so it must rename exactly the propositions (operators,
    ``X[!]``, ``true`` untouched): then two formulas with one key are renamings of each other,
    which is what lets one rejection answer for both."""
    from ltl_datagen.formula import Formula
    from ltl_datagen.hardness import pattern_key
    from ltl_datagen.trees import sample_trees

    rng = np.random.default_rng(11)
    batch = sample_trees(rng.integers(3, 16, 400), SYMBOL, rng)
    formulas = [batch.to_formula(i, SYMBOL).canonicalize() for i in range(len(batch))]
    formulas += [parse("X[!] c & (true U (d | X[!] X d))"), parse("gold U (X wood & workbench)")]
    for f in formulas:
        order = [n.name for n in f.walk() if n.is_ap]
        first = list(dict.fromkeys(order))  # pre-order = printed order for our printer
        renamed = f.replace_ap({p: Formula("ap", (), f"p{i}") for i, p in enumerate(first)})
        assert pattern_key(f) == pattern_key(f, str(f)) == str(renamed), f


def test_a_memory_cap_is_never_remembered_and_other_reasons_are():
    from ltl_datagen import hardness

    hardness._REJECTED.clear()
    hardness.remember_rejection(SYMBOL, b"raw", CFG, hardness.OVER_CAP)
    hardness.remember_rejection(SYMBOL, b"ok", CFG, "")
    assert hardness.cached_rejection(SYMBOL, b"raw", CFG) is None
    assert hardness.cached_rejection(SYMBOL, b"ok", CFG) is None
    hardness.remember_rejection(SYMBOL, b"raw", CFG, "no accepted trace")
    assert hardness.cached_rejection(SYMBOL, b"raw", CFG) == "no accepted trace"
    assert hardness.cached_rejection(SYMBOL, "raw", CFG) is None  # str and bytes keys differ
    hardness._REJECTED.clear()


# ------------------------------------------------------------------ every field of every verdict
def _two_piece_only(horizon: int) -> str:
    """Accepted only by ``a`` then ``!a`` held, on traces of exactly ``horizon`` positions."""
    return (f"a & X G !a & {'X[!] ' * (horizon - 1)}true & !({'X[!] ' * horizon}true)")


@pytest.mark.parametrize("text, config, reason, count", [
    ("a & !a", CFG, "trivial automaton", -1),
    ("F a", CFG, "constant sequence accepted", -1),
    (_two_piece_only(15), HardnessConfig(reject_two_piece=True), "two-piece sequence accepted", -1),
    ("a & " + "X[!] " * 15 + "true", HardnessConfig(reject_constant=False), "no accepted trace", 0),
    ("!a & X a & X X !a", CFG, "acceptance ratio too high", 32**15 // 8),
])
def test_a_rejection_carries_its_formula_automaton_count_and_reason(text, config, reason, count):
    from ltl_datagen import hardness

    hardness._REJECTED.clear()
    f = parse(text)
    v = judge(f, SYMBOL, config)
    assert v.formula is f and v.reason == reason and not v.accepted and not v.cached
    assert v.dfa is not None and v.rows is None and v.count == count
    if count > 0:
        assert v.ratio == count / 32**15
    elif count == 0:
        assert v.ratio == 0.0
    else:  # not counted: no number that could be mistaken for one
        assert math.isnan(v.ratio)
    renamed = parse(text.replace("a", "c"))
    again = judge(renamed, SYMBOL, config)  # answered from the cache
    assert again.cached and again.formula is renamed and again.reason == reason
    assert again.dfa is None and again.count == -1 and math.isnan(again.ratio)
    hardness._REJECTED.clear()


def test_an_automaton_over_the_memory_cap_is_a_rejection_without_numbers(monkeypatch):
    from ltl_datagen import hardness
    from ltl_datagen.errors import AutomatonTooLarge

    def too_large(*_args):
        raise AutomatonTooLarge("F a & G b", "NBA states", 10, 1)

    monkeypatch.setattr(hardness, "compile_formula", too_large)
    f = parse("F a & G b")
    v = judge(f, SYMBOL, CFG)
    assert v.formula is f and v.reason == hardness.OVER_CAP and v.dfa is None
    assert v.count == -1 and math.isnan(v.ratio) and not v.cached


def test_an_accepted_verdict_keeps_its_count_table_and_the_domains_proposition_order():
    v = judge(parse(TEN), SYMBOL, CFG)
    assert v.accepted and v.rows is not None and v.rows[15][0] == v.count > 0
    # Craft's propositions are not in sorted order; the automaton's bits follow the domain's
    craft = judge(parse("F(gold & tree) & G !bin"), CRAFT, CFG)
    assert craft.dfa is not None and craft.dfa.propositions == ("tree", "bin", "gold")


def test_two_piece_traces_are_exactly_horizon_long():
    from ltl_datagen.automaton import compile_formula
    from ltl_datagen.hardness import two_piece_accepted

    dfa = compile_formula(parse(_two_piece_only(15)), ("a",))
    assert two_piece_accepted(dfa, 15, SYMBOL)
    assert not two_piece_accepted(dfa, 14, SYMBOL) and not two_piece_accepted(dfa, 16, SYMBOL)


def test_pattern_key_numbers_propositions_in_order_of_first_occurrence():
    from ltl_datagen.hardness import pattern_key

    assert pattern_key(parse("F b & G !c")) == "F p0 & G !p1"
    assert pattern_key(parse("c U (b & X c)")) == "p0 U (X p0 & p1)"


def test_the_rejection_cache_starts_over_when_full(monkeypatch):
    from ltl_datagen import hardness

    hardness._REJECTED.clear()
    monkeypatch.setattr(hardness, "_CACHE_LIMIT", 2)
    for key in (b"one", b"two"):
        hardness.remember_rejection(SYMBOL, key, CFG, "trivial automaton")
    assert len(hardness._REJECTED) == 2
    hardness.remember_rejection(SYMBOL, b"three", CFG, "trivial automaton")
    assert list(hardness._REJECTED) == [(SYMBOL.name, b"three", CFG)]
    hardness._REJECTED.clear()


def test_the_filter_settings_are_written_as_they_are():
    assert HardnessConfig().to_dict() == {
        "horizon": 15, "max_accept_ratio": 1e-3, "reject_constant": True,
        "reject_two_piece": False, "min_states": 2,
    }


@pytest.mark.parametrize("domain", [SYMBOL, CRAFT])
def test_skipping_the_automatons_constant_check_after_the_prefilter_changes_no_verdict(domain):
    # the generator tells judge that the bit-parallel filter already passed the raw tree
    # (constant_checked); the verdict must be the one the automaton's own check gives
    from ltl_datagen.bitparallel import batch_constant_accepted
    from ltl_datagen.hardness import _judge

    rng = np.random.default_rng(17)
    batch = sample_trees(rng.integers(4, 13, 3000), domain, rng)
    passed = np.flatnonzero(~batch_constant_accepted(batch, domain, CFG.horizon))
    assert len(passed) > 25
    for i in passed[:150]:
        f = batch.to_formula(int(i), domain).canonicalize()
        full, skipped = _judge(f, domain, CFG), _judge(f, domain, CFG, constant_checked=True)
        assert (skipped.reason, skipped.count) == (full.reason, full.count)


def test_sampled_threshold_bounds_the_false_reject_chance_exactly():
    """At the cap the exact binomial tail of the threshold is within the bound (Chernoff is an
    upper bound), and one fewer would not be; a cap near 1 has no threshold."""
    from fractions import Fraction

    from ltl_datagen.hardness import SAMPLED_FALSE_REJECT, sampled_threshold

    def tail(n: int, p: float, t: int) -> float:
        q = Fraction(p)
        return float(sum(math.comb(n, i) * q**i * (1 - q) ** (n - i) for i in range(t, n + 1)))

    for n, p in ((512, 1e-3), (512, 1e-6), (1024, 0.05)):
        t = sampled_threshold(n, p)
        assert t is not None and t > n * p
        assert tail(n, p, t) <= SAMPLED_FALSE_REJECT
        assert tail(n, p, t - 1) > SAMPLED_FALSE_REJECT / 1e6  # Chernoff is not wildly loose
    assert sampled_threshold(512, 0.999) is None


def test_sampled_prefilter_rejects_only_what_the_exact_count_rejects():
    """Every tree the sampled pre-filter calls too easy has an exact ratio over the cap, and it
    catches most of those whose ratio is far over it (the point: no automaton for them)."""
    from ltl_datagen.bitparallel import batch_constant_accepted
    from ltl_datagen.hardness import TOO_EASY, _judge, sampled_too_easy

    rng = np.random.default_rng(4)
    for domain in (SYMBOL, CRAFT):
        batch = sample_trees(rng.integers(3, 11, 6000), domain, rng)
        keep = np.flatnonzero(~batch_constant_accepted(batch, domain, 15))[:250]
        easy = sampled_too_easy(batch.take(keep), domain, CFG)
        ratios, flagged = [], []
        for i, e in zip(keep.tolist(), easy.tolist()):
            v = _judge(batch.to_formula(i, domain).canonicalize(), domain, CFG)  # exact, uncached
            if e:
                assert v.reason == TOO_EASY and v.ratio > CFG.max_accept_ratio, v
            if v.count > 0:
                ratios.append(v.ratio)
                flagged.append(e)
        ratios, flagged = np.array(ratios), np.array(flagged)
        assert (ratios >= 0.1).sum() >= 10 and easy.sum() >= 10
        assert flagged[ratios >= 0.1].mean() > 0.95 and not flagged[ratios <= 1e-3].any()


def test_a_sampled_rejection_builds_no_automaton_and_is_remembered(monkeypatch):
    from ltl_datagen import hardness

    monkeypatch.setattr(hardness, "_REJECTED", {})
    f = parse("a U (b & X c)")
    v = judge(f, SYMBOL, CFG, sampled_easy=True)
    assert v.reason == "acceptance ratio too high" and v.sampled and v.dfa is None
    assert hardness.judged_by(v) == "sampled_rejections"
    again = judge(f, SYMBOL, CFG)
    assert again.cached and again.reason == v.reason
