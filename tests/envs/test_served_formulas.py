"""The env serves every corpus formula in ! & | X F G U (the networks' operators), same language."""

from __future__ import annotations

import numpy as np
import pytest

from ltl_datagen.automaton import compile_formula, domain_propositions
from ltl_datagen.corpus import read_corpus, write_formula_list
from ltl_datagen.domains import CRAFT, SYMBOL
from ltl_datagen.formula import CORE_OPERATORS, node_vocabulary, parse
from ltl_envs import SymbolVectorEnv
from ltl_envs.craft.closer import closer_until
from ltl_envs.craft.env import CraftVectorEnv, compile_craft
from ltl_envs.errors import FormulaTransformError

SPOT_SYNTAX = ["G(a -> X b)", "a R b", "c W d", "b M e", "X[!] a & (b <-> c)", "a xor X e",
               "a & X[!] true"]


def _served_ops(env, i: int) -> set[str]:
    names = {v: k for k, v in env.vocabulary.items()}
    kinds = env.bank.kinds[i][env.bank.mask[i] != 0]
    return {names[int(k)] for k in kinds}


def test_symbol_env_serves_core_trees_and_keeps_the_corpus_dfa(tmp_path):
    path = tmp_path / "spot.parquet"
    write_formula_list(path, {"train": SPOT_SYNTAX}, SYMBOL)
    env = SymbolVectorEnv(path, "train", len(SPOT_SYNTAX), selection="sequential")
    corpus = read_corpus(path)
    for i, text in enumerate(SPOT_SYNTAX):
        f = parse(text, SYMBOL)
        assert env.bank.formulas[i] == f  # the raw formula is still the corpus's
        assert env.bank.run_formulas[i] == f.to_core()
        assert _served_ops(env, i) <= CORE_OPERATORS | set(SYMBOL.propositions)
        assert env.bank.dfa(i) == corpus.record(i).dfa  # one language: the corpus DFA is kept
        assert env.bank.dfa(i) == compile_formula(f.to_core(), domain_propositions(f, SYMBOL))
    # stepping: success is the original formula's acceptance of the trace
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    trace, start, checked = [], np.zeros(env.num_envs, dtype=int), 0
    for t in range(2 * env.horizon):
        action = rng.integers(0, 2, (env.num_envs, SYMBOL.k)).astype(np.int8)
        trace.append(action)
        formula = [env.formula(i) for i in range(env.num_envs)]  # before autoreset draws anew
        _, _, done, _, info = env.step(action)
        for i in np.flatnonzero(done):
            dfa = compile_formula(formula[i], domain_propositions(formula[i], SYMBOL))
            sets = [{p for j, p in enumerate(SYMBOL.propositions) if a[i, j]}
                    for a in trace[start[i] :]]
            assert bool(info["success"][i]) == dfa.accepts(sets)
            start[i], checked = t + 1, checked + 1
    assert checked >= len(SPOT_SYNTAX)


def test_core_formulas_are_served_as_stored():
    """The rewrite costs nothing for generated corpora: their trees come back unchanged."""
    f = parse("G(a | X b) & (c U !d)")
    vocab = node_vocabulary(SYMBOL)
    assert f.to_core() is f
    np.testing.assert_array_equal(f.to_core().tree_arrays(vocab)[0], f.tree_arrays(vocab)[0])


def test_craft_env_applies_closer_until_to_the_core_form(tmp_path):
    texts = ["F(gem -> tree)", "gem <-> F tree", "F gem W tree"]
    path = tmp_path / "craft.parquet"
    write_formula_list(path, {"train": texts}, CRAFT)
    env = CraftVectorEnv(path, "train", len(texts), selection="sequential", map_bank=16,
                         map_pool=2, map_tries=16)
    for i, text in enumerate(texts):
        core = parse(text, CRAFT).to_core()
        assert env.bank.run_formulas[i] == closer_until(core)
        assert env.bank.dfa(i) == compile_craft(closer_until(core))
    env.reset(seed=0)  # maps are found for the rewritten formulas


@pytest.mark.parametrize("text", ["true", "false"])
def test_corpus_formula_without_core_form_is_refused_by_name(tmp_path, text):
    path = tmp_path / "c.parquet"
    write_formula_list(path, {"train": ["F a", text]}, SYMBOL)
    with pytest.raises(FormulaTransformError, match=f"formula id 1: formula '{text}' names no"):
        SymbolVectorEnv(path, "train")
