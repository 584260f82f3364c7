"""Shared fixtures: a small generated corpus (built once per test session) and helpers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ltl_datagen.domains import SYMBOL, Domain
from ltl_datagen.generate import GenerationConfig, make_corpus
from ltl_datagen.trees import sample_trees

SMALL = dict(n_train=40, n_test=12, seed=7, batch_size=4096)


@pytest.fixture(scope="session")
def small_corpus(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("corpus") / "small.parquet"
    make_corpus(GenerationConfig(**SMALL), out, jobs=1)
    return out


def _random_formulas(n: int, sizes: tuple[int, int], seed: int, domain: Domain = SYMBOL):
    rng = np.random.default_rng(seed)
    batch = sample_trees(rng.integers(sizes[0], sizes[1] + 1, n), domain, rng)
    return [batch.to_formula(i, domain) for i in range(n)]


@pytest.fixture
def random_formulas():
    """``random_formulas(n, (lo, hi), seed)``: raw uniform random trees (not filtered)."""
    return _random_formulas
