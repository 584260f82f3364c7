"""The batched bit-parallel evaluator is exactly LTLf (checked against the textbook evaluator)."""

import numpy as np
import pytest

from ltl_datagen.bitparallel import constant_traces, evaluate, traces_to_masks
from ltl_datagen.domains import CRAFT, SYMBOL
from ltl_datagen.semantics import holds
from ltl_datagen.trees import sample_trees


def _sets(trace, domain):
    return [{p for i, p in enumerate(domain.propositions) if (v >> i) & 1} for v in trace]


# 1, 2, 7, 15, 20, 31: 32, 21, 8, 4, 3 and 2 traces per 64-bit word, some words part-filled
@pytest.mark.parametrize("horizon", [1, 2, 7, 15, 20, 31])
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


def test_constant_traces_and_masks_by_hand():
    from ltl_datagen.domains import Domain

    ab = Domain("ab", ("a", "b"), ("!",), ("&",))
    masks = constant_traces(ab, 3)
    assert masks.dtype == np.uint32
    assert masks.tolist() == [[0, 0], [0b111, 0], [0, 0b111], [0b111, 0b111]]
    # trace (a), (a b), (): a holds at positions 0, 1 (bits 2, 1), b at position 1 (bit 1)
    got = traces_to_masks(np.array([[1, 3, 0]], dtype=np.uint8), 2)
    assert got.dtype == np.uint32 and got.tolist() == [[0b110, 0b010]]


def test_horizons_outside_1_to_31_are_refused_with_the_range():
    rng = np.random.default_rng(0)
    batch = sample_trees(rng.integers(1, 8, 20), SYMBOL, rng)
    for horizon in (31, 1):
        traces = rng.integers(0, 32, (4, horizon))
        got = evaluate(batch, traces_to_masks(traces, SYMBOL.k), horizon, SYMBOL)
        for i in range(len(batch)):
            f = batch.to_formula(i, SYMBOL)
            assert got[i].tolist() == [holds(f, _sets(t, SYMBOL)) for t in traces]
    message = r"^bit-parallel evaluation supports horizons 1\.\.31$"
    for horizon in (0, 32):
        with pytest.raises(ValueError, match=message):
            evaluate(batch, constant_traces(SYMBOL, 5), horizon, SYMBOL)


@pytest.mark.parametrize("ops", [(("!", "Y"), ("&",)), (("!",), ("&", "->"))])
def test_an_operator_without_a_rule_is_named(ops):
    from ltl_datagen.domains import Domain

    odd = Domain("odd", ("a", "b"), *ops)
    rng = np.random.default_rng(0)
    batch = sample_trees(np.full(50, 7), odd, rng)
    bad = ops[0][1] if len(ops[0]) > 1 else ops[1][1]
    with pytest.raises(ValueError, match=f"^no bit-parallel rule for '{bad}'$"):
        evaluate(batch, constant_traces(odd, 4), 4, odd)


def test_an_empty_batch_has_no_constant_answers():
    from ltl_datagen.bitparallel import batch_constant_accepted

    rng = np.random.default_rng(0)
    empty = sample_trees(np.array([3]), SYMBOL, rng).take(np.arange(0))
    assert batch_constant_accepted(empty, SYMBOL, 15).shape == (0,)


@pytest.mark.parametrize("one_pass_trees", [0, 2048])
@pytest.mark.parametrize("horizon", [1, 2, 4, 15, 31])
def test_constant_prefilter_equals_the_exact_check_at_every_horizon(
    horizon, one_pass_trees, monkeypatch
):
    """All-false/all-true first on the batch as it is, the rest renumbered and in chunks, or (a
    small batch over few propositions) every constant in one pass: the answer is still "some
    constant trace over the domain satisfies the tree", tree by tree."""
    from ltl_datagen import bitparallel
    from ltl_datagen.domains import Domain

    one = Domain("one", ("a",), SYMBOL.unary_ops, SYMBOL.binary_ops)  # more operators than letters
    monkeypatch.setattr(bitparallel, "_EVAL_BYTES", 4 * 20 * 32 * 7)  # chunks of 7 trees
    monkeypatch.setattr(bitparallel, "_ONE_PASS_TREES", one_pass_trees)  # 0: never one pass
    calls = []
    real = bitparallel._other_constants_accepted
    monkeypatch.setattr(bitparallel, "_other_constants_accepted",
                        lambda *a: calls.append(1) or real(*a))
    for domain in (SYMBOL, CRAFT, one):
        rng = np.random.default_rng(horizon)
        batch = sample_trees(rng.integers(1, 21, 400), domain, rng)
        full = evaluate(batch, constant_traces(domain, horizon), horizon, domain).any(axis=1)
        calls.clear()
        got = bitparallel.batch_constant_accepted(batch, domain, horizon)
        assert got.dtype == bool and np.array_equal(got, full), domain.name
        # Craft's 512 constants always take the two passes; the others follow the setting
        assert bool(calls) == (domain is CRAFT or not one_pass_trees), domain.name


@pytest.mark.parametrize("one_pass_trees", [0, 2048])
def test_constant_prefilter_finds_each_kind_of_constant_by_hand(one_pass_trees, monkeypatch):
    from ltl_datagen import bitparallel
    from ltl_datagen.formula import parse
    from ltl_datagen.trees import formulas_to_batch

    monkeypatch.setattr(bitparallel, "_ONE_PASS_TREES", one_pass_trees)  # 0: the two passes
    texts = {
        "G !a & G !e": True,  # all-false only
        "G a & G (b & c)": True,  # all-true only
        "G (a & !d) & F e": True,  # neither: a and e held, d never
        # the ends of the second pass's range of constants (after renumbering, over the batch's
        # 3 propositions at most): the lowest proposition alone, and all but the lowest
        "G (a & !b & !c)": True,
        "G (!a & b & c)": True,
        "a & X !a": False,  # no constant
        "G (a & !a)": False,
    }
    batch = formulas_to_batch([parse(t) for t in texts], SYMBOL)
    assert bitparallel.batch_constant_accepted(batch, SYMBOL, 15).tolist() == list(texts.values())
