"""The batched bit-parallel evaluator is exactly LTLf (checked against the textbook evaluator)."""

import numpy as np
import pytest

from ltl_datagen.bitparallel import constant_traces, evaluate, traces_to_masks
from ltl_datagen.domains import CRAFT, SYMBOL
from ltl_datagen.semantics import holds
from ltl_datagen.trees import sample_trees


def _sets(trace, domain):
    return [{p for i, p in enumerate(domain.propositions) if (v >> i) & 1} for v in trace]


@pytest.mark.parametrize("horizon", [1, 2, 7, 15])
def test_bitparallel_matches_direct_semantics(horizon):
    rng = np.random.default_rng(horizon)
    batch = sample_trees(rng.integers(1, 16, 200), SYMBOL, rng)
    traces = rng.integers(0, 32, (24, horizon))
    got = evaluate(batch, traces_to_masks(traces, SYMBOL.k), horizon, SYMBOL)
    for i in range(len(batch)):
        f = batch.to_formula(i, SYMBOL)
        for j, t in enumerate(traces):
            assert got[i, j] == holds(f, _sets(t, SYMBOL)), (f, t)


def test_constant_traces_cover_every_valuation_for_craft_too():
    rng = np.random.default_rng(0)
    batch = sample_trees(rng.integers(1, 10, 50), CRAFT, rng)
    masks = constant_traces(CRAFT, 15)
    assert masks.shape == (512, 9)
    got = evaluate(batch, masks, 15, CRAFT)
    for i in range(0, 50, 5):
        f = batch.to_formula(i, CRAFT)
        for v in (0, 5, 511):
            assert got[i, v] == holds(f, _sets([v] * 15, CRAFT))


def test_renumbered_constant_check_equals_the_full_one():
    from ltl_datagen.bitparallel import batch_constant_accepted

    for domain in (SYMBOL, CRAFT):
        rng = np.random.default_rng(1)
        batch = sample_trees(rng.integers(1, 21, 3000), domain, rng)
        full = evaluate(batch, constant_traces(domain, 15), 15, domain).any(axis=1)
        fast = batch_constant_accepted(batch, domain, 15)
        assert np.array_equal(full, fast)
        assert 0.5 < full.mean() < 1.0
