"""Small real corpora for the environment tests (hand-picked formulas, no filtering)."""

from __future__ import annotations

import pytest

from ltl_datagen.corpus import write_formula_list
from ltl_datagen.domains import CRAFT, SYMBOL

SYMBOL_TRAIN = [
    "F a", "G b", "a U b", "F (a & X b)", "G !c & F d", "X X e", "(a U b) & G !e",
    "F (a & F (b & F c))", "G (a | b) & F !a", "!a U (b & X c)", "F G d", "(b U c) | X (d & e)",
]
SYMBOL_TEST = ["F e", "G (a -> X b)", "(c U d) & F (e & b)"]

CRAFT_TRAIN = [
    "F gem", "F tree", "F (gold & F workbench)", "G !grass & F factory", "F gem & F silver",
    "!bin U toolshed", "F (tree & F (gold & F factory))", "F (gem & F !gem)",
]
CRAFT_TEST = ["F (silver & F bin)", "G !tree & F grass"]


@pytest.fixture(scope="session")
def symbol_corpus(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("corpora") / "symbol.parquet"
    write_formula_list(path, {"train": SYMBOL_TRAIN, "test-1-10": SYMBOL_TEST}, SYMBOL, horizon=15)
    return str(path)


@pytest.fixture(scope="session")
def craft_corpus(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("corpora") / "craft.parquet"
    write_formula_list(path, {"train": CRAFT_TRAIN, "test-1-10": CRAFT_TEST}, CRAFT, horizon=15)
    return str(path)
