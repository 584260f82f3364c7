"""Small real corpora for the agent tests (written once per session with ltl-datagen)."""

from __future__ import annotations

import pytest

from ltl_datagen import CRAFT, SYMBOL
from ltl_datagen.corpus import write_formula_list

# "G p" and "G !p" ask for opposite actions, so a formula-blind agent succeeds on at most half.
OPPOSITES = [f for p in "abcde" for f in (f"G {p}", f"G !{p}")]


@pytest.fixture(scope="session")
def symbol_corpus(tmp_path_factory):
    path = tmp_path_factory.mktemp("agent_corpora") / "symbol.parquet"
    write_formula_list(
        path, {"train": OPPOSITES, "test-in": OPPOSITES, "test-1-10": ["G(a & !b)", "G !c & G d"]},
        SYMBOL, horizon=15,
    )
    return path


@pytest.fixture(scope="session")
def craft_corpus(tmp_path_factory):
    path = tmp_path_factory.mktemp("agent_corpora") / "craft.parquet"
    write_formula_list(path, {"train": ["F gem", "F tree"], "test-in": ["F gold"]}, CRAFT)
    return path


@pytest.fixture(scope="session")
def release_corpus(tmp_path_factory):
    path = tmp_path_factory.mktemp("agent_corpora") / "release.parquet"
    write_formula_list(path, {"train": ["G a", "a R b"], "test-in": ["F a"]}, SYMBOL)
    return path
