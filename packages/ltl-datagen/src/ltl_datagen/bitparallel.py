"""Bit-parallel LTLf evaluation of a whole batch of trees on a set of length-T traces.

This is the cheap rejection in front of Spot: about 99% of random trees are solved by a constant
sequence and are dropped here, exactly (it is LTLf semantics, not a heuristic), without building
an automaton.

Encoding: a sub-formula's truth along one trace is a ``T``-bit integer whose bit ``b`` is the
truth at position ``T-1-b`` (the last position is bit 0). With that order, "the next position" is
the next *lower* bit and every temporal operator becomes a few integer operations:

* weak ``X x``: ``(x << 1) | 1`` (at the last position weak next holds);
* ``x U y``: ``U_b = y_b | (x_b & U_{b-1})`` is exactly the carry recurrence of an addition with
  generate ``y`` and propagate ``x``. With ``A = x | y`` and ``B = y`` the carry out of bit ``b`` is
  bit ``b+1`` of ``(A + B) ^ A ^ B``, so ``U = ((A + B) ^ A ^ B) >> 1``;
* ``F x = true U x``, ``G x = !F !x``.

A trace is given by one ``T``-bit mask per proposition. The formula holds on the trace iff bit
``T-1`` (position 0) of the root is set.
"""

from __future__ import annotations

import numpy as np

from .domains import Domain
from .trees import TreeBatch

_DTYPE = np.uint32  # T <= 31 leaves room for the carry bit


def constant_traces(domain: Domain, horizon: int) -> np.ndarray:
    """Proposition masks of the ``2**k`` constant traces: shape ``(2**k, k)``."""
    full = (1 << horizon) - 1
    v = np.arange(1 << domain.k)[:, None]
    return np.where((v >> np.arange(domain.k)) & 1, full, 0).astype(_DTYPE)


def traces_to_masks(valuations: np.ndarray, k: int) -> np.ndarray:
    """Turn traces of valuations ``(R, T)`` into proposition masks ``(R, k)`` (bit order above)."""
    v = np.asarray(valuations, dtype=np.int64)
    horizon = v.shape[1]
    weights = (1 << (horizon - 1 - np.arange(horizon))).astype(np.int64)  # position i -> bit T-1-i
    bits = (v[:, :, None] >> np.arange(k)) & 1  # (R, T, k)
    return (bits * weights[None, :, None]).sum(axis=1).astype(_DTYPE)


def evaluate(batch: TreeBatch, masks: np.ndarray, horizon: int, domain: Domain) -> np.ndarray:
    """Truth of every tree on every trace at position 0: bool array ``(len(batch), R)``.

    Trees are visited largest first, so the trees alive at a pre-order column are a prefix of
    that order and padding columns cost nothing; each operator reads only its own children's
    rows. (Measured: about half the time of evaluating every column of every tree.)

    Traces travel packed: ``64 // (horizon + 1)`` of them per 64-bit word (4 at T = 15), each in
    a lane of ``horizon`` bits with one zero guard bit above it. Every rule stays exact per lane:
    ``&``, ``|`` and ``!`` (xor with the lane masks) are bitwise, ``X`` shifts a lane's top bit
    into its guard bit and masks it off, and the addition inside ``U`` carries at most into the
    guard bit (two ``horizon``-bit numbers sum below ``2**(horizon + 1)``), never into the next
    lane. So a word costs what a trace did, for a quarter of the rows.
    """
    if not 1 <= horizon <= 31:
        raise ValueError("bit-parallel evaluation supports horizons 1..31")
    n, width = batch.arity.shape
    r = masks.shape[0]
    lanes, lane_shift, full, ones = _lanes(horizon)
    words = -(-r // lanes)
    # trace j -> word j // lanes, lane j % lanes: (k, words) packed proposition masks
    padded = np.zeros((words * lanes, masks.shape[1]), dtype=np.uint64)
    padded[:r] = masks
    shifts = np.arange(lanes, dtype=np.uint64) * np.uint64(lane_shift)
    masks_t = np.ascontiguousarray(
        np.bitwise_or.reduce(padded.reshape(words, lanes, -1) << shifts[None, :, None], axis=1).T
    )
    one = np.uint64(1)
    order = np.argsort(-batch.n_nodes.astype(np.int64), kind="stable")
    # Node (tree j of the sorted order, column t) is row t * n + j of one flat value table, so
    # every read and write is a 1-D take/put of whole rows (much cheaper than 2-D fancy indexing).
    # The tree arrays are held column by column (``[t, j]``): a column's nodes are contiguous.
    base = np.arange(n, dtype=np.int64)
    arity_all = np.ascontiguousarray(batch.arity[order].T)
    label_all = np.ascontiguousarray(batch.label[order].T).astype(np.int64)
    left_all = batch.left[order].T.astype(np.int64, order="C") * n + base
    right_all = batch.right[order].T.astype(np.int64, order="C") * n + base
    val = np.zeros((width * n, words), dtype=np.uint64)
    un = {op: i for i, op in enumerate(domain.unary_ops)}
    bi = {op: i for i, op in enumerate(domain.binary_ops)}
    live = np.arange(width)[:, None] < batch.n_nodes[order][None, :]
    alive = live.sum(axis=1)  # trees with a node in each column: a prefix of the order
    col, tree = np.nonzero((arity_all == 0) & live)  # every proposition node, all at once
    val[col * n + tree] = masks_t[label_all[col, tree]]
    for t in range(width - 1, -1, -1):
        m = int(alive[t])
        if not m:
            continue
        arity = arity_all[t, :m]
        label = label_all[t, :m]
        out = val[t * n : t * n + m]
        unary_label = np.where(arity == 1, label, -1)
        for op, code in un.items():
            sel = np.flatnonzero(unary_label == code)
            if not sel.size:
                continue
            a = val.take(left_all[t, sel], axis=0)
            if op == "!":
                out[sel] = a ^ full
            elif op == "X":
                out[sel] = ((a << one) | ones) & full
            elif op == "F":
                out[sel] = _until(full, a, full)
            elif op == "G":
                out[sel] = _until(full, a ^ full, full) ^ full
            else:
                raise ValueError(f"no bit-parallel rule for {op!r}")
        binary_label = np.where(arity == 2, label, -1)
        for op, code in bi.items():
            sel = np.flatnonzero(binary_label == code)
            if not sel.size:
                continue
            a, b = val.take(left_all[t, sel], axis=0), val.take(right_all[t, sel], axis=0)
            if op == "&":
                out[sel] = a & b
            elif op == "|":
                out[sel] = a | b
            elif op == "U":
                out[sel] = _until(a, b, full)
            else:
                raise ValueError(f"no bit-parallel rule for {op!r}")
    # position 0 of trace (word w, lane l) is bit horizon - 1 of its lane
    tops = shifts + np.uint64(horizon - 1)
    bits = (val[:n, :, None] >> tops[None, None, :]) & one  # (n, words, lanes)
    result = np.empty((n, r), dtype=bool)
    result[order] = bits.reshape(n, words * lanes)[:, :r] != 0
    return result


def _lanes(horizon: int) -> tuple[int, int, np.uint64, np.uint64]:
    """``(lanes per word, lane width, every lane's value bits, every lane's lowest bit)``."""
    width = horizon + 1  # the value bits and one zero guard bit
    lanes = 64 // width
    lane_bits = (1 << horizon) - 1
    full = sum(lane_bits << (i * width) for i in range(lanes))
    ones = sum(1 << (i * width) for i in range(lanes))
    return lanes, width, np.uint64(full), np.uint64(ones)


def _until(x: np.ndarray, y: np.ndarray, full) -> np.ndarray:
    a = x | y
    return (((a + y) ^ a ^ y) >> np.uint64(1)) & full


def batch_constant_accepted(batch: TreeBatch, domain: Domain, horizon: int) -> np.ndarray:
    """Whether some constant sequence satisfies each tree: bool ``(len(batch),)``.

    All-false and all-true first, on the batch as it is: they are the same trace under any
    renaming of propositions, so they need no renumbering, and they satisfy about 94% of random
    Symbol trees (measured), which then cost nothing more. Only the rest go through
    :func:`_other_constants_accepted`.

    A small batch over few propositions (a mutant batch: 30 trees) is evaluated on all
    ``2**k`` constants in one pass instead: there the per-operation overhead of a second pass
    costs more than the traces it saves (Symbol, 30 trees: 2.6 -> 1.7 ms; 2,048 trees: 6.2 ->
    5.2 ms; 8,192: 12.8 -> 15.5 ms, so large batches keep the two passes).
    """
    if len(batch) <= _ONE_PASS_TREES and (1 << domain.k) <= _ONE_PASS_CONSTANTS:
        return evaluate(batch, constant_traces(domain, horizon), horizon, domain).any(axis=1)
    extremes = np.zeros((2, domain.k), dtype=_DTYPE)
    extremes[1] = (1 << horizon) - 1
    hit = evaluate(batch, extremes, horizon, domain).any(axis=1)
    rest = np.flatnonzero(~hit)
    if rest.size:
        hit[rest] = _other_constants_accepted(batch.take(rest), domain, horizon)
    return hit


def _other_constants_accepted(batch: TreeBatch, domain: Domain, horizon: int) -> np.ndarray:
    """Whether a constant sequence other than all-false and all-true satisfies each tree.

    Truth on a constant trace depends only on the tree's own propositions, so each tree's
    propositions are renumbered ``0..m-1`` and only the ``2**m_max`` constant traces over
    ``m_max`` (the most any tree of the batch uses) are evaluated: 32 instead of 512 for Craft
    training trees (at most 5 leaves), the same 32 for Symbol. Trees in chunks of bounded memory.
    """
    relabelled, m = _renumbered(batch, domain.k)
    small = Domain(domain.name, domain.propositions[:m], domain.unary_ops, domain.binary_ops)
    traces = constant_traces(small, horizon)
    hit = np.zeros(len(batch), dtype=bool)
    others = traces[1:-1]  # rows 0 and -1 are all-false and all-true
    if not len(others):
        return hit
    width = max(1, batch.arity.shape[1])
    chunk = max(1, _EVAL_BYTES // (4 * width * len(traces)))
    for lo in range(0, len(batch), chunk):
        part = np.arange(lo, min(lo + chunk, len(batch)))
        hit[part] = evaluate(relabelled.take(part), others, horizon, small).any(axis=1)
    return hit


def _renumbered(batch: TreeBatch, k: int) -> tuple[TreeBatch, int]:
    """``batch`` with each tree's propositions renumbered ``0..m-1`` in label order, and the
    largest ``m`` (at least 1); the other arrays are shared, not copied."""
    leaf = batch.arity == 0
    cols = np.arange(batch.arity.shape[1])[None, :] < batch.n_nodes[:, None]
    present = np.zeros((len(batch), k), dtype=bool)
    rows = np.nonzero(leaf & cols)
    present[rows[0], batch.label[rows].astype(np.int64)] = True
    rank = np.cumsum(present, axis=1) - 1
    m = int(present.sum(axis=1).max(initial=0))
    # operator labels are masked before indexing: a domain may have more operators than letters
    as_letter = np.where(leaf, batch.label, 0).astype(np.int64)
    label = np.where(leaf, rank[np.arange(len(batch))[:, None], as_letter], batch.label)
    label = label.astype(np.int8)
    return TreeBatch(batch.arity, label, batch.left, batch.right, batch.n_nodes), max(m, 1)


#: Bytes of truth values one evaluation of the constant check holds at once (trees are chunked).
_EVAL_BYTES = 64 << 20
#: Up to this many trees over at most this many constant traces, :func:`batch_constant_accepted`
#: evaluates every constant in one pass (measured crossover between 2,048 and 8,192 Symbol trees).
_ONE_PASS_TREES = 2048
_ONE_PASS_CONSTANTS = 64
