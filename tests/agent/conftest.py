"""Small real corpora for the agent tests (written once per session with ltl-datagen), and tiny
trained runs on them for the tests that only read a checkpoint (``ltl-agent run``/``show``, the
loop probe)."""

from __future__ import annotations

import pytest

from ltl_agent.config import A2CConfig
from ltl_agent.train import train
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


def _tiny_run(corpus, out, num_envs: int):
    config = A2CConfig(num_envs=num_envs, total_env_steps=num_envs * 15, eval_interval=0,
                       log_interval=1, threads=1)
    return train(corpus, out, config, progress=False, log=lambda m: None)


@pytest.fixture(scope="session")
def symbol_run(symbol_corpus, tmp_path_factory):
    """A one-update Symbol run; read it, never resume it (other tests share it)."""
    return _tiny_run(symbol_corpus, tmp_path_factory.mktemp("run") / "symbol", 16)


@pytest.fixture(scope="session")
def craft_run(craft_corpus, tmp_path_factory):
    """A one-update Craft run; read it, never resume it (other tests share it)."""
    return _tiny_run(craft_corpus, tmp_path_factory.mktemp("run") / "craft", 4)
