"""The tree sampler is uniform over labelled trees of a size (chi-square against exact counts)."""

import hashlib
import itertools
from collections import Counter

import numpy as np
import pytest
from scipy import stats

from ltl_datagen.domains import CRAFT, SYMBOL, Domain
from ltl_datagen.formula import Formula, parse
from ltl_datagen.trees import formulas_to_batch, sample_shapes, sample_trees, tree_counts

TINY = Domain("tiny", ("a", "b"), ("!", "X"), ("&", "U"))


def _enumerate(n: int, d: Domain) -> list[Formula]:
    if n == 1:
        return [Formula("ap", (), p) for p in d.propositions]
    out = [Formula(op, (c,)) for op in d.unary_ops for c in _enumerate(n - 1, d)]
    for i in range(1, n - 1):
        for left, right in itertools.product(_enumerate(i, d), _enumerate(n - 1 - i, d)):
            out += [Formula(op, (left, right)) for op in d.binary_ops]
    return out


def test_tree_counts_match_enumeration():
    counts = tree_counts(6, 2, 2, 2)
    for n in range(1, 7):
        assert counts[n] == len(_enumerate(n, TINY))
    # 5 propositions, 4 unary, 3 binary (the Symbol domain): 9.2e8 trees of 10 elements
    # (the paper's section V speaks of "about 10^10").
    assert tree_counts(10, 5, 4, 3)[10] == 917_026_520


def test_sampler_is_uniform_over_all_trees_of_a_size():
    n = 5
    universe = [str(f) for f in _enumerate(n, TINY)]
    draws = 60 * len(universe)
    batch = sample_shapes(n, draws, TINY, np.random.default_rng(11))
    seen = Counter(str(batch.to_formula(i, TINY)) for i in range(draws))
    assert set(seen) <= set(universe)
    observed = np.array([seen[u] for u in universe])
    _, p = stats.chisquare(observed)
    assert p > 1e-3, p


def test_mixed_sizes_have_the_requested_sizes_and_valid_children():
    rng = np.random.default_rng(0)
    sizes = rng.integers(1, 21, 500)
    batch = sample_trees(sizes, SYMBOL, rng)
    for i in range(len(batch)):
        f = batch.to_formula(i, SYMBOL)
        assert f.size == sizes[i]
        again = formulas_to_batch([f], SYMBOL)
        assert again.to_formula(0, SYMBOL) == f


def test_same_seed_same_trees():
    a = sample_trees(np.arange(1, 11), SYMBOL, np.random.default_rng(5))
    b = sample_trees(np.arange(1, 11), SYMBOL, np.random.default_rng(5))
    assert all(
        np.array_equal(x, y)
        for x, y in zip((a.arity, a.label, a.left, a.right), (b.arity, b.label, b.left, b.right))
    )


def _first_occurrence_renaming(f: Formula) -> str:
    names: dict[str, Formula] = {}
    for n in f.walk():
        if n.is_ap and n.name not in names:
            names[n.name] = Formula("ap", (), f"p{len(names)}")
    return str(f.replace_ap(names))


def test_pattern_keys_are_equal_exactly_for_renamings():
    """Keys of raw trees agree iff renaming propositions by first occurrence makes them equal."""
    rng = np.random.default_rng(5)
    batch = sample_trees(rng.integers(1, 7, 3000), SYMBOL, rng)  # small trees: many renamings
    keys = batch.pattern_keys(np.arange(len(batch)), SYMBOL.k)
    texts = [_first_occurrence_renaming(batch.to_formula(i, SYMBOL)) for i in range(len(batch))]
    by_key: dict[bytes, str] = {}
    by_text: dict[str, bytes] = {}
    for key, text in zip(keys, texts):
        assert by_key.setdefault(key, text) == text
        assert by_text.setdefault(text, key) == key
    assert len(by_key) < len(keys)  # the sample does hold renamings of each other


def test_pattern_keys_of_a_subset_match_the_whole_batch():
    rng = np.random.default_rng(6)
    batch = sample_trees(rng.integers(1, 12, 200), SYMBOL, rng)
    index = rng.permutation(len(batch))[:50]
    assert batch.pattern_keys(index, SYMBOL.k) == [
        batch.pattern_keys(np.arange(len(batch)), SYMBOL.k)[i] for i in index
    ]
    texts = ["b U (a U X b)", "a U (b U X a)", "a U (a U X b)"]
    b = formulas_to_batch([parse(t) for t in texts], SYMBOL)
    first, second, other = b.pattern_keys(np.arange(3), SYMBOL.k)
    assert first == second != other


def _digest(batch) -> str:
    h = hashlib.sha256()
    for x in (batch.arity, batch.label, batch.left, batch.right, batch.n_nodes):
        h.update(x.dtype.str.encode())
        h.update(np.ascontiguousarray(x).tobytes())
    return h.hexdigest()[:16]


def test_mixed_sizes_are_the_per_size_draws_in_increasing_size_order():
    """One lock-step loop over all sizes must consume the generator exactly as one
    ``sample_shapes`` call per distinct size, smallest first (how every stored corpus was drawn):
    same trees in the same rows, same generator state after."""
    sizes = np.array([7, 3, 12, 3, 1, 7, 20, 12, 3, 9])
    whole_rng, part_rng = np.random.default_rng(21), np.random.default_rng(21)
    whole = sample_trees(sizes, SYMBOL, whole_rng)
    for n in np.unique(sizes):
        idx = np.flatnonzero(sizes == n)
        part = sample_shapes(int(n), len(idx), SYMBOL, part_rng)
        for name in ("arity", "label", "left", "right"):
            got = getattr(whole, name)[idx]
            assert np.array_equal(got[:, :n], getattr(part, name)), (n, name)
            assert not got[:, n:].any(), (n, name)  # padding
    assert whole_rng.bit_generator.state == part_rng.bit_generator.state
    assert whole.n_nodes.tolist() == sizes.tolist() and whole.arity.shape == (10, 20)


def test_sampled_trees_are_pinned_to_the_historical_draws():
    """Digests of a batch made by the one-pass-per-size sampler the corpora were generated with:
    a sampler that draws differently (even uniformly) would change every corpus."""
    for domain, want in ((SYMBOL, "4adbbb3c4bafe604"), (CRAFT, "cd2da4e9233fe02a")):
        rng = np.random.default_rng(2024)
        batch = sample_trees(rng.integers(1, 21, 2000), domain, rng)
        assert _digest(batch) == want, domain.name
        assert rng.random() == 0.08008906276875571


def test_each_size_of_a_mixed_batch_is_uniform_over_its_trees():
    universe = {n: [str(f) for f in _enumerate(n, TINY)] for n in (4, 5)}
    rng = np.random.default_rng(12)
    counts = [60 * len(universe[4]), 60 * len(universe[5]), 50]
    sizes = rng.permutation(np.repeat([4, 5, 2], counts))
    batch = sample_trees(sizes, TINY, rng)
    for n, trees in universe.items():
        seen = Counter(str(batch.to_formula(int(i), TINY)) for i in np.flatnonzero(sizes == n))
        assert set(seen) <= set(trees)
        _, p = stats.chisquare(np.array([seen[u] for u in trees]))
        assert p > 1e-3, (n, p)


def test_sizes_below_one_and_empty_shapes():
    with pytest.raises(ValueError, match=r"^tree size must be at least 1$"):
        sample_trees(np.array([3, 0]), SYMBOL, np.random.default_rng(0))
    rng = np.random.default_rng(0)
    empty = sample_shapes(4, 0, SYMBOL, rng)
    assert empty.arity.shape == (0, 4) and len(empty) == 0
    assert rng.bit_generator.state == np.random.default_rng(0).bit_generator.state
