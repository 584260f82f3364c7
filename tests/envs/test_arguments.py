"""Bad constructor and reset arguments, and bad corpora: one clear ltl_envs error each.

Each of these used to escape as numpy's or gymnasium's own exception (a negative seed, a seed of
2**64, max_nodes beyond int16), as ltl-datagen's ``CorpusError`` (not an ``LtlEnvsError``), or was
accepted silently (a Craft map pool of 0 served every formula as unsolvable).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ltl_datagen.errors
import ltl_envs
from ltl_datagen.corpus import write_formula_list
from ltl_datagen.domains import SYMBOL
from ltl_envs import SymbolEnv, SymbolVectorEnv
from ltl_envs.errors import ArgumentError, CorpusDomainError, CorpusError, LtlEnvsError


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"seed": -1}, r"seed must be an integer in \[0, 2\*\*64\), got -1"),
        ({"seed": 2**64}, r"seed must be an integer in \[0, 2\*\*64\)"),
        ({"seed": 1.5}, "seed must be an integer"),
        ({"max_nodes": 40000}, r"max_nodes must be in \[1, 32768\], got 40000"),
        ({"max_nodes": 0}, r"max_nodes must be in \[1, 32768\]"),
        ({"horizon": "x"}, "horizon must be an integer, got 'x'"),
        ({"horizon": 15.5}, "horizon must be an integer"),
        ({"reward_decay": "x"}, "reward_decay must be a number"),
        ({"split": 3}, "split must be a split name"),
    ],
)
def test_bad_constructor_arguments_are_argument_errors(symbol_corpus, kwargs, message):
    with pytest.raises(ArgumentError, match=message):
        gym.make("ltl_envs/Symbol-v0", corpus=symbol_corpus, **kwargs)
    with pytest.raises(ArgumentError, match=message):
        SymbolVectorEnv(symbol_corpus, **{"num_envs": 2, **kwargs})


def test_bad_num_envs_and_corpus_types_are_argument_errors(symbol_corpus):
    with pytest.raises(ArgumentError, match="num_envs must be an integer"):
        SymbolVectorEnv(symbol_corpus, "train", "x")
    with pytest.raises(ArgumentError, match="corpus must be a path"):
        SymbolVectorEnv(42, "train", 2)


def test_largest_seeds_work_and_one_more_is_refused(symbol_corpus):
    single = gym.make("ltl_envs/Symbol-v0", corpus=symbol_corpus)
    single.reset(seed=2**64 - 1)
    for bad in (-1, 2**64):
        with pytest.raises(ArgumentError, match=r"\[0, 2\*\*64\)"):
            single.reset(seed=bad)
    SymbolVectorEnv(symbol_corpus, "train", 3, seed=2**64 - 3).reset()
    with pytest.raises(ArgumentError, match="too large for 3 environments"):
        SymbolVectorEnv(symbol_corpus, "train", 3, seed=2**64 - 2)
    vec = SymbolVectorEnv(symbol_corpus, "train", 2)
    vec.reset(seed=np.int64(5))
    vec.reset(seed=np.array([2**64 - 1, 0], dtype=np.uint64))
    with pytest.raises(ArgumentError, match="too large for 2 environments"):
        vec.reset(seed=2**64 - 1)
    with pytest.raises(ArgumentError, match=r"seed\[1\] must be an integer in \[0, 2\*\*64\)"):
        vec.reset(seed=[0, -1])
    with pytest.raises(ArgumentError, match="reset got 3 seeds for 2 environments"):
        vec.reset(seed=[0, 1, 2])
    with pytest.raises(ArgumentError, match="seed must be an integer"):
        vec.reset(seed="7")


def test_numpy_seeds_replay_like_python_ints(symbol_corpus):
    a = SymbolVectorEnv(symbol_corpus, "train", 4)
    b = SymbolVectorEnv(symbol_corpus, "train", 4)
    _, ia = a.reset(seed=11)
    _, ib = b.reset(seed=np.uint64(11))
    np.testing.assert_array_equal(ia["formula_id"], ib["formula_id"])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"map_seed": -1}, r"map_seed must be an integer in \[0, 2\*\*64\), got -1"),
        ({"map_seed": 2**64}, r"map_seed must be an integer in \[0, 2\*\*64\)"),
        ({"map_bank": 0}, "map_bank must be >= 1, got 0"),
        ({"map_pool": 0}, "map_pool must be >= 1, got 0"),
        ({"map_tries": 0}, "map_tries must be >= 1, got 0"),
        ({"map_pool": "16"}, "map_pool must be an integer"),
    ],
)
def test_bad_craft_map_arguments_are_argument_errors(craft_corpus, kwargs, message):
    with pytest.raises(ArgumentError, match=message):
        gym.make("ltl_envs/Craft-v0", corpus=craft_corpus, **kwargs)


def test_corpus_errors_are_ltl_envs_errors_and_keep_ltl_datagens_type(tmp_path, symbol_corpus):
    missing = tmp_path / "nope.parquet"
    with pytest.raises(CorpusError, match=r"nope\.parquet does not exist") as info:
        SymbolEnv(str(missing))
    # One error, catchable as this package's, as ltl-datagen's, and as a ValueError.
    assert isinstance(info.value, LtlEnvsError)
    assert isinstance(info.value, ltl_datagen.errors.CorpusError)
    assert isinstance(info.value, ValueError)
    not_parquet = tmp_path / "x.parquet"
    not_parquet.write_text("hello")
    with pytest.raises(CorpusError, match="not a readable Parquet file"):
        gym.make("ltl_envs/Symbol-v0", corpus=str(not_parquet))
    with pytest.raises(CorpusError, match="no split 'zz'; it has: train, test-1-10"):
        SymbolVectorEnv(symbol_corpus, "zz", 2)
    assert issubclass(CorpusDomainError, CorpusError)


def test_empty_corpus_says_it_is_empty(tmp_path):
    path = tmp_path / "empty.parquet"
    write_formula_list(path, {}, SYMBOL)
    with pytest.raises(CorpusError, match=r"empty\.parquet is empty") as info:
        ltl_envs.SymbolVectorEnv(str(path), "train", 1)
    assert "it has:" not in str(info.value)
