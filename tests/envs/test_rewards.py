"""The reward rule and closer-until, checked against hand-computed values (one case per branch)."""

from __future__ import annotations

import numpy as np
import pytest

from ltl_datagen.domains import CRAFT
from ltl_datagen.formula import Formula, ap, parse
from ltl_envs.craft.closer import closer_name, closer_until
from ltl_envs.errors import FormulaTransformError
from ltl_envs.rewards import PROGRESS, decay_table, step_outcome


def test_decay_table_holds_every_power_up_to_the_horizon_plus_one():
    table = decay_table(0.5, 3)
    assert table.tolist() == [1.0, 0.5, 0.25, 0.125, 0.0625]
    assert table.dtype == np.float64 and PROGRESS == 0.1


def test_each_reward_branch_with_hand_computed_values():
    # env:          0      1      2      3      4      5      6      7
    # case:      dead   last+  last-  accept change  stay0  stay2  stay9 (clipped to the table)
    prev = np.array([0, 0, 0, 0, 0, 1, 1, 1])
    new = np.array([1, 2, 1, 2, 1, 1, 1, 1])
    accepting = np.array([False, True, False, True, False, False, False, False])
    dead = np.array([True, False, False, False, False, False, False, False])
    t = np.array([3, 5, 5, 2, 2, 2, 2, 2])
    stay = np.array([0, 0, 0, 0, 4, 0, 2, 9])
    out = step_outcome(prev, new, accepting, dead, t, stay, 5, decay_table(0.5, 5))
    want = [-1.0, 1.0, -1.0, 1.0, 0.1, 0.1, 0.1 * 0.25, 0.1 * 0.5**6]
    np.testing.assert_allclose(out.reward, want, rtol=1e-6)
    assert out.reward.dtype == np.float32
    assert out.terminated.tolist() == [True, True, True, False, False, False, False, False]
    assert out.violation.tolist() == [True] + [False] * 7
    assert out.success.tolist() == [False, True, False, False, False, False, False, False]
    # the counter restarts at 1 on entering a state and grows while staying
    assert out.stay.tolist() == [0 + 1, 1, 0 + 1, 1, 1, 1, 3, 10]


def test_dead_wins_over_the_last_step_and_acceptance_is_not_success_before_the_horizon():
    one = np.array([1])
    out = step_outcome(np.array([0]), one, np.array([True]), np.array([True]), np.array([5]),
                       np.array([0]), 5, decay_table(0.9, 5))
    assert out.reward.tolist() == [-1.0] and out.violation.tolist() == [True]
    early = step_outcome(np.array([0]), one, np.array([True]), np.array([False]), np.array([4]),
                         np.array([0]), 5, decay_table(0.9, 5))
    assert early.reward.tolist() == [1.0] and not early.terminated[0] and not early.success[0]
    late = step_outcome(np.array([0]), one, np.array([True]), np.array([False]), np.array([6]),
                        np.array([0]), 5, decay_table(0.9, 5))
    assert late.success[0] and late.terminated[0]


def test_closer_until_by_hand():
    def u(p: str) -> Formula:
        return Formula("U", (ap(closer_name(p)), ap(p)))

    assert closer_name("gem") == "closer_gem"
    assert closer_until(parse("gem", CRAFT)) == u("gem")
    assert closer_until(parse("!gem", CRAFT)) == parse("!gem", CRAFT)
    def neg(f: Formula) -> Formula:
        return Formula("!", (f,))

    assert closer_until(neg(neg(ap("gem")))) == neg(neg(u("gem")))  # polarity flips back
    assert closer_until(neg(Formula("&", (ap("gem"), neg(ap("tree")))))) == neg(
        Formula("&", (ap("gem"), neg(u("tree")))))
    assert closer_until(parse("gem U !tree", CRAFT)) == Formula(
        "U", (u("gem"), parse("!tree", CRAFT)))
    g = Formula("G", (Formula("|", (ap("gem"), Formula("F", (ap("tree"),)))),))
    assert closer_until(g) == Formula(
        "G", (Formula("|", (u("gem"), Formula("F", (u("tree"),)))),))
    assert closer_until(parse("true", CRAFT)) == parse("true", CRAFT)
    assert closer_until(Formula("false")) == Formula("false")
    assert closer_until(Formula("&", (Formula("false"), ap("gem")))) == Formula(
        "&", (Formula("false"), u("gem")))
    assert closer_until(parse("X gem", CRAFT)) == Formula("X", (u("gem"),))


def test_closer_until_names_the_whole_formula_and_the_operator_it_refuses():
    whole = Formula("!", (Formula("F", (Formula("->", (ap("gem"), ap("tree"))),)),))
    with pytest.raises(FormulaTransformError) as err:
        closer_until(whole)
    assert str(err.value) == (
        f"closer-until cannot rewrite {str(whole)!r}: operator '->' gives its operands no single "
        "polarity (Craft formulas use ! & | F G U)"
    )
    with pytest.raises(FormulaTransformError, match="xor"):
        closer_until(parse("gem xor tree", CRAFT))
