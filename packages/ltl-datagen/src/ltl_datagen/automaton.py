"""LTLf -> deterministic, complete, minimal DFA, through Spot.

Spot gives the LTLf semantics (``spot.from_ltlf``, then a Büchi translation at the cheapest
optimisation level); we read the finite-word automaton off the Büchi automaton (see
:func:`_spot_to_dfa` for why not ``spot.to_finite``). It may be non-deterministic, incomplete and
non-minimal, so we determinise (subset construction), complete (a rejecting sink) and minimise
(Moore partition refinement) ourselves, then number states in breadth-first order from the initial
state. Two equivalent formulas over the same propositions therefore get identical tables.

A DFA reads *local* valuations: bit ``i`` is ``propositions[i]``, the formula's own propositions
only (DESIGN.md section 5: a table's width depends on the propositions its formula mentions, never
on the whole alphabet). :meth:`DFA.local_valuations` maps a domain's valuations onto them.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .domains import Domain
from .errors import AutomatonTooLarge, LtlDatagenError
from .formula import Formula, parse

#: Memory caps of one compilation; past one, :class:`AutomatonTooLarge` is raised before the
#: structure is allocated (a generator then rejects the candidate, a user gets a one-line error).
#: The caps sit far above anything the default corpora need (their largest minimal DFAs have a
#: few dozen states): the Büchi automaton's post-end reachability matrix is states^2...
MAX_NBA_STATES = 1 << 12
#: ...the subset construction's states (each a row of letters)...
MAX_DFA_SUBSETS = 1 << 16
#: ...and the edge conditions evaluated on every valuation (one byte per valuation each).
MAX_MASK_BYTES = 1 << 29


@dataclass(frozen=True, eq=False)
class DFA:
    """A complete DFA over the valuations of ``propositions``; state 0 is initial.

    ``table[s, v]`` is the successor of state ``s`` on local valuation ``v``.
    """

    propositions: tuple[str, ...]
    table: np.ndarray
    accepting: np.ndarray
    _dead: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        table = np.ascontiguousarray(self.table, dtype=np.int32)
        accepting = np.ascontiguousarray(self.accepting, dtype=bool)
        if table.ndim != 2 or table.shape[1] != 1 << len(self.propositions):
            raise LtlDatagenError(
                f"DFA table has shape {table.shape}, "
                f"expected (states, {1 << len(self.propositions)})"
            )
        if accepting.shape != (table.shape[0],):
            raise LtlDatagenError("DFA accepting mask does not match the number of states")
        if table.size and (table.min() < 0 or table.max() >= table.shape[0]):
            raise LtlDatagenError("DFA table refers to a state that does not exist")
        table.setflags(write=False)
        accepting.setflags(write=False)
        object.__setattr__(self, "table", table)
        object.__setattr__(self, "accepting", accepting)

    @property
    def n_states(self) -> int:
        return int(self.table.shape[0])

    @property
    def dead(self) -> np.ndarray:
        """States from which no accepting state is reachable (entering one is a violation).

        Computed on first use: corpus generation builds tens of thousands of DFAs per worker to
        reject them, and never asks.
        """
        if self._dead is None:
            dead = _dead_states(self.table, self.accepting)
            dead.setflags(write=False)
            object.__setattr__(self, "_dead", dead)
        return self._dead  # type: ignore[return-value]

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, DFA)
            and self.propositions == other.propositions
            and np.array_equal(self.table, other.table)
            and np.array_equal(self.accepting, other.accepting)
        )

    def __hash__(self) -> int:
        return hash((self.propositions, self.table.tobytes(), self.accepting.tobytes()))

    # ------------------------------------------------------------------ valuations
    def gather_bits(self, alphabet: Sequence[str]) -> np.ndarray:
        """For each local proposition, its bit position in valuations over ``alphabet``."""
        return gather_bits(self.propositions, alphabet)

    def local_valuations(
        self, valuations: np.ndarray, alphabet: Sequence[str] | Domain
    ) -> np.ndarray:
        """Map valuations over ``alphabet`` (ints, any shape) to this DFA's local valuations."""
        names = alphabet.propositions if isinstance(alphabet, Domain) else alphabet
        bits = self.gather_bits(names)
        v = np.asarray(valuations, dtype=np.int64)
        out = np.zeros(v.shape, dtype=np.int64)
        for i, b in enumerate(bits):
            out |= ((v >> b) & 1) << i
        return out

    def encode(self, valuation: Iterable[str]) -> int:
        """The local valuation (int) in which exactly the given propositions hold."""
        true = set(valuation)
        return sum(1 << i for i, p in enumerate(self.propositions) if p in true)

    # ------------------------------------------------------------------ running
    def run(self, local_trace: np.ndarray) -> np.ndarray:
        """Final states after reading traces of local valuations: ``(..., T)`` -> ``(...)``."""
        trace = np.asarray(local_trace, dtype=np.int64)
        state = np.zeros(trace.shape[:-1], dtype=np.int64)
        for t in range(trace.shape[-1]):
            state = self.table[state, trace[..., t]]
        return state

    def accepts(self, trace: Sequence[Iterable[str]]) -> bool:
        """Whether a non-empty trace of proposition sets is accepted."""
        if len(trace) == 0:
            raise ValueError("LTLf traces are non-empty")
        state = 0
        for valuation in trace:
            state = int(self.table[state, self.encode(valuation)])
        return bool(self.accepting[state])


def gather_bits(propositions: Sequence[str], alphabet: Sequence[str]) -> np.ndarray:
    """For each of ``propositions``, its bit position in valuations over ``alphabet``."""
    missing = [p for p in propositions if p not in alphabet]
    if missing:
        raise LtlDatagenError(f"propositions {missing} are not in the alphabet {list(alphabet)}")
    return np.array([list(alphabet).index(p) for p in propositions], dtype=np.int64)


def _dead_states(table: np.ndarray, accepting: np.ndarray) -> np.ndarray:
    live = accepting.copy()
    while True:
        grown = live | live[table].any(axis=1)
        if np.array_equal(grown, live):
            return ~live
        live = grown


#: Tables of at most this many (state, letter) entries are minimised and subset-constructed in
#: plain Python, larger ones in numpy. Why two: numpy's per-call cost dominates on the small
#: automata of Symbol corpora (measured: 1,500 random Symbol formulas, 4.1 s in Python, 6.2 s in
#: numpy), while Craft's closer-until automata (hundreds of letters, thousands of subsets) spent
#: 77% of a test-16-20 task in the Python subset construction. Both give the same canonical DFA
#: (tests compare them); only speed depends on the choice.
PYTHON_LIMIT = 4096


def minimize(table: np.ndarray, accepting: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimal complete DFA of the part reachable from state 0, states in BFS order.

    The numbering is canonical: equal languages give equal tables whatever the input numbering.
    Moore refinement: states are split by (own class, classes of all successors) until no class
    splits; then the classes are numbered breadth first from the initial one, successors in
    letter order.
    """
    table = np.asarray(table)
    if table.size <= PYTHON_LIMIT:
        return _minimize_python(table, accepting)
    return _minimize_numpy(table, accepting)


def _bfs(rows: list[list[int]], start: int) -> list[int]:
    """States reachable from ``start``, in breadth-first order (successors by valuation)."""
    order, seen = [start], {start}
    for s in order:
        for d in rows[s]:
            if d not in seen:
                seen.add(d)
                order.append(d)
    return order


def _minimize_python(table: np.ndarray, accepting: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rows = table.astype(np.int64).tolist()
    order = _bfs(rows, 0)
    cls = {s: int(bool(accepting[s])) for s in order}
    count = len(set(cls.values()))
    while True:
        ids: dict[tuple[int, ...], int] = {}
        cls = {s: ids.setdefault((cls[s], *[cls[d] for d in rows[s]]), len(ids)) for s in order}
        if len(ids) == count:
            break
        count = len(ids)
    rep: dict[int, int] = {}
    for s in order:
        rep.setdefault(cls[s], s)
    quotient = {c: [cls[d] for d in rows[s]] for c, s in rep.items()}
    final = _bfs(quotient, cls[0])  # type: ignore[arg-type]
    number = {c: i for i, c in enumerate(final)}
    new_table = np.array([[number[d] for d in quotient[c]] for c in final], dtype=np.int32)
    new_acc = np.array([bool(accepting[rep[c]]) for c in final], dtype=bool)
    return new_table, new_acc


def _reachable(table: np.ndarray, start: int) -> np.ndarray:
    """States reachable from ``start`` (sorted), by whole breadth-first layers."""
    seen = np.zeros(table.shape[0], dtype=bool)
    seen[start] = True
    frontier = np.array([start])
    while frontier.size:
        nxt = np.unique(table[frontier])
        frontier = nxt[~seen[nxt]]
        seen[frontier] = True
    return np.flatnonzero(seen)


#: Fixed odd multipliers of the row hash of :func:`_unique_rows` (any values work: equal rows
#: always hash equal, and a collision is detected and resolved exactly).
_HASH_MULT = (np.random.default_rng(20201025).integers(0, 2**63, 1 << 16, dtype=np.uint64)
              * np.uint64(2) + np.uint64(1))


def _unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(first, inverse)``: the index of the first occurrence of each distinct row and every
    row's class, exactly. Why not ``np.unique(axis=0)``: it sorts the rows as byte strings, which
    took most of a Craft subset construction. Rows are hashed to one uint64, grouped by one
    integer sort, and each row is compared with its group's first row; a hash collision falls
    back to sorting the rows themselves."""
    rows = np.ascontiguousarray(rows)
    if rows.shape[1] == 1:
        _, first, inv = np.unique(rows[:, 0], return_index=True, return_inverse=True)
        return first, inv.reshape(-1)
    mult = _HASH_MULT[np.arange(rows.shape[1]) % len(_HASH_MULT)]
    with np.errstate(over="ignore"):
        h = (rows.astype(np.uint64) * mult).sum(axis=1, dtype=np.uint64)
    _, first, inv = np.unique(h, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    step = max(1, (16 << 20) // (rows.itemsize * rows.shape[1]))
    for lo in range(0, len(rows), step):  # the exact check, in bounded memory
        if not np.array_equal(rows[lo : lo + step], rows[first[inv[lo : lo + step]]]):
            packed = rows.view(np.dtype((np.void, rows.itemsize * rows.shape[1]))).ravel()
            _, first, inv = np.unique(packed, return_index=True, return_inverse=True)
            return first, inv.reshape(-1)
    return first, inv


def _refine(cls: np.ndarray, t: np.ndarray) -> np.ndarray:
    """One Moore round: a class per state, equal exactly for equal (own class, successor classes).

    The signature rows are never built whole (a Craft closer-until automaton has ~30k subset
    states x ~2k letters, gigabytes as int64 rows): they are hashed a block of letters at a time,
    grouped by the hash, and checked against their group's first state block by block; a hash
    collision falls back to grouping the full rows.
    """
    states, letters = t.shape
    step = max(1, (8 << 20) // (8 * max(states, 1)))
    with np.errstate(over="ignore"):
        h = cls.astype(np.uint64) * _HASH_MULT[0]
        for lo in range(0, letters, step):
            block = cls[t[:, lo : lo + step]].astype(np.uint64)
            mult = _HASH_MULT[(1 + lo + np.arange(block.shape[1])) % len(_HASH_MULT)]
            h += (block * mult).sum(axis=1, dtype=np.uint64)
    _, first, inv = np.unique(h, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    head = first[inv]
    exact = np.array_equal(cls, cls[head]) and all(
        np.array_equal(cls[t[:, lo : lo + step]], cls[t[head, lo : lo + step]])
        for lo in range(0, letters, step)
    )
    if exact:
        return inv
    return _unique_rows(np.column_stack([cls, cls[t]]))[1]


def _minimize_numpy(table: np.ndarray, accepting: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    keep = _reachable(table, 0)
    local = np.full(table.shape[0], -1, dtype=np.int32)
    local[keep] = np.arange(keep.size, dtype=np.int32)
    t = local[table[keep]]  # the reachable part, renumbered (state 0 stays 0), int32
    cls = np.asarray(accepting, dtype=bool)[keep].astype(np.int64)
    count = len(np.unique(cls))
    while True:
        cls = _refine(cls, t)
        new = int(cls.max()) + 1
        if new == count:
            break
        count = new
    _, rep = np.unique(cls, return_index=True)  # a representative state per class
    quotient = cls[t[rep]].tolist()  # class -> successor classes by letter
    final = _bfs(quotient, int(cls[0]))
    number = np.full(count, -1, dtype=np.int64)
    number[final] = np.arange(len(final))
    new_table = number[np.asarray(quotient)[final]].astype(np.int32)
    new_acc = np.asarray(accepting, dtype=bool)[keep][rep[final]]
    return new_table, new_acc


def _letters(masks: list[np.ndarray], width: int) -> tuple[np.ndarray, np.ndarray]:
    """Group valuations no edge condition tells apart: ``(letter of each valuation, first
    valuation of each letter)``.

    Refined by up to 62 distinct conditions at a time: a valuation's bits under them are one
    int64 signature (built in place), and the classes so far times the signatures' ranks are the
    new classes: two sorts per chunk instead of one per condition. Memory stays O(valuations)
    whatever the number of states. Letters are numbered by their first valuation, so a
    breadth-first numbering over letters equals one over valuations. Craft formulas with their
    closer twins have up to 2**18 valuations but only a handful of letters; everything after
    this runs on the letters.
    """
    ids = np.zeros(width, dtype=np.int64)
    distinct = list({np.packbits(mask).tobytes(): mask for mask in masks}.values())
    for lo in range(0, len(distinct), _LETTER_CHUNK):
        signature = np.zeros(width, dtype=np.int64)
        for bit, mask in enumerate(distinct[lo : lo + _LETTER_CHUNK]):
            np.bitwise_or(signature, np.int64(1 << bit), out=signature, where=mask)
        _, rank = np.unique(signature, return_inverse=True)
        _, ids = np.unique(ids * (int(rank.max()) + 1) + rank.reshape(-1), return_inverse=True)
        ids = ids.reshape(-1)
    _, first, inv = np.unique(ids, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return rank[inv.reshape(-1)], first[order]


#: Conditions per refinement step of :func:`_letters` (bits of one non-negative int64).
_LETTER_CHUNK = 62


def _eval_bdd(cond, var_to_bit: dict[int, int], bits: np.ndarray, memo: dict) -> np.ndarray:
    import buddy

    key = cond.id()
    hit = memo.get(key)
    if hit is not None:
        return hit
    if cond == buddy.bddtrue:
        out = np.ones(bits.shape[1], dtype=bool)
    elif cond == buddy.bddfalse:
        out = np.zeros(bits.shape[1], dtype=bool)
    else:
        var = buddy.bdd_var(cond)
        hi = _eval_bdd(buddy.bdd_high(cond), var_to_bit, bits, memo)
        lo = _eval_bdd(buddy.bdd_low(cond), var_to_bit, bits, memo)
        out = np.where(bits[var_to_bit[var]], hi, lo)
    memo[key] = out
    return out


@lru_cache(maxsize=1)
def _bdd_dict():
    """The BDD dictionary of the emptiness pre-check's tableaux (one per process)."""
    import spot

    return spot.make_bdd_dict()


@lru_cache(maxsize=32)
def _valuation_bits(m: int) -> np.ndarray:
    """``bits[b, v]``: bit ``b`` of valuation ``v`` over ``m`` propositions plus ``alive``."""
    bits = ((np.arange(2 << m)[None, :] >> np.arange(m + 1)[:, None]) & 1).astype(bool)
    bits.flags.writeable = False
    return bits


def _buchi(f_spot, propositions: tuple[str, ...]):
    """``(aut, alive_var, var_to_bit)``: the state-based Büchi automaton of ``f_spot``'s LTLf
    encoding (see :func:`_spot_to_dfa`), the BDD variable of ``alive`` and each variable's bit in
    a valuation (propositions ``0..m-1``, ``alive`` = ``m``); ``aut`` is None for no finite word
    at all."""
    import spot

    alive = "alive"
    while alive in propositions:
        alive = "_" + alive
    encoded = spot.from_ltlf(f_spot, alive)
    # Most random formulas that reach Spot in corpus generation have no finite word at all. Spot's
    # bare tableau (no simplification or post-processing) decides that at about a quarter of the
    # cost of the full translation (0.08 against 0.30 ms, measured on 5,582 Symbol candidates),
    # so those stop here; the others pay 0.08 ms more and are translated as before.
    if spot.ltl_to_tgba_fm(encoded, _bdd_dict()).is_empty():
        return None, -1, {}
    aut = spot.translate(encoded, "buchi", "sbacc", "low")
    m = len(propositions)
    var_to_bit, alive_var = {}, -1
    for a in aut.ap():
        name = a.ap_name()
        if name == alive:
            alive_var = aut.register_ap(a)
            var_to_bit[alive_var] = m
        elif name in propositions:
            var_to_bit[aut.register_ap(a)] = propositions.index(name)
        else:
            raise LtlDatagenError(f"automaton proposition {name!r} is not among {propositions}")
    n = aut.num_states()
    if n > MAX_NBA_STATES:
        raise AutomatonTooLarge(str(f_spot), "Büchi automaton states", n, MAX_NBA_STATES)
    return aut, alive_var, var_to_bit


def _end_accepting(aut, after_end: np.ndarray) -> np.ndarray:
    """The states that accept the end of the word: reading only ``!alive`` letters
    (``after_end[s, d]``: an edge ``s -> d`` allows one), they reach an accepting state lying on
    a ``!alive`` cycle."""
    n = aut.num_states()
    buchi = np.array([aut.state_is_accepting(s) for s in range(n)], dtype=bool)
    reach = after_end.copy()  # reach[s, d]: d reachable from s by >= 1 post-end steps
    while True:
        grown = reach | ((reach.astype(np.float32) @ reach.astype(np.float32)) > 0)
        if np.array_equal(grown, reach):
            break
        reach = grown
    lasso = buchi & np.diagonal(reach)
    return lasso | (reach[:, lasso].any(axis=1) if lasso.any() else False)


def _spot_to_dfa(f_spot, propositions: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Minimal complete DFA of ``f_spot`` over ``propositions``.

    ``spot.from_ltlf`` encodes a finite word ``w`` as the infinite word ``w`` (with ``alive``)
    followed by ``!alive`` forever. We translate that to a state-based Büchi automaton and read
    the finite-word automaton off it ourselves: a state accepts the end of the word iff, reading
    only ``!alive`` letters, it reaches an accepting state lying on a ``!alive`` cycle.
    (``spot.to_finite`` of Spot 2.13 drops acceptance on some automata, e.g. for
    ``X !F(!b | d | X d)``; our construction is checked against an independent evaluator and MONA.)
    """
    aut, _, var_to_bit = _buchi(f_spot, propositions)
    m = len(propositions)
    width = 1 << m
    if aut is None:
        # No finite word at all: the one-state rejecting DFA. Most random formulas that reach
        # Spot in corpus generation are unsatisfiable; this skips their edge tables.
        return np.zeros((1, width), dtype=np.int64), np.zeros(1, dtype=bool)
    n = aut.num_states()
    bits = _valuation_bits(m)  # valuation bits 0..m-1 are the propositions, bit m is alive
    formula_text = str(f_spot)
    after_end = np.zeros((n, n), dtype=bool)  # edges usable once the word has ended (!alive)
    memo: dict = {}
    edges: list[tuple[int, int, np.ndarray]] = []  # (source, target, valuations while alive)
    for s in range(n):
        for e in aut.out(s):
            mask = _eval_bdd(e.cond, var_to_bit, bits, memo)
            if len(memo) * bits.shape[1] > MAX_MASK_BYTES:
                raise AutomatonTooLarge(formula_text, "bytes of edge-condition tables",
                                        len(memo) * bits.shape[1], MAX_MASK_BYTES)
            if mask[width:].any():
                edges.append((s, e.dst, mask[width:]))
            if mask[:width].any():
                after_end[s, e.dst] = True
    letter_of, first = _letters([m for _, _, m in edges], width)
    acc_states = _end_accepting(aut, after_end)
    # Subset construction over letters (the NFA is usually deterministic already); the empty
    # set is the rejecting sink.
    init = aut.get_init_state_number()
    build = _subsets_python if n * len(first) <= PYTHON_LIMIT else _subsets_numpy
    rows, accepting = build(n, edges, first, init, acc_states, formula_text)
    small, accepting = minimize(rows, accepting)
    return np.ascontiguousarray(small[:, letter_of]), accepting


def _subsets_python(
    n: int, edges: list, first: np.ndarray, init: int, acc_states: np.ndarray, formula_text: str
) -> tuple[np.ndarray, np.ndarray]:
    """Subset construction with Python-int bit sets (small automata): (table, accepting)."""
    succ_rows = [[0] * len(first) for _ in range(n)]
    for s, d, mask in edges:
        row, bit = succ_rows[s], 1 << d
        for j in np.flatnonzero(mask[first]).tolist():
            row[j] |= bit
    ids = {1 << init: 0}
    subsets = [1 << init]
    rows: list[list[int]] = []
    for x in subsets:
        nxt = [0] * len(first)
        rest = x
        while rest:  # the members of x, lowest first
            low = rest & -rest
            nxt = [a | b for a, b in zip(nxt, succ_rows[low.bit_length() - 1])]
            rest ^= low
        for key in nxt:
            if key not in ids:
                _check_subsets(len(subsets), formula_text)
                ids[key] = len(subsets)
                subsets.append(key)
        rows.append([ids[key] for key in nxt])
    acc_bits = sum(1 << s for s in np.flatnonzero(acc_states).tolist())
    accepting = np.array([bool(x & acc_bits) for x in subsets], dtype=bool)
    return np.array(rows, dtype=np.int64), accepting


def _subsets_numpy(
    n: int, edges: list, first: np.ndarray, init: int, acc_states: np.ndarray, formula_text: str
) -> tuple[np.ndarray, np.ndarray]:
    """Subset construction in numpy (large automata): (table, accepting).

    Sets are rows of uint64 words. Subsets are expanded in chunks in discovery order (at most
    :data:`_CHUNK_BYTES` of successor sets at once): successor sets by OR over member states (one
    operation per state), then one lookup per distinct new set (minimize renumbers canonically,
    so discovery order does not matter).
    """
    n_letters, words = len(first), (n + 63) // 64
    succ = np.zeros((n, n_letters, words), dtype=np.uint64)
    for s, d, mask in edges:
        succ[s, np.flatnonzero(mask[first]), d >> 6] |= np.uint64(1) << np.uint64(d & 63)
    start = np.zeros(words, dtype=np.uint64)
    start[init >> 6] = np.uint64(1) << np.uint64(init & 63)
    ids = {start.tobytes(): 0}
    subsets = [start]
    rows: list[np.ndarray] = []
    chunk = max(1, _CHUNK_BYTES // (8 * n_letters * words))  # subsets expanded at once
    layer = 0
    while layer < len(subsets):
        frontier = np.stack(subsets[layer : layer + chunk])
        member = np.unpackbits(frontier.astype("<u8").view(np.uint8), axis=1,
                               bitorder="little")[:, :n].astype(bool)
        nxt = np.zeros((len(frontier), n_letters, words), dtype=np.uint64)
        for q in np.flatnonzero(member.any(axis=0)).tolist():
            nxt[member[:, q]] |= succ[q]
        flat = nxt.reshape(-1, words)
        first_at, inv = _unique_rows(flat)
        targets = np.empty(len(first_at), dtype=np.int32)
        for j, at in enumerate(first_at.tolist()):
            key = flat[at].tobytes()
            hit = ids.get(key)
            if hit is None:
                _check_subsets(len(subsets), formula_text)
                hit = ids[key] = len(subsets)
                subsets.append(flat[at].copy())
            targets[j] = hit
        rows.extend(targets[inv.reshape(len(frontier), n_letters)])
        layer += len(frontier)
    acc_vec = np.zeros(words, dtype=np.uint64)
    for s in np.flatnonzero(acc_states).tolist():
        acc_vec[s >> 6] |= np.uint64(1) << np.uint64(s & 63)
    return np.stack(rows), (np.stack(subsets) & acc_vec).any(axis=1)


#: Bytes of successor sets one chunk of the numpy subset construction expands at once.
_CHUNK_BYTES = 32 << 20


def _check_subsets(count: int, formula_text: str) -> None:
    if count == MAX_DFA_SUBSETS:
        raise AutomatonTooLarge(formula_text, "subset-construction states", count + 1,
                                MAX_DFA_SUBSETS)


def compile_formula(formula: Formula | str, propositions: Sequence[str] | None = None) -> DFA:
    """The minimal complete DFA of ``formula`` under LTLf semantics.

    ``propositions`` fixes the local valuation bits; by default the formula's own propositions in
    sorted order. It may name extra propositions (their bits are ignored by the automaton).
    Results are cached by formula, so environments may call this per episode.
    """
    f = parse(formula) if isinstance(formula, str) else formula
    props = tuple(sorted(f.propositions())) if propositions is None else tuple(propositions)
    check_propositions(f, props)
    return _compile_cached(str(f), props)


def check_propositions(f: Formula, props: tuple[str, ...]) -> None:
    """Raise unless ``props`` can be a DFA of ``f``'s valuation bits: each once, all of its."""
    missing = f.propositions() - set(props)
    if missing:
        raise LtlDatagenError(f"formula {str(f)!r} names {sorted(missing)} outside {list(props)}")
    if len(set(props)) != len(props):
        raise LtlDatagenError(f"duplicate propositions in {list(props)}")


@lru_cache(maxsize=65536)
def _compile_cached(text: str, props: tuple[str, ...]) -> DFA:
    import spot

    table, accepting = _spot_to_dfa(spot.formula(text), props)
    if len(accepting) == 1 and not accepting[0]:
        return _rejecting_dfa(props)
    return DFA(props, table, accepting)


@lru_cache(maxsize=256)
def _rejecting_dfa(props: tuple[str, ...]) -> DFA:
    """The one-state DFA that accepts nothing, built once per propositions: it is the verdict on
    most candidates that reach Spot in corpus generation, and a DFA is immutable."""
    return DFA(props, np.zeros((1, 1 << len(props)), dtype=np.int32), np.zeros(1, dtype=bool))


def domain_propositions(formula: Formula, domain: Domain) -> tuple[str, ...]:
    """The formula's propositions in the domain's order (the corpus's local-valuation order)."""
    used = formula.propositions()
    return tuple(p for p in domain.propositions if p in used)
