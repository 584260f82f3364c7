"""formula_view="progressed": the observation's tree is the formula progressed through the
episode, step for step what ltl_datagen.progression gives along the actual trace."""

import numpy as np
import pytest

import ltl_envs
from ltl_datagen.corpus import tree_from_arrays
from ltl_datagen.counting import count_table
from ltl_datagen.progression import FALSE, progress, simplify
from ltl_envs.errors import ArgumentError, SelectionError


def _shown(obs, vocabulary, i):
    names = {v: k for k, v in vocabulary.items()}
    n = int(obs["formula_mask"][i].sum())
    kinds = [names[int(k)] for k in obs["formula_kinds"][i, :n]]
    return tree_from_arrays(kinds, obs["formula_children"][i, :n, 0],
                            obs["formula_children"][i, :n, 1])


def _count(f, props, length):
    from ltl_datagen.automaton import compile_formula

    if f.op in ("true", "false"):
        return (1 << len(props)) ** length if f.op == "true" else 0
    return count_table(compile_formula(f, props), length, len(props))[length][0]


@pytest.mark.parametrize(("domain", "floor"), [("symbol", None), ("craft", None), ("craft", 4)])
def test_the_progressed_tree_means_what_progression_along_the_trace_leaves(
    domain, floor, symbol_corpus, craft_corpus, monkeypatch
):
    """``floor``: a default width below the split's largest progressed tree, so that the env
    widens to the split's (as the default Craft corpus's test-16-20 needs, 423 > 256 nodes)."""
    corpus = symbol_corpus if domain == "symbol" else craft_corpus
    cls = ltl_envs.SymbolVectorEnv if domain == "symbol" else ltl_envs.CraftVectorEnv
    if floor is not None:
        monkeypatch.setattr(ltl_envs.formulas, "PROGRESSED_MAX_NODES", floor)
    env = cls(corpus, "train", 8, seed=3, formula_view="progressed")
    if floor is not None:  # as wide as the widest tree of the split, and no wider
        assert env.max_nodes == int(env.bank.state_size.max()) > floor
        assert env.bank.kinds.shape[1] == env.max_nodes
        assert env.single_observation_space["formula_kinds"].shape == (env.max_nodes,)
    obs, _ = env.reset(seed=3)
    base = env.bank
    alphabet = base.alphabet
    rng = np.random.default_rng(0)
    mine = [simplify(env.run_formula(i)) for i in range(env.num_envs)]
    for i in range(env.num_envs):
        assert _shown(obs, env.vocabulary, i) == mine[i]
    checked = 0
    for _ in range(40):
        actions = env.action_space.sample() if domain == "craft" else rng.integers(0, 2, (8, 5))
        obs, _, done, _, info = env.step(actions)
        shown = info["final_obs"] if done.any() else obs
        for i in range(env.num_envs):
            letter = frozenset(p for b, p in enumerate(alphabet) if (info["valuation"][i] >> b) & 1)
            mine[i] = progress(mine[i], letter)
            tree = _shown(shown, env.vocabulary, i)
            if info["violation"][i]:
                assert tree == FALSE
            else:  # the same continuations of every length (the shown tree may differ)
                props = tuple(sorted(mine[i].propositions() | tree.propositions() | {"a"}))
                for left in (1, 4):
                    assert _count(tree, props, left) == _count(mine[i], props, left)
                checked += 1
            if done[i]:
                mine[i] = simplify(env.run_formula(i))
                assert _shown(obs, env.vocabulary, i) == mine[i]
    assert checked > 50


def test_the_static_view_is_unchanged_and_views_are_checked(symbol_corpus):
    env = ltl_envs.SymbolVectorEnv(symbol_corpus, "train", 4, seed=1)
    obs, _ = env.reset(seed=1)
    first = obs["formula_kinds"].copy()
    obs, *_ = env.step(np.ones((4, 5), dtype=np.int8))
    assert np.array_equal(obs["formula_kinds"], first)
    prog = ltl_envs.SymbolVectorEnv(symbol_corpus, "train", 4, seed=1, formula_view="progressed")
    assert prog.max_nodes == 256 and env.max_nodes < 256
    with pytest.raises(ArgumentError, match="formula_view"):
        ltl_envs.SymbolVectorEnv(symbol_corpus, "train", 4, formula_view="graph")
    with pytest.raises(SelectionError, match="progresses to a tree of"):
        ltl_envs.SymbolVectorEnv(symbol_corpus, "train", 4, formula_view="progressed",
                                 max_nodes=12)
