"""Uniform random formula trees, sampled in batches by exact counting.

"Uniform over trees" (paper section IV-A): for a size ``n`` every labelled tree with ``n`` elements
(operators + propositions) is equally likely. With ``L`` proposition labels, ``U`` unary and ``B``
binary operators, the number of trees of size ``n`` is

    C(1) = L,    C(n) = U * C(n-1) + B * sum_{i=1}^{n-2} C(i) * C(n-1-i).

A tree of size ``n`` is drawn top-down in pre-order: its root is unary with probability
``U*C(n-1)/C(n)`` or binary with left size ``i`` with probability ``B*C(i)*C(n-1-i)/C(n)``; labels
are uniform given the shape. All trees of one size have the same number of nodes, so a whole batch
advances in lock-step through numpy arrays (a stack of pending sizes per tree) instead of a Python
recursion per tree.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .domains import Domain
from .formula import Formula


@lru_cache(maxsize=64)
def tree_counts(n_max: int, n_leaves: int, n_unary: int, n_binary: int) -> tuple[int, ...]:
    """Exact numbers of labelled trees of each size ``0..n_max`` (index 0 is unused, 0)."""
    c = [0] * (n_max + 1)
    if n_max >= 1:
        c[1] = n_leaves
    for n in range(2, n_max + 1):
        c[n] = n_unary * c[n - 1] + n_binary * sum(c[i] * c[n - 1 - i] for i in range(1, n - 1))
    return tuple(c)


@lru_cache(maxsize=64)
def _option_cdf(n_max: int, n_leaves: int, n_unary: int, n_binary: int) -> np.ndarray:
    """``cdf[s, j]``: cumulative probability of option ``j`` at a node of size ``s``.

    Option 0 is "unary", option ``j >= 1`` is "binary with a left subtree of size ``j``".
    Unused entries are 2.0 so that a uniform draw never selects them.
    """
    c = tree_counts(n_max, n_leaves, n_unary, n_binary)
    cdf = np.full((n_max + 1, n_max), 2.0)
    for s in range(2, n_max + 1):
        weights = [n_unary * c[s - 1]] + [n_binary * c[i] * c[s - 1 - i] for i in range(1, s - 1)]
        total = sum(weights)
        acc = 0
        for j, w in enumerate(weights):
            acc += w
            cdf[s, j] = acc / total
        cdf[s, len(weights) - 1] = 1.0
    return cdf


@dataclass
class TreeBatch:
    """A batch of trees in padded pre-order arrays.

    ``arity[i, t]`` is 0 (proposition), 1 or 2; ``label[i, t]`` indexes the domain's propositions,
    unary or binary operators according to the arity; ``left``/``right`` are child columns (0 when
    absent); ``n_nodes[i]`` the tree's size. Columns ``>= n_nodes[i]`` are padding.
    """

    arity: np.ndarray
    label: np.ndarray
    left: np.ndarray
    right: np.ndarray
    n_nodes: np.ndarray

    def __len__(self) -> int:
        return int(self.n_nodes.shape[0])

    def take(self, index: np.ndarray) -> TreeBatch:
        return TreeBatch(
            self.arity[index],
            self.label[index],
            self.left[index],
            self.right[index],
            self.n_nodes[index],
        )

    def pattern_keys(self, index: np.ndarray, n_props: int) -> list[bytes]:
        """A key per tree ``index[j]``, equal for two trees iff one is a renaming of the other.

        Propositions are renumbered in order of first occurrence (pre-order), so the key of
        ``b U (a U X b)`` is that of ``a U (b U X a)``. Every rejection reason of the hardness
        filter is invariant under renaming, which lets one rejected tree answer for all its
        renamings before any formula object, canonical form or automaton is built.
        """
        arity = self.arity[index].astype(np.int64)
        label = self.label[index].astype(np.int64)
        width = arity.shape[1]
        cols = np.arange(width)
        live = cols[None, :] < self.n_nodes[index, None]
        leaf = (arity == 0) & live
        # first pre-order column of each proposition (width if absent), then its rank
        hit = leaf[:, :, None] & (label[:, :, None] == np.arange(n_props))
        first = np.where(hit, cols[None, :, None], width).min(axis=1)  # (trees, props)
        rank = (first[:, None, :] < first[:, :, None]).sum(axis=2)
        renamed = np.where(leaf, np.take_along_axis(rank, np.where(leaf, label, 0), axis=1), label)
        codes = np.where(live, 1 + arity * 32 + renamed, 0).astype(np.uint8)
        return np.ascontiguousarray(codes).view(np.dtype((np.void, width))).ravel().tolist()

    @staticmethod
    def empty(count: int, width: int) -> TreeBatch:
        """``count`` all-padding trees of ``width`` columns, to be filled in."""
        small, wide = np.zeros((count, width), np.int8), np.zeros((count, width), np.int16)
        return TreeBatch(small, small.copy(), wide, wide.copy(), np.zeros(count, np.int16))

    def to_formula(self, i: int, domain: Domain) -> Formula:
        """Tree ``i`` as a :class:`Formula` (not canonicalised)."""
        arity, label, left, right = self.arity[i], self.label[i], self.left[i], self.right[i]

        def build(t: int) -> Formula:
            a, lab = int(arity[t]), int(label[t])
            if a == 0:
                return Formula("ap", (), domain.propositions[lab])
            if a == 1:
                return Formula(domain.unary_ops[lab], (build(int(left[t])),))
            return Formula(domain.binary_ops[lab], (build(int(left[t])), build(int(right[t]))))

        return build(0)


def subtree_sizes(tree: TreeBatch, i: int = 0) -> np.ndarray:
    """Number of elements under each column of tree ``i`` (itself included), pre-order."""
    n = int(tree.n_nodes[i])
    left, right = tree.left[i, :n].tolist(), tree.right[i, :n].tolist()
    size = [1] * n
    for t in range(n - 1, -1, -1):  # children come after their parent
        size[t] += (size[left[t]] if left[t] else 0) + (size[right[t]] if right[t] else 0)
    return np.array(size, dtype=np.int64)


def graft(base: TreeBatch, at: np.ndarray, subs: TreeBatch) -> TreeBatch:
    """Tree 0 of ``base`` with its subtree at pre-order column ``at[j]`` replaced by ``subs``'s
    tree ``j``, for every ``j``: what a subtree mutation makes, without building formulas.

    A subtree is a contiguous run of pre-order columns, so a mutant is the base's columns before
    it, the new subtree's (its child columns moved by ``at[j]``), then the base's columns after
    it, shifted by the change in size ``d``; a child column at or past the end of the replaced
    run moves by ``d`` too, and one pointing at ``at[j]`` now points at the new subtree's root.
    """
    at = np.asarray(at, dtype=np.int64)[:, None]
    n = int(base.n_nodes[0])
    removed = subtree_sizes(base)[at]
    added = subs.n_nodes.astype(np.int64)[:, None]
    shift = added - removed
    sizes = n + shift[:, 0]
    cols = np.arange(int(sizes.max()))[None, :]
    live = cols < sizes[:, None]
    inside = (cols >= at) & (cols < at + added)
    from_base = np.clip(np.where(cols >= at + added, cols - shift, cols), 0, n - 1)
    from_sub = np.clip(cols - at, 0, subs.arity.shape[1] - 1)
    rows = np.arange(len(at))[:, None]

    def column(name: str, child: bool) -> np.ndarray:
        b = getattr(base, name)[0, :n][from_base].astype(np.int64)
        s = getattr(subs, name)[rows, from_sub].astype(np.int64)
        if child:  # 0 means no child
            b = np.where(b >= at + removed, b + shift, b)
            s = np.where(s > 0, s + at, 0)
        return np.where(live, np.where(inside, s, b), 0)

    return TreeBatch(
        column("arity", False).astype(base.arity.dtype),
        column("label", False).astype(base.label.dtype),
        column("left", True).astype(base.left.dtype),
        column("right", True).astype(base.right.dtype),
        sizes.astype(base.n_nodes.dtype),
    )


def sample_shapes(n: int, count: int, domain: Domain, rng: np.random.Generator) -> TreeBatch:
    """``count`` uniform random trees of exactly ``n`` elements over ``domain``."""
    if n < 1:
        raise ValueError("tree size must be at least 1")
    return _sample(np.full(count, n, dtype=np.int64), n, domain, rng)


def sample_trees(sizes: np.ndarray, domain: Domain, rng: np.random.Generator) -> TreeBatch:
    """Uniform random trees with the given sizes (one per entry), padded to the largest size.

    The result, and the generator's state after it, are those of drawing each distinct size in
    increasing order with :func:`sample_shapes` (the historical one-pass-per-size loop, which
    every stored corpus was made with); all sizes just grow in one lock-step loop.
    """
    sizes = np.asarray(sizes, dtype=np.int64)
    width = int(sizes.max())
    if sizes.min() < 1:
        raise ValueError("tree size must be at least 1")
    return _sample(sizes, width, domain, rng)


def _sample(sizes: np.ndarray, width: int, domain: Domain, rng: np.random.Generator) -> TreeBatch:
    """Trees of ``sizes`` (all >= 1) in ``width`` columns; see :func:`sample_trees`.

    Trees are grown largest first (stable), so the trees still growing at column ``t`` are a
    prefix of that order and every step works on slices, not masks.
    """
    order = np.argsort(-sizes, kind="stable")
    desc = sizes[order]
    option_u, label_u = _uniform_draws(desc, width, rng)
    L, U, B = domain.k, len(domain.unary_ops), len(domain.binary_ops)
    arity, size = _grow(desc, option_u, _option_cdf(width, L, U, B))
    n_labels = np.choose(arity, [L, U, B])
    label = (label_u * n_labels).astype(np.int8)  # padding: draw 0, label 0
    cols = np.arange(width)
    left = np.where(arity > 0, cols + 1, 0)
    right = np.where(arity == 2, cols + 1 + size[:, 1:], 0)
    back = np.empty_like(order)
    back[order] = np.arange(len(order))
    return TreeBatch(
        arity[back],
        label[back],
        left[back].astype(np.int16),
        right[back].astype(np.int16),
        sizes.astype(np.int16),
    )


def _uniform_draws(desc: np.ndarray, width: int, rng: np.random.Generator):
    """The uniform draws of every tree: ``option_u[t, p]`` for node ``t`` of the tree at position
    ``p`` of ``desc`` (its shape), ``label_u[p, t]`` for that node's label; padding is 0.

    Why this layout: the historical sampler took, for each distinct size ``n`` in increasing
    order with ``c`` trees of it, ``rng.random((n, c))`` (node ``t`` of the ``j``-th such tree at
    ``[t, j]``) and then ``rng.random((c, n))`` for the labels. One ``rng.random`` of the total
    length yields the same numbers in the same order, and with ``desc`` sorted by decreasing size
    (ties in batch order) each size's trees are one block of columns (rows) to copy them into.
    """
    count = len(desc)
    n_values, first, counts = np.unique(desc, return_index=True, return_counts=True)
    flat = rng.random(int(2 * (n_values * counts).sum()))
    option_u = np.zeros((width, count))
    label_u = np.zeros((count, width))
    at = 0
    for n, p, c in zip(n_values.tolist(), first.tolist(), counts.tolist()):
        option_u[:n, p : p + c] = flat[at : at + n * c].reshape(n, c)
        label_u[p : p + c, :n] = flat[at + n * c : at + 2 * n * c].reshape(c, n)
        at += 2 * n * c
    return option_u, label_u


def _grow(desc: np.ndarray, option_u: np.ndarray, cdf: np.ndarray):
    """Arity of every node and size of the subtree rooted there, top-down in pre-order.

    Each tree keeps a stack of the sizes of the subtrees still to expand; the node at column
    ``t`` pops one and picks its option with draw ``option_u[t]``: unary, or binary with the
    left size the option's index. Pushes write every growing tree's stack slot and advance only
    the trees that push (a slot above a stack's top is never read before it is written), which
    spares boolean compaction. ``size`` has one extra column of zeros so that ``size[:, t + 1]``
    is defined for the last column.
    """
    width, count = option_u.shape
    depth = width + 1
    stack = np.zeros(count * depth, dtype=np.int64)  # tree p's stack at p * depth, flat
    stack[::depth] = desc
    sp = np.arange(count, dtype=np.int64) * depth + 1  # flat index of each stack's top + 1
    size = np.zeros((count, width + 1), dtype=np.int64)
    arity = np.zeros((count, width), dtype=np.int8)
    alive = np.searchsorted(-desc, -np.arange(width), side="left")  # trees with n > t
    for t in range(width):
        m = int(alive[t])
        top = sp[:m]
        top -= 1  # a view: pops every growing tree's stack
        s = stack[top]
        size[:m, t] = s
        # a node at column t spans at most width - t elements, so later options are 2.0 (unused)
        options = cdf[:, : max(1, width - t - 1)]
        opt = (option_u[t, :m, None] >= options[s]).sum(axis=1)
        grows = s > 1
        binary = grows & (opt > 0)
        arity[:m, t] = grows.view(np.int8) + binary.view(np.int8)
        # Push the right subtree first so that the left one is expanded next (pre-order).
        stack[top] = s - 1 - opt
        top += binary
        stack[top] = np.where(binary, opt, s - 1)
        top += grows
    return arity, size


def formulas_to_batch(formulas: list[Formula], domain: Domain) -> TreeBatch:
    """Pack formulas built from the domain's operators into a :class:`TreeBatch`.

    Raises ``KeyError`` for an operator or proposition outside the domain.
    """
    un = {op: i for i, op in enumerate(domain.unary_ops)}
    bi = {op: i for i, op in enumerate(domain.binary_ops)}
    props = {p: i for i, p in enumerate(domain.propositions)}
    width = max(f.size for f in formulas)
    count = len(formulas)
    out = TreeBatch.empty(count, width)
    for i, f in enumerate(formulas):
        nodes, left, right = f.preorder()
        out.n_nodes[i] = len(nodes)
        for t, n in enumerate(nodes):
            if n.is_ap:
                out.label[i, t] = props[n.name]
            elif len(n.children) == 1:
                out.arity[i, t], out.label[i, t] = 1, un[n.op]
                out.left[i, t] = left[t]
            else:
                out.arity[i, t], out.label[i, t] = 2, bi[n.op]
                out.left[i, t], out.right[i, t] = left[t], right[t]
    return out
