"""Diversity by subtree mutation (paper section IV-A, DESIGN.md section 3).

From an accepted formula A, replace a uniformly chosen subtree with a new uniform random tree
(sized so that B stays inside the split's size range), giving B. B must pass the same hardness
filter; then ``samples`` accepted traces of A are drawn *exactly uniformly* (from the DP counts)
and B is rejected if it accepts more than ``max_overlap`` of them. Up to ``tries`` mutants are
drawn; if none qualifies the caller restarts from a new A.

The authors' code resampled tokens instead of subtrees and sampled A's traces by a biased random
walk (original-code.md section 2.5); neither is copied.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from .bitparallel import batch_constant_accepted, evaluate, traces_to_masks
from .counting import sample_accepted
from .domains import Domain
from .formula import Formula
from .hardness import HardnessConfig, Verdict, judge, judged_by, sampled_too_easy
from .trees import TreeBatch, formulas_to_batch, graft, sample_trees, subtree_sizes


@dataclass(frozen=True)
class DiversityConfig:
    """Knobs of the diversity step; written into the corpus metadata."""

    samples: int = 100
    max_overlap: float = 0.1
    tries: int = 30

    def to_dict(self) -> dict:
        return asdict(self)


def replace_subtree(formula: Formula, index: int, new: Formula) -> Formula:
    """``formula`` with its pre-order node ``index`` replaced by ``new``."""
    if index == 0:
        return new
    offset = 1
    kids = list(formula.children)
    for j, child in enumerate(kids):
        size = child.size
        if index < offset + size:
            kids[j] = replace_subtree(child, index - offset, new)
            return Formula(formula.op, tuple(kids), formula.name)
        offset += size
    raise IndexError(f"node {index} is outside a formula of size {formula.size}")


class MutantBatch(Sequence[Formula]):
    """Mutants held as a tree batch; a :class:`Formula` is built only for a mutant that is read
    (most are dropped by the bit-parallel filters first)."""

    def __init__(self, batch: TreeBatch, domain: Domain) -> None:
        self.batch, self.domain = batch, domain

    def __len__(self) -> int:
        return len(self.batch)

    def __getitem__(self, j):  # type: ignore[override]
        if isinstance(j, slice):
            return [self[k] for k in range(*j.indices(len(self)))]
        if not -len(self) <= j < len(self):
            raise IndexError(j)
        return self.batch.to_formula(int(j) % len(self), self.domain)


def random_mutants(
    formula: Formula,
    count: int,
    size_range: tuple[int, int],
    domain: Domain,
    rng: np.random.Generator,
) -> Sequence[Formula]:
    """``count`` raw (not canonicalised) mutants whose sizes stay within ``size_range``.

    A formula over the domain's operators is mutated in tree arrays (:func:`.trees.graft`, a
    :class:`MutantBatch`); others through :func:`replace_subtree`. Both make the same draws and
    the same mutants.
    """
    lo, hi = size_range
    batched = formula.operators() <= set(domain.unary_ops) | set(domain.binary_ops)
    base = formulas_to_batch([formula], domain) if batched else None
    if base is not None:
        below = subtree_sizes(base).tolist()
    else:
        below = [node.size for node in formula.walk()]
    n = len(below)
    picks, sizes = [], []
    for _ in range(count):
        i = int(rng.integers(n))
        rest = n - below[i]
        s_lo, s_hi = max(1, lo - rest), hi - rest
        if s_hi < s_lo:  # the formula itself is outside the range; mutate the whole tree
            i, s_lo, s_hi = 0, lo, hi
        picks.append(i)
        sizes.append(int(rng.integers(s_lo, s_hi + 1)))
    subs = sample_trees(np.array(sizes), domain, rng)
    if base is not None:
        return MutantBatch(graft(base, np.array(picks), subs), domain)
    return [replace_subtree(formula, i, subs.to_formula(j, domain)) for j, i in enumerate(picks)]


def overlap(a: Verdict, b: Verdict, domain: Domain, samples: int, seed: int) -> float:
    """Share of ``samples`` uniform accepted traces of A that B also accepts."""
    return share_accepted(b, accepted_traces(a, domain, samples, seed), domain)


def accepted_traces(a: Verdict, domain: Domain, samples: int, seed: int) -> np.ndarray:
    """``samples`` uniform accepted traces of A (domain valuations), a pure function of ``seed``."""
    horizon = len(a.rows) - 1 if a.rows else 0
    return sample_accepted(a.dfa, horizon, domain, samples, seed, rows=a.rows)


def share_accepted(b: Verdict, traces: np.ndarray, domain: Domain) -> float:
    """Share of ``traces`` (domain valuations) that B accepts."""
    final = b.dfa.run(b.dfa.local_valuations(traces, domain))
    return float(b.dfa.accepting[final].mean())


def find_partner(
    a: Verdict,
    size_range: tuple[int, int],
    domain: Domain,
    hardness: HardnessConfig,
    diversity: DiversityConfig,
    rng: np.random.Generator,
    seen: set[str],
    stats: dict[str, int],
) -> Verdict | None:
    """A mutant B of A that is hard and diverse, or None after ``diversity.tries`` mutants."""
    raw = random_mutants(a.formula, diversity.tries, size_range, domain, rng)
    keep = np.ones(len(raw), dtype=bool)
    ops = set(domain.unary_ops) | set(domain.binary_ops)
    # Mutants of a formula built from the domain's operators can be pre-filtered in batch.
    batched = a.formula.operators() <= ops
    if isinstance(raw, MutantBatch):
        batch = raw.batch
    else:
        batch = formulas_to_batch(list(raw), domain) if batched else None
    if batched and hardness.reject_constant:
        keep = ~batch_constant_accepted(batch, domain, hardness.horizon)
    trace_seed = int(rng.integers(2**63))
    # A's traces depend on trace_seed alone (not on rng), so one draw, made when the first mutant
    # gets this far, serves every mutant of this call with the very traces each would have drawn.
    # Where the mutants are a tree batch, the diversity test runs first, on all survivors of the
    # constant filter at once (bit-parallel, exact LTLf on the raw trees), so a mutant that
    # accepts too many of A's traces costs no automaton; the mutant returned is the same first
    # one to pass every test.
    traces: np.ndarray | None = None
    if batched and keep.any():
        traces = accepted_traces(a, domain, diversity.samples, trace_seed)
        idx = np.flatnonzero(keep)
        masks = traces_to_masks(traces, domain.k)
        share = evaluate(batch.take(idx), masks, hardness.horizon, domain).mean(axis=1)
        similar = idx[share > diversity.max_overlap]
        if similar.size:
            keep[similar] = False
            stats["not_diverse"] = stats.get("not_diverse", 0) + int(similar.size)
    stats["mutants"] = stats.get("mutants", 0) + len(raw)
    lo, hi = size_range
    a_canon = str(a.formula)
    survivors = np.flatnonzero(keep)
    easy = np.zeros(len(raw), dtype=bool)
    if batched and survivors.size:
        easy[survivors] = sampled_too_easy(batch.take(survivors), domain, hardness)
    for j in survivors.tolist():
        f_raw = raw[j]
        b, canon = f_raw.canonical_pair()  # printed canonical tree = canonical string
        if canon == a_canon or canon in seen or not lo <= b.size <= hi:
            continue
        vb = judge(b, domain, hardness, constant_checked=batched and hardness.reject_constant,
                   text=canon, sampled_easy=bool(easy[j]))
        counter = judged_by(vb)
        stats[counter] = stats.get(counter, 0) + 1
        if not vb.accepted:
            continue
        if traces is None:
            traces = accepted_traces(a, domain, diversity.samples, trace_seed)
        if share_accepted(vb, traces, domain) > diversity.max_overlap:
            stats["not_diverse"] = stats.get("not_diverse", 0) + 1
            continue
        return vb
    return None
