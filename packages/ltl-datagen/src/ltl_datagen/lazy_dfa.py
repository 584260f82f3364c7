"""A formula's DFA built on the fly: only the states and letters a search actually reads.

:func:`~ltl_datagen.automaton.compile_formula` builds the whole minimal DFA: every valuation of the
formula's propositions, every subset of Büchi states, then minimisation. A search that reads a few
dozen valuations does not need that, and for Craft's closer-until formulas (up to 18 propositions,
hundreds of letters, thousands of subsets) the whole DFA was almost all of the Craft solvability
check: 0.39 s a formula on 150 test-16-20 corpus formulas (under cProfile), against 10 ms for
the search itself.

:class:`LazyDFA` reads the same finite-word automaton off Spot's Büchi automaton as
``compile_formula`` (``automaton._buchi``, ``automaton._end_accepting``), drops the Büchi states
from which no accepting state is reachable, and determinises on demand: a state is a set of Büchi
states, created the first time a search reaches it; a successor is computed the first time a
(state, valuation) pair is read. It is not minimal (two equivalent sets are two states), but it is
exact: the sets reached by a word are those the subset construction reaches, a set accepts iff a
member accepts the end of the word, and the empty set, the only dead state, is exactly the set
from which no word is accepted (every member left can reach acceptance, so the set can).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .automaton import (
    MAX_DFA_SUBSETS,
    _buchi,
    _end_accepting,
    _eval_bdd,
    check_propositions,
    gather_bits,
)
from .errors import AutomatonTooLarge
from .formula import Formula, parse

#: What :meth:`LazyDFA.step` returns for the dead state (the empty set of Büchi states).
DEAD = -1


class LazyDFA:
    """The DFA of ``formula`` over ``propositions``, states and successors built when first read.

    State 0 is initial (or :data:`DEAD` if no finite word satisfies the formula: see
    :attr:`initial`). At most ``max_states`` states are built; one more raises
    :class:`~ltl_datagen.errors.AutomatonTooLarge`, as the full subset construction does.
    """

    def __init__(
        self, formula: Formula | str, propositions: Sequence[str], *,
        max_states: int = MAX_DFA_SUBSETS,
    ) -> None:
        import buddy
        import spot

        f = parse(formula) if isinstance(formula, str) else formula
        props = tuple(propositions)
        check_propositions(f, props)
        self.propositions = props
        self.formula_text = str(f)
        self.max_states = max_states
        self._m = len(props)
        aut, alive_var, var_to_bit = _buchi(spot.formula(self.formula_text), props)
        self._sets: list[int] = []
        self._accepting: list[bool] = []
        self._sink: list[bool] = []
        self._ids: dict[int, int] = {}
        self._memo: dict[int, int] = {}
        self._letters: dict[int, list[int]] = {}
        if aut is None:
            self._aut = None
            return
        n = self._n = aut.num_states()
        not_alive = buddy.bdd_nithvar(alive_var) if alive_var >= 0 else buddy.bddtrue
        is_alive = buddy.bdd_ithvar(alive_var) if alive_var >= 0 else buddy.bddtrue
        after_end = np.zeros((n, n), dtype=bool)
        edges: list[tuple[int, int, object]] = []  # (source, target, condition) while alive
        for s in range(n):
            for e in aut.out(s):
                if (e.cond & not_alive) != buddy.bddfalse:
                    after_end[s, e.dst] = True
                if (e.cond & is_alive) != buddy.bddfalse:
                    edges.append((s, e.dst, e.cond))
        end_acc = _end_accepting(aut, after_end)
        # live: the states from which an accepting one is reachable (>= 0 steps while alive)
        live = end_acc.copy()
        while True:
            grown = live.copy()
            for s, d, _ in edges:
                grown[s] |= live[d]
            if np.array_equal(grown, live):
                break
            live = grown
        self._aut = aut  # keeps the edge conditions' BDDs alive
        self._edges = [(s, d, c) for s, d, c in edges if live[s] and live[d]]
        self._var_to_bit = var_to_bit
        self._acc_bits = sum(1 << s for s in np.flatnonzero(end_acc).tolist())
        # a member that accepts and keeps itself on every letter: the set accepts whatever follows
        loops: dict[int, object] = {}
        for s, d, c in self._edges:
            if s == d:
                loops[s] = loops.get(s, buddy.bddfalse) | c
        self._keeper_bits = sum(
            1 << s for s, c in loops.items()
            if end_acc[s] and buddy.bdd_imp(is_alive, c) == buddy.bddtrue
        )
        init = aut.get_init_state_number()
        if live[init]:
            self._add(1 << init)

    # ------------------------------------------------------------------ states
    @property
    def initial(self) -> int:
        """State 0, or :data:`DEAD` when the initial set is empty (the formula is unsatisfiable)."""
        return 0 if self._sets else DEAD

    @property
    def n_states(self) -> int:
        """States built so far."""
        return len(self._sets)

    def gather_bits(self, alphabet: Sequence[str]) -> np.ndarray:
        """For each local proposition, its bit position in valuations over ``alphabet``."""
        return gather_bits(self.propositions, alphabet)

    def accepting(self, q: np.ndarray) -> np.ndarray:
        """Whether each (built, not dead) state accepts the end of the word."""
        return np.asarray(self._accepting, dtype=bool)[np.asarray(q, dtype=np.int64)]

    def sink(self, q: np.ndarray) -> np.ndarray:
        """States that accept after any continuation (a sufficient test: a member that accepts
        and loops on every letter). Only an early exit for searches: ``False`` is always safe."""
        return np.asarray(self._sink, dtype=bool)[np.asarray(q, dtype=np.int64)]

    def _add(self, members: int) -> int:
        if len(self._sets) >= self.max_states:
            raise AutomatonTooLarge(self.formula_text, "subset-construction states",
                                    len(self._sets) + 1, self.max_states)
        self._ids[members] = len(self._sets)
        self._sets.append(members)
        self._accepting.append(bool(members & self._acc_bits))
        self._sink.append(bool(members & self._keeper_bits))
        return len(self._sets) - 1

    # ------------------------------------------------------------------ reading
    def _successors(self, letters: np.ndarray) -> None:
        """Each Büchi state's successor set on each new letter (``letters``: local valuations)."""
        bits = np.ones((self._m + 1, letters.size), dtype=bool)  # row m: alive
        bits[: self._m] = (letters[None, :] >> np.arange(self._m)[:, None]) & 1
        table = [[0] * self._n for _ in range(letters.size)]
        memo: dict = {}
        for s, d, c in self._edges:
            for k in np.flatnonzero(_eval_bdd(c, self._var_to_bit, bits, memo)).tolist():
                table[k][s] |= 1 << d
        for v, row in zip(letters.tolist(), table):
            self._letters[v] = row

    def step(self, q: np.ndarray, letters: np.ndarray) -> np.ndarray:
        """Successor of each state ``q[i]`` (>= 0) on local valuation ``letters[i]``:
        a state number, or :data:`DEAD`."""
        q = np.asarray(q, dtype=np.int64)
        letters = np.asarray(letters, dtype=np.int64)
        if q.size == 0:
            return q.copy()
        keys = (q << self._m) | letters
        uniq, inv = np.unique(keys, return_inverse=True)
        new_letters = np.unique(uniq & ((1 << self._m) - 1))
        new_letters = new_letters[[v not in self._letters for v in new_letters.tolist()]]
        if new_letters.size:
            self._successors(new_letters)
        out = np.empty(uniq.size, dtype=np.int64)
        mask = (1 << self._m) - 1
        for j, key in enumerate(uniq.tolist()):
            hit = self._memo.get(key)
            if hit is None:
                row = self._letters[key & mask]
                rest, nxt = self._sets[key >> self._m], 0
                while rest:  # the members of the set, lowest first
                    low = rest & -rest
                    nxt |= row[low.bit_length() - 1]
                    rest ^= low
                hit = DEAD if nxt == 0 else self._ids.get(nxt)
                if hit is None:
                    hit = self._add(nxt)
                self._memo[key] = hit
            out[j] = hit
        return out[inv.reshape(-1)]
