"""Small builders shared by the agent tests: real formula trees as env-style observation arrays."""

from __future__ import annotations

import numpy as np

from ltl_agent.config import A2CConfig
from ltl_agent.models import EnvSpec
from ltl_datagen import SYMBOL, node_vocabulary, parse

VOCAB = node_vocabulary(SYMBOL)


def tree_obs(formulas: list[str], max_nodes: int = 24) -> dict[str, np.ndarray]:
    """Observation arrays (as the Symbol env emits them) for a batch of formulas."""
    n = len(formulas)
    kinds = np.zeros((n, max_nodes), dtype=np.int16)
    children = np.full((n, max_nodes, 2), -1, dtype=np.int16)
    mask = np.zeros((n, max_nodes), dtype=np.int8)
    for i, text in enumerate(formulas):
        k, c = parse(text).tree_arrays(VOCAB)
        kinds[i, : len(k)] = k
        children[i, : len(k)] = c
        mask[i, : len(k)] = 1
    return {"formula_kinds": kinds, "formula_children": children, "formula_mask": mask}


def symbol_spec(max_nodes: int = 24) -> EnvSpec:
    return EnvSpec(
        domain="symbol", vocabulary=dict(VOCAB), max_nodes=max_nodes, horizon=15, n_actions=5,
        action="bernoulli", obs={"valuation": [5]},
    )


def small_config(**kw) -> A2CConfig:
    return A2CConfig(**kw).validate().resolved("symbol")


MIXED = [
    "a",
    "F b",
    "G !c",
    "(a U b) & F(c | X d)",
    "X X e",
    "F(a & F(b & F c))",
    "!(a U (b | c))",
    "G(a | b) & (c U d) & F e",
]
