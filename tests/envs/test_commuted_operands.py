"""commute_operands: each episode shows its & and | nodes with their operands in a random order.

The augmentation changes the picture only: the tree must be the formula's up to operand order,
only commutative nodes may be flipped, and the episode (DFA states, rewards, terminations, info)
must be the plain env's exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from ltl_datagen.formula import Formula
from ltl_envs import CraftVectorEnv, SymbolVectorEnv
from ltl_envs.errors import LtlEnvsError
from ltl_envs.vector import COMMUTATIVE

from .conftest import SYMBOL_TRAIN
from .lockstep import step_in_lockstep

#: Formulas with nested, unequal & and | operands (the shared fixture has few).
FORMULAS = [
    "F a & G (b | X c)", "(a U b) | (F c & X d)", "G !e & (F (a & F b) | X c)",
    "(a | b) & (c | (d & F e))", "F (a & X (b | c))", "X a",
]


def _decode(kinds, children, mask, names) -> Formula:
    """The tree the observation arrays of one env describe, read from node 0 down."""

    def node(i: int) -> Formula:
        name = names[int(kinds[i])]
        kids = [int(c) for c in children[i] if c >= 0]
        if not kids:
            return Formula("ap", (), name)
        return Formula(name, tuple(node(c) for c in kids))

    assert mask[0] == 1
    return node(0)


def _sorted(f: Formula) -> Formula:
    """``f`` with the operands of every & and | in one fixed order: the class of trees equal up
    to operand order."""
    kids = tuple(_sorted(c) for c in f.children)
    if f.op in COMMUTATIVE:
        kids = tuple(sorted(kids, key=str))
    return Formula(f.op, kids, f.name)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from ltl_datagen.corpus import write_formula_list
    from ltl_datagen.domains import SYMBOL

    path = tmp_path_factory.mktemp("commute") / "symbol.parquet"
    write_formula_list(path, {"train": FORMULAS + SYMBOL_TRAIN}, SYMBOL, horizon=15)
    return str(path)


def test_commuted_episodes_show_the_formula_up_to_operand_order_and_live_the_same_episode(corpus):
    n = 48
    env = SymbolVectorEnv(corpus, "train", n, seed=5, commute_operands=True)
    plain = SymbolVectorEnv(corpus, "train", n, seed=5)
    names = {v: k for k, v in env.vocabulary.items()}
    commutative = [env.vocabulary[op] for op in COMMUTATIVE]
    obs, _ = env.reset()
    pobs, _ = plain.reset()
    rng = np.random.default_rng(0)
    flipped = candidates = episodes = differing = 0
    while episodes < 400:
        np.testing.assert_array_equal(obs["formula_kinds"], pobs["formula_kinds"])
        np.testing.assert_array_equal(obs["formula_mask"], pobs["formula_mask"])
        swapped = (obs["formula_children"] != pobs["formula_children"]).any(axis=2)
        # only & and | nodes change, and a changed node holds its children reversed
        assert np.isin(obs["formula_kinds"][swapped], commutative).all()
        np.testing.assert_array_equal(
            obs["formula_children"][swapped], pobs["formula_children"][swapped][:, ::-1]
        )
        for i in range(n):
            shown = _decode(obs["formula_kinds"][i], obs["formula_children"][i],
                            obs["formula_mask"][i], names)
            want = plain.run_formula(i)
            assert _decode(pobs["formula_kinds"][i], pobs["formula_children"][i],
                           pobs["formula_mask"][i], names) == want
            assert _sorted(shown) == _sorted(want)
            differing += shown != want
        actions = (rng.random((n, 5)) < 0.4).astype(np.int8)
        was_start = env.t == 0
        cand = np.isin(obs["formula_kinds"], commutative) & was_start[:, None]
        cand &= (pobs["formula_children"][:, :, 0] >= 0)
        flipped += int((swapped & cand).sum())
        candidates += int(cand.sum())
        obs, pobs, term, _ = step_in_lockstep(
            env, plain, actions, ("dfa_state", "success", "violation", "formula_id", "valuation"))
        episodes += int(term.sum())
    assert differing > 0
    # a fair coin per commutative node and episode
    assert candidates > 500 and 0.4 < flipped / candidates < 0.6


def test_commuted_operands_are_seeded_and_the_flag_is_checked(corpus):
    def flips(seed: int) -> np.ndarray:
        env = SymbolVectorEnv(corpus, "train", 64, seed=seed, commute_operands=True)
        return env.reset()[0]["formula_children"]

    np.testing.assert_array_equal(flips(3), flips(3))
    assert not np.array_equal(flips(3), flips(4))
    # a reset with the same seed replays the same pictures
    env = SymbolVectorEnv(corpus, "train", 16, seed=1, commute_operands=True)
    first = env.reset(seed=9)[0]["formula_children"]
    for _ in range(40):
        env.step(np.zeros((16, 5), dtype=np.int8))
    np.testing.assert_array_equal(env.reset(seed=9)[0]["formula_children"], first)
    with pytest.raises(LtlEnvsError, match="commute_operands must be True or False"):
        SymbolVectorEnv(corpus, "train", 1, commute_operands=1)


def test_renaming_and_commuting_compose(corpus):
    """Both augmentations at once: the kinds are renamed, the children commuted, independently."""
    env = SymbolVectorEnv(corpus, "train", 32, seed=2, commute_operands=True,
                          rename_propositions=True)
    renamed = SymbolVectorEnv(corpus, "train", 32, seed=2, rename_propositions=True)
    commuted = SymbolVectorEnv(corpus, "train", 32, seed=2, commute_operands=True)
    both, one, other = env.reset()[0], renamed.reset()[0], commuted.reset()[0]
    np.testing.assert_array_equal(both["formula_kinds"], one["formula_kinds"])
    np.testing.assert_array_equal(both["formula_children"], other["formula_children"])


def test_craft_and_the_progressed_view_commute_too(craft_corpus, corpus):
    craft = CraftVectorEnv(craft_corpus, "train", 16, seed=0, commute_operands=True, map_pool=2,
                           map_bank=8)
    plain = CraftVectorEnv(craft_corpus, "train", 16, seed=0, map_pool=2, map_bank=8)
    a, b = craft.reset()[0], plain.reset()[0]
    np.testing.assert_array_equal(a["formula_kinds"], b["formula_kinds"])
    swapped = (a["formula_children"] != b["formula_children"]).any(axis=2)
    assert swapped.any()
    assert np.isin(a["formula_kinds"][swapped], [craft.vocabulary[op] for op in COMMUTATIVE]).all()
    # progressed: each step's tree is shown commuted by the episode's coins
    env = SymbolVectorEnv(corpus, "train", 32, seed=4, commute_operands=True,
                          formula_view="progressed")
    ref = SymbolVectorEnv(corpus, "train", 32, seed=4, formula_view="progressed")
    names = {v: k for k, v in env.vocabulary.items()}
    o, p = env.reset()[0], ref.reset()[0]
    rng = np.random.default_rng(1)
    changed = 0
    for _ in range(30):
        for i in range(32):
            if p["formula_mask"][i].any():
                x = _decode(o["formula_kinds"][i], o["formula_children"][i], o["formula_mask"][i],
                            names)
                y = _decode(p["formula_kinds"][i], p["formula_children"][i], p["formula_mask"][i],
                            names)
                assert _sorted(x) == _sorted(y)
                changed += x != y
        act = (rng.random((32, 5)) < 0.3).astype(np.int8)
        o, r, *_ = env.step(act)
        p, pr, *_ = ref.step(act)
        np.testing.assert_array_equal(r, pr)
    assert changed > 0
