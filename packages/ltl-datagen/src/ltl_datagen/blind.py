"""Formula-blind traces: how much of a corpus one fixed trace solves, searched and capped.

A deterministic agent that ignores the formula emits one trace whatever it is asked, so the
largest share of a split that a single trace satisfies is what a "no language" agent can score.
DESIGN.md section 3 caps it (15% of any Symbol split). Two tools live here:

* the **probes**: every two-piece trace ``u^i v^(T-i)`` (``1 <= i <= T``; ``i = T`` is the
  constant ``u^T``), 32 x 32 x 15 traces for Symbol at T = 15. They are evaluated for many
  formulas at once without running a trace per formula: the state after ``u^i`` and the state after
  holding ``v`` for ``m`` steps from any state are two small tables, and each probe's final state is
  one lookup in them (:func:`probe_solved`).
* the **search** (:func:`blind_bound`): every probe, then hill climbing from the best ones (change
  one letter while that solves more formulas; every one-letter neighbour is scored with one gather,
  from prefix and suffix state tables). A search, so a lower bound on the true maximum; the
  generator's cap (:class:`ProbeCap`) keeps every probe under a share of its split, and the search
  reports how far a cleverer trace gets beyond the probes.

All DFAs of a batch are stacked into one table over the *domain's* valuations (``G[s, v]``, global
state ids), so nothing loops over formulas in Python.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .automaton import DFA
from .counting import sample_accepted
from .domains import Domain

#: Probe evaluations (formulas x probes) per chunk: bounds the working memory to ~100 MB.
_CHUNK_CELLS = 1 << 24
#: Above this many valuations (Craft: 512) the probes are a seeded sample of (u, v) pairs, each with
#: every split point i: all 512 x 512 x 15 probes would cost 4M lookups per formula.
MAX_EXHAUSTIVE_VALUATIONS = 64
SAMPLED_PAIRS = 4096


@dataclass(frozen=True)
class DFAStack:
    """Many DFAs in one table over domain valuations: ``table[s, v]`` with global state ids.

    ``start[f]`` is formula ``f``'s initial state and ``accepting[s]`` whether state ``s``
    accepts; a formula's states are contiguous (``start[f] .. start[f] + n_f - 1``).
    """

    table: np.ndarray  # (S, V) int32
    start: np.ndarray  # (F,) int64
    accepting: np.ndarray  # (S,) bool

    @property
    def n_formulas(self) -> int:
        return int(self.start.size)

    @property
    def n_valuations(self) -> int:
        return int(self.table.shape[1])


def stack_dfas(
    dfas: Sequence[tuple[Sequence[str], np.ndarray, np.ndarray]], domain: Domain
) -> DFAStack:
    """Stack ``(propositions, table, accepting)`` triples (a :class:`~.automaton.DFA`'s fields,
    or a corpus row's ``dfa_*`` columns) into one :class:`DFAStack` over ``domain``."""
    valuations = np.arange(1 << domain.k, dtype=np.int64)
    tables, accepting, start = [], [], []
    offset = 0
    for props, table, acc in dfas:
        local = np.zeros(valuations.shape, dtype=np.int64)
        for i, p in enumerate(props):
            local |= ((valuations >> domain.index(p)) & 1) << i
        t = np.asarray(table, dtype=np.int64).reshape(len(acc), -1)
        tables.append(t[:, local] + offset)
        accepting.append(np.asarray(acc, dtype=bool))
        start.append(offset)
        offset += len(acc)
    if not tables:
        return DFAStack(
            np.zeros((0, valuations.size), np.int32), np.zeros(0, np.int64), np.zeros(0, bool)
        )
    return DFAStack(
        np.concatenate(tables).astype(np.int32),
        np.asarray(start, dtype=np.int64),
        np.concatenate(accepting),
    )


def stack_rows(rows: Sequence[dict], domain: Domain) -> DFAStack:
    """:func:`stack_dfas` of corpus rows (dicts with ``dfa_props/dfa_table/dfa_accepting``)."""
    return stack_dfas(
        [(r["dfa_props"], r["dfa_table"], r["dfa_accepting"]) for r in rows], domain
    )


@dataclass(frozen=True)
class Probes:
    """The two-piece probe traces ``u^i v^(T-i)``: pairs ``(u, v)`` times split points ``i``.

    Probe ``p`` is pair ``p // T`` at split point ``i = p % T + 1``.
    """

    first: np.ndarray  # (P,) valuation u of each pair
    then: np.ndarray  # (P,) valuation v of each pair
    horizon: int

    @property
    def size(self) -> int:
        return int(self.first.size) * self.horizon

    def traces(self, index: np.ndarray | None = None) -> np.ndarray:
        """The probes (all, or those at ``index``) as ``(n, T)`` traces of domain valuations."""
        idx = np.arange(self.size) if index is None else np.asarray(index, dtype=np.int64)
        pair, i = np.divmod(idx, self.horizon)
        t = np.arange(self.horizon)
        return np.where(t[None, :] <= i[:, None], self.first[pair, None], self.then[pair, None])


def make_probes(domain: Domain, horizon: int, seed: int = 0) -> Probes:
    """Every ``(u, v)`` pair for Symbol; for wider alphabets a seeded sample including constants."""
    n = 1 << domain.k
    if n <= MAX_EXHAUSTIVE_VALUATIONS:
        first, then = np.divmod(np.arange(n * n, dtype=np.int64), n)
    else:
        rng = np.random.default_rng(seed)
        first, then = rng.integers(0, n, (2, SAMPLED_PAIRS))
        first[:n] = then[:n] = np.arange(n)  # every constant sequence is a probe
    return Probes(first, then, horizon)


def probe_solved(stack: DFAStack, probes: Probes) -> np.ndarray:
    """``(F, probes.size)`` bool: whether formula ``f`` accepts probe ``p``."""
    out = np.zeros((stack.n_formulas, probes.size), dtype=bool)
    for rows in _chunks(stack.n_formulas, probes):
        out[rows] = _probe_chunk(stack, probes, rows)
    return out


def _chunks(n: int, probes: Probes) -> list[slice]:
    step = max(1, _CHUNK_CELLS // probes.size)
    return [slice(lo, min(lo + step, n)) for lo in range(0, n, step)]


def _probe_chunk(stack: DFAStack, probes: Probes, rows: slice) -> np.ndarray:
    """``probe_solved`` for the formulas in ``rows``.

    The state after ``u^i`` depends on ``u`` alone and whether holding ``v`` for ``m`` steps ends
    accepting on ``v`` alone, so both tables are built per distinct valuation (32 for Symbol),
    not per pair (1,024), and each probe is one lookup in the second table at the state the
    first gives. Where the pairs are every ``(u, v)`` in order (Symbol), the lookup reads whole
    rows: one contiguous gather of ``n_valuations`` booleans per (formula, u, split point).
    """
    T = probes.horizon
    start = stack.start[rows]
    # Only the states of these formulas are needed: re-base them to a compact range.
    lo = int(start[0])
    hi = int(stack.start[rows.stop]) if rows.stop < stack.n_formulas else stack.table.shape[0]
    table = stack.table[lo:hi].astype(np.int64) - lo
    acc = stack.accepting[lo:hi]
    n_states = table.shape[0]
    us, u_of = np.unique(probes.first, return_inverse=True)
    vs, v_of = np.unique(probes.then, return_inverse=True)
    # prefix[f, u, k]: state of formula f after u^(k+1).
    prefix = np.empty((start.size, us.size, T), dtype=np.int64)
    state = np.broadcast_to((start - lo)[:, None], (start.size, us.size))
    for k in range(T):
        state = table[state, us[None, :]]
        prefix[:, :, k] = state
    # ends[s, k, v]: holding v for the T - (k+1) steps after split point k+1, from s, accepts.
    ends = np.empty((n_states, T, vs.size), dtype=bool)
    state = np.broadcast_to(np.arange(n_states)[:, None], (n_states, vs.size))
    for m in range(T):
        ends[:, T - 1 - m, :] = acc[state]
        state = table[state, vs[None, :]]
    at = prefix * T + np.arange(T)  # row of ends.reshape(-1, vs.size) for (state, k)
    full = us.size * vs.size == probes.first.size and np.array_equal(
        u_of * vs.size + v_of, np.arange(probes.first.size)
    )
    if full:  # (f, u, k, v) rows, laid out as probes: pair (u, v) then k
        solved = ends.reshape(-1, vs.size)[at].transpose(0, 1, 3, 2)
    else:
        solved = ends.reshape(-1)[at[:, u_of, :] * vs.size + v_of[None, :, None]]
    return solved.reshape(start.size, -1)


def traces_solved(stack: DFAStack, traces: np.ndarray) -> np.ndarray:
    """How many formulas accept each trace (``(R, T)`` domain valuations) -> ``(R,)``."""
    state = np.broadcast_to(stack.start[None, :], (len(traces), stack.n_formulas))
    for t in range(traces.shape[1]):
        state = stack.table[state, traces[:, t, None]]
    return stack.accepting[state].sum(axis=1)


def _hill_climb(stack: DFAStack, trace: np.ndarray, solved: int) -> tuple[np.ndarray, int]:
    """Change one letter at a time while some change solves more formulas.

    Every neighbour (T x V of them) is scored at once: the state before position t (prefix) and the
    map "state at t+1 -> final state" (suffix, over all global states) are tables, so a
    neighbour's final state is ``suffix[t][table[prefix[t], v]]``.
    """
    T, V = len(trace), stack.n_valuations
    S = stack.table.shape[0]
    while True:
        prefix = np.empty((T, stack.n_formulas), dtype=np.int64)
        state = stack.start
        for t in range(T):
            prefix[t] = state
            state = stack.table[state, trace[t]]
        suffix = np.empty((T, S), dtype=np.int64)
        suffix[T - 1] = np.arange(S)
        for t in range(T - 2, -1, -1):
            suffix[t] = suffix[t + 1][stack.table[:, trace[t + 1]]]
        after = stack.table[prefix]  # (T, F, V): state after letter v at position t
        final = np.take_along_axis(suffix[:, :, None], after.reshape(T, -1, 1), axis=1)
        hits = stack.accepting[final.reshape(T, -1, V)].sum(axis=1)  # (T, V)
        t, v = np.unravel_index(int(hits.argmax()), hits.shape)
        if hits[t, v] <= solved:
            return trace, solved
        trace = trace.copy()
        trace[t] = v
        solved = int(hits[t, v])


@dataclass(frozen=True)
class BlindBound:
    """The best formula-blind trace found for a set of formulas and what it solves."""

    share: float
    solved: int
    trace: list[int]
    probe_share: float  # the best probe alone, before hill climbing
    probes: int
    method: str

    def to_dict(self) -> dict:
        return {
            "share": self.share,
            "solved": self.solved,
            "trace": self.trace,
            "probe_share": self.probe_share,
            "probes": self.probes,
            "method": self.method,
        }


def blind_bound(
    stack: DFAStack,
    domain: Domain,
    horizon: int,
    *,
    extra: np.ndarray | None = None,
    starts: int = 3,
    seed: int = 0,
) -> BlindBound:
    """Search for the trace that solves most of the stacked formulas (see module docstring).

    ``extra`` traces (``(R, T)`` domain valuations, e.g. accepted traces sampled from the
    formulas themselves) compete with the probes for the hill-climbing starts.
    """
    probes = make_probes(domain, horizon, seed)
    n_extra = 0 if extra is None else len(extra)
    method = (
        f"all {probes.size:,} two-piece traces u^i v^(T-i)"
        if probes.first.size == (1 << domain.k) ** 2
        else f"{probes.size:,} two-piece traces u^i v^(T-i) over {probes.first.size:,} sampled "
        "(u, v) pairs"
    ) + (f" and {n_extra:,} sampled accepted traces" if n_extra else "")
    method += f", then hill climbing from the best {starts}"
    n = stack.n_formulas
    if n == 0:
        return BlindBound(0.0, 0, [0] * horizon, 0.0, probes.size + n_extra, method)
    hits = np.zeros(probes.size, dtype=np.int64)
    for rows in _chunks(n, probes):
        hits += _probe_chunk(stack, probes, rows).sum(axis=0)
    best_probe = int(hits.max())
    candidates = [(int(h), i) for i, h in enumerate(hits)]
    if n_extra:
        extra_hits = traces_solved(stack, np.asarray(extra, dtype=np.int64))
        candidates += [(int(h), probes.size + i) for i, h in enumerate(extra_hits)]
    candidates.sort(key=lambda c: (-c[0], c[1]))
    trace_of = lambda i: probes.traces([i])[0] if i < probes.size else extra[i - probes.size]
    best, best_trace = candidates[0][0], trace_of(candidates[0][1])
    for solved, i in candidates[:starts]:
        trace, solved = _hill_climb(stack, np.asarray(trace_of(i), dtype=np.int64), solved)
        if solved > best:
            best_trace, best = trace, solved
    return BlindBound(
        best / n, best, [int(v) for v in best_trace], best_probe / n, probes.size + n_extra, method
    )


#: Formulas of a split that each give :data:`SAMPLED_PER_FORMULA` uniformly drawn accepted
#: traces to the search (a trace one formula accepts is a natural candidate for many).
SAMPLED_FORMULAS = 500
SAMPLED_PER_FORMULA = 2


def split_bound(
    dfas: Sequence[DFA],
    domain: Domain,
    horizon: int,
    seed: int = 0,
    sampled_formulas: int = SAMPLED_FORMULAS,
) -> BlindBound:
    """The bound ``ltl-datagen stats`` prints and ``make`` stores for one split's DFAs: every
    probe plus accepted traces sampled from ``sampled_formulas`` of the formulas, then hill
    climbing (a pure function of the DFAs, their order and ``seed``)."""
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(dfas), size=min(sampled_formulas, len(dfas)), replace=False)
    sampled = [
        sample_accepted(
            dfas[int(j)], horizon, domain, SAMPLED_PER_FORMULA, int(rng.integers(2**63))
        )
        for j in np.sort(chosen)
    ]
    extra = np.concatenate(sampled) if sampled else None
    stack = stack_dfas([(d.propositions, d.table, d.accepting) for d in dfas], domain)
    return blind_bound(stack, domain, horizon, extra=extra, seed=seed)


#: A cap never refuses a probe its first 10 formulas: at 10% of a 50-formula split (5 per probe)
#: filling test-1-10 took 14 times the candidates of an uncapped run (measured), and a split of
#: 10 would allow one formula per probe. Splits of 100 and more get exactly their share.
MIN_CAP_FORMULAS = 10


class ProbeCap:
    """Keeps every probe trace under ``share`` of a split while the split is filled.

    The generator asks :meth:`admit` for each accepted formula (or diversity pair) in its
    deterministic order; a group is refused if, with it, some probe would solve more than
    ``max(floor(share * target), MIN_CAP_FORMULAS)`` formulas of the split. The final split
    therefore has no probe above the cap, and the decision depends only on the order, never on
    workers.
    """

    def __init__(self, share: float, target: int, domain: Domain, horizon: int) -> None:
        self.share = share
        self.limit = max(int(np.floor(share * target + 1e-9)), MIN_CAP_FORMULAS)
        self.domain = domain
        self.probes = make_probes(domain, horizon)
        self.hits = np.zeros(self.probes.size, dtype=np.int64)

    def solved(self, rows: Sequence[dict]) -> np.ndarray:
        """Probe vectors of corpus rows (batched: one call per task's items)."""
        return probe_solved(stack_rows(rows, self.domain), self.probes)

    def saturated(self) -> np.ndarray:
        """Indices of the probes that no further formula may accept."""
        return np.flatnonzero(self.hits >= self.limit)

    def admit(self, solved: np.ndarray) -> bool:
        """Add a group (``(n, probes)`` bool rows) if no probe then exceeds the cap."""
        add = solved.sum(axis=0)
        if (self.hits + add)[add > 0].max(initial=0) > self.limit:
            return False
        self.hits += add
        return True
