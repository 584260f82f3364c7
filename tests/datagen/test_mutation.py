"""Subtree mutation and the 10% diversity rule."""

import numpy as np
import pytest

from ltl_datagen.domains import SYMBOL
from ltl_datagen.formula import ap, node, parse
from ltl_datagen.hardness import HardnessConfig, judge
from ltl_datagen.mutation import (
    DiversityConfig,
    find_partner,
    overlap,
    random_mutants,
    replace_subtree,
)

HARD = "G(a <-> X !a) & G(b <-> X !b) & (a U b)"


def test_replace_subtree_by_preorder_index():
    f = parse("a U (b & c)")
    assert replace_subtree(f, 0, ap("d")) == ap("d")
    assert replace_subtree(f, 1, ap("d")) == node("U", ap("d"), node("&", ap("b"), ap("c")))
    assert replace_subtree(f, 4, node("F", ap("e"))).canonicalize() == parse("a U (b & F e)")


def test_mutants_stay_in_the_size_range_and_change_one_subtree():
    f = parse(HARD).canonicalize()
    rng = np.random.default_rng(0)
    for lo, hi in ((1, 25), (18, 22)):
        for m in random_mutants(f, 200, (lo, hi), SYMBOL, rng):
            assert lo <= m.size <= hi


def test_an_equivalent_mutant_overlaps_fully_and_is_not_diverse():
    cfg = HardnessConfig()
    a = judge(parse(HARD).canonicalize(), SYMBOL, cfg)
    same = judge(parse("(a U b) & G(b <-> X !b) & G(a <-> X !a)").canonicalize(), SYMBOL, cfg)
    assert overlap(a, same, SYMBOL, 100, seed=1) == 1.0


def test_partner_is_hard_diverse_and_distinct():
    cfg = HardnessConfig()
    a = judge(parse(HARD).canonicalize(), SYMBOL, cfg)
    stats: dict[str, int] = {}
    b = find_partner(
        a, (1, 25), SYMBOL, cfg, DiversityConfig(tries=200), np.random.default_rng(3), set(), stats
    )
    assert b is not None and b.accepted
    assert str(b.formula) != str(a.formula)
    assert overlap(a, b, SYMBOL, 400, seed=99) <= 0.2  # 0.1 on its 100 samples; fresh ones agree
    assert stats["mutants"] == 200


# B accepts exactly the traces of A that start with c: the diversity rule's boundary is tested on
# hand-picked samples of A's accepted traces, 10 or 11 of 100 of them starting with c.
HALF = "G(a <-> X !a) & G(b <-> X !b) & (a U b) & c"
DIVERSE = "G(a <-> X !a) & G(b <-> X !e) & (a U b)"  # shares no sampled trace with A


def _partner_with_overlap(monkeypatch, shared: int, diversity: DiversityConfig):
    """find_partner offered only B = HALF, on 100 of A's traces of which ``shared`` start with c."""
    from ltl_datagen import mutation

    cfg = HardnessConfig()
    a = judge(parse(HARD).canonicalize(), SYMBOL, cfg)
    pool = mutation.sample_accepted(a.dfa, cfg.horizon, SYMBOL, 2000, 0, rows=a.rows)
    with_c = pool[(pool[:, 0] >> 2) & 1 == 1]
    without_c = pool[(pool[:, 0] >> 2) & 1 == 0]
    traces = np.concatenate([with_c[:shared], without_c[: 100 - shared]])
    asked: list[int] = []

    def fixed_sample(dfa, horizon, domain, n, seed, rows=None):
        asked.append(n)
        return traces

    monkeypatch.setattr(mutation, "sample_accepted", fixed_sample)
    monkeypatch.setattr(mutation, "random_mutants", lambda *args: [parse(HALF)])
    stats: dict[str, int] = {}
    b = find_partner(a, (1, 25), SYMBOL, cfg, diversity, np.random.default_rng(0), set(), stats)
    assert asked == [diversity.samples]
    return b, stats


def test_a_mutant_sharing_exactly_ten_percent_of_the_traces_is_kept(monkeypatch):
    assert DiversityConfig().max_overlap == 0.1 and DiversityConfig().samples == 100
    b, stats = _partner_with_overlap(monkeypatch, 10, DiversityConfig())
    assert b is not None and str(b.formula) == str(parse(HALF).canonicalize())
    assert "not_diverse" not in stats and stats["spot_calls"] == 1


def test_a_mutant_sharing_one_trace_more_than_ten_percent_is_refused(monkeypatch):
    b, stats = _partner_with_overlap(monkeypatch, 11, DiversityConfig())
    assert b is None and stats["not_diverse"] == 1 and stats["mutants"] == 1


def test_the_overlap_threshold_is_the_configured_one(monkeypatch):
    b, _ = _partner_with_overlap(monkeypatch, 30, DiversityConfig(max_overlap=0.3))
    assert b is not None
    b, _ = _partner_with_overlap(monkeypatch, 31, DiversityConfig(max_overlap=0.3))
    assert b is None


def test_find_partner_rejects_an_equivalent_mutant(monkeypatch):
    from ltl_datagen import mutation

    cfg = HardnessConfig()
    a = judge(parse(HARD).canonicalize(), SYMBOL, cfg)
    same = parse("(a U b) & G(b <-> X !b) & G(a <-> X !a) & G(a | !a)")  # A, written otherwise
    monkeypatch.setattr(mutation, "random_mutants", lambda *args: [same])
    stats: dict[str, int] = {}
    b = find_partner(a, (1, 25), SYMBOL, cfg, DiversityConfig(), np.random.default_rng(0), set(),
                     stats)
    assert b is None and stats["not_diverse"] == 1


def test_mutants_that_are_a_itself_seen_too_big_or_not_hard_are_skipped(monkeypatch):
    from ltl_datagen import mutation

    cfg = HardnessConfig()
    a = judge(parse(HARD).canonicalize(), SYMBOL, cfg)
    seen = {str(parse("G(a <-> X !a) & G(b <-> X !b) & (a U b) & F c").canonicalize())}
    raw = [parse(HARD), parse("G(a <-> X !a) & G(b <-> X !b) & (a U b) & F c"),
           parse("G(a <-> X !a) & G(b <-> X !b) & (a U b) & G(c | d | e)"), parse("F a"),
           parse(DIVERSE)]
    monkeypatch.setattr(mutation, "random_mutants", lambda *args: raw)
    stats: dict[str, int] = {}
    b = find_partner(a, (1, 20), SYMBOL, cfg, DiversityConfig(), np.random.default_rng(0), seen,
                     stats)
    assert b is not None and str(b.formula) == str(parse(DIVERSE).canonicalize())
    # A itself, the seen one and the one of 24 elements cost no automaton; "F a" is not hard
    assert stats == {"mutants": 5, "spot_calls": 2}


def test_overlap_counts_the_share_of_a_s_traces_that_b_accepts():
    cfg = HardnessConfig()
    a = judge(parse(HARD).canonicalize(), SYMBOL, cfg)
    b = judge(parse(HALF).canonicalize(), SYMBOL, cfg)
    traces = __import__("ltl_datagen.counting", fromlist=["x"]).sample_accepted(
        a.dfa, 15, SYMBOL, 400, 5, rows=a.rows)
    assert overlap(a, b, SYMBOL, 400, seed=5) == ((traces[:, 0] >> 2) & 1).mean()
    assert 0.4 < overlap(a, b, SYMBOL, 400, seed=5) < 0.6


TEN = "a & X !a & b & X !b & c & X !c & d & X !d & e & X !e"  # ratio 2**-10
ALL_OPS = TEN + " & G(a | !a) & F(b U (b | !b))"  # the same traces, every Symbol operator
OTHER_TEN = "!a & X a & b & X !b & c & X !c & d & X !d & e & X !e"  # disjoint from TEN


def _partner(monkeypatch, a_text: str, raw: list[str], size_range=(1, 60), stats=None, rng=None):
    from ltl_datagen import mutation

    cfg = HardnessConfig()
    a = judge(parse(a_text).canonicalize(), SYMBOL, cfg)
    monkeypatch.setattr(mutation, "random_mutants", lambda *args: [parse(t) for t in raw])
    stats = {} if stats is None else stats
    rng = np.random.default_rng(0) if rng is None else rng
    return find_partner(a, size_range, SYMBOL, cfg, DiversityConfig(), rng, set(), stats), stats


def test_constant_mutants_are_dropped_in_batch_before_any_automaton(monkeypatch):
    b, stats = _partner(monkeypatch, ALL_OPS, ["F a", "G b", OTHER_TEN])
    assert b is not None and str(b.formula) == str(parse(OTHER_TEN).canonicalize())
    assert stats == {"mutants": 3, "spot_calls": 1}


def test_mutants_that_are_not_diverse_are_dropped_in_batch_before_any_automaton(monkeypatch):
    """TEN accepts every trace of A = ALL_OPS (the same language), "TEN & F c" too: both fail the
    diversity test on the raw trees and cost no Spot call; the first diverse hard mutant wins,
    as it did when every mutant was compiled first."""
    b, stats = _partner(monkeypatch, ALL_OPS, [TEN, TEN + " & F c", OTHER_TEN])
    assert b is not None and str(b.formula) == str(parse(OTHER_TEN).canonicalize())
    assert stats == {"mutants": 3, "not_diverse": 2, "spot_calls": 1}
    assert judge(parse(TEN).canonicalize(), SYMBOL, HardnessConfig()).accepted  # hard, so it
    # would have been compiled and then found not diverse


def test_a_mutant_that_is_not_diverse_does_not_end_the_search(monkeypatch):
    b, stats = _partner(monkeypatch, HARD, [HALF, DIVERSE])
    assert b is not None and str(b.formula) == str(parse(DIVERSE).canonicalize())
    assert stats["not_diverse"] == 1


def test_mutants_of_exactly_the_smallest_and_largest_size_are_allowed(monkeypatch):
    size = parse(OTHER_TEN).canonicalize().size
    for lo, hi in ((size, size + 5), (size - 5, size)):
        b, _ = _partner(monkeypatch, ALL_OPS, [OTHER_TEN], size_range=(lo, hi))
        assert b is not None, (lo, hi)


def test_counters_add_up_over_calls_and_name_cached_rejections(monkeypatch):
    stats: dict[str, int] = {}
    judge(parse("b & X !b & F c"), SYMBOL, HardnessConfig())  # rejected: remembered by pattern
    _partner(monkeypatch, HARD, [HALF, "d & X !d & F e"], stats=stats)
    _partner(monkeypatch, HARD, [HALF], stats=stats)
    assert stats == {"mutants": 3, "spot_calls": 2, "cached_rejections": 1, "not_diverse": 2}


def _spy_samples(monkeypatch) -> list[int]:
    from ltl_datagen import mutation

    seeds: list[int] = []
    real = mutation.sample_accepted

    def spy(dfa, horizon, domain, n, seed, rows=None):
        seeds.append(seed)
        return real(dfa, horizon, domain, n, seed, rows=rows)

    monkeypatch.setattr(mutation, "sample_accepted", spy)
    return seeds


def test_the_traces_of_a_are_drawn_with_a_seed_from_the_task_rng(monkeypatch):
    seeds = _spy_samples(monkeypatch)
    _partner(monkeypatch, HARD, [DIVERSE], rng=np.random.default_rng(7))
    assert seeds == [int(np.random.default_rng(7).integers(2**63))]


def test_leaves_are_replaced_by_leaves_and_big_formulas_mutate_whole():
    f = parse("a U b")
    rng = np.random.default_rng(1)
    ms = random_mutants(f, 300, (3, 3), SYMBOL, rng)
    assert all(m.size == 3 for m in ms)
    one_leaf = [m for m in ms if m.op == "U" and (m.children[0] == ap("a")
                                                   or m.children[1] == ap("b"))]
    assert len(one_leaf) > 150  # 2 of 3 picks are a leaf, replaced by a random leaf
    # a formula larger than the range is replaced whole by a tree of the range
    small = random_mutants(parse(HARD).canonicalize(), 100, (1, 5), SYMBOL, rng)
    assert all(1 <= m.size <= 5 for m in small)
    assert {m.size for m in small} == {1, 2, 3, 4, 5}


def test_replace_subtree_refuses_an_index_outside_the_formula():
    with pytest.raises(IndexError, match=r"^node 3 is outside a formula of size 3$"):
        replace_subtree(parse("a U b"), 3, ap("c"))
    assert DiversityConfig().to_dict() == {"samples": 100, "max_overlap": 0.1, "tries": 30}


HALF_D = "G(a <-> X !a) & G(b <-> X !b) & (a U b) & d"  # also about half of A's traces


def test_a_s_traces_are_drawn_once_per_call_and_judge_every_mutant(monkeypatch):
    """Three mutants reach the diversity test: one draw of A's traces (from the call's seed)
    serves all three, and each verdict is the one its own draw with that seed gives."""
    seeds = _spy_samples(monkeypatch)
    b, stats = _partner(monkeypatch, HARD, [HALF, HALF_D, DIVERSE], rng=np.random.default_rng(4))
    assert seeds == [int(np.random.default_rng(4).integers(2**63))]
    assert b is not None and str(b.formula) == str(parse(DIVERSE).canonicalize())
    assert stats["not_diverse"] == 2 and stats["spot_calls"] == 3
    cfg = HardnessConfig()
    a = judge(parse(HARD).canonicalize(), SYMBOL, cfg)
    for text, diverse in ((HALF, False), (HALF_D, False), (DIVERSE, True)):
        vb = judge(parse(text).canonicalize(), SYMBOL, cfg)
        assert (overlap(a, vb, SYMBOL, 100, seeds[0]) <= 0.1) is diverse, text


def test_no_trace_of_a_is_drawn_when_no_mutant_reaches_the_diversity_test(monkeypatch):
    seeds = _spy_samples(monkeypatch)
    b, stats = _partner(monkeypatch, ALL_OPS, ["F a", "G b", "F c"])
    assert b is None and seeds == [] and stats == {"mutants": 3}


def test_each_call_draws_its_own_traces(monkeypatch):
    """The draw is per call, not per A: the next call's seed comes from the task rng again."""
    seeds = _spy_samples(monkeypatch)
    rng = np.random.default_rng(9)
    _partner(monkeypatch, HARD, [HALF], rng=rng)
    _partner(monkeypatch, HARD, [HALF], rng=rng)
    again = np.random.default_rng(9)
    assert seeds == [int(again.integers(2**63)), int(again.integers(2**63))]


@pytest.mark.parametrize("size_range", [(1, 10), (11, 15), (16, 20)])
def test_mutants_grafted_in_tree_arrays_are_the_formula_mutants(random_formulas, size_range):
    # random_mutants splices tree arrays (trees.graft) for formulas over the domain's operators;
    # it must make the very mutants (and draws) of replacing the subtree in the formula
    from ltl_datagen.bitparallel import evaluate, traces_to_masks
    from ltl_datagen.mutation import MutantBatch
    from ltl_datagen.trees import formulas_to_batch, sample_trees

    lo, hi = size_range
    for seed, f in enumerate(random_formulas(60, (1, hi + 3), seed=11)):
        rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
        grafted = random_mutants(f, 30, size_range, SYMBOL, rng_a)
        assert isinstance(grafted, MutantBatch)
        # the formula path, written out: the same draws, replace_subtree on the formula
        nodes, picks, sizes = list(f.walk()), [], []
        for _ in range(30):
            i = int(rng_b.integers(len(nodes)))
            rest = len(nodes) - nodes[i].size
            s_lo, s_hi = max(1, lo - rest), hi - rest
            if s_hi < s_lo:
                i, s_lo, s_hi = 0, lo, hi
            picks.append(i)
            sizes.append(int(rng_b.integers(s_lo, s_hi + 1)))
        subs = sample_trees(np.array(sizes), SYMBOL, rng_b)
        expected = [replace_subtree(f, i, subs.to_formula(j, SYMBOL)) for j, i in enumerate(picks)]
        assert list(grafted) == expected
        assert rng_a.random() == rng_b.random()
        # and the arrays evaluate as the packed formulas do (what the filters read)
        masks = traces_to_masks(np.random.default_rng(seed).integers(0, 32, (20, 15)), SYMBOL.k)
        packed = formulas_to_batch(expected, SYMBOL)
        assert np.array_equal(evaluate(grafted.batch, masks, 15, SYMBOL),
                              evaluate(packed, masks, 15, SYMBOL))
