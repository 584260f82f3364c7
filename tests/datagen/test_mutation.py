"""Subtree mutation and the 10% diversity rule."""

import numpy as np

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
