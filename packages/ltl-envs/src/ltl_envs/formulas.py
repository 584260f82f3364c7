"""The formulas of one corpus split as the arrays a batched step indexes.

A :class:`FormulaBank` holds, for every formula of a split, its tree (padded pre-order arrays, the
observation the agent reads) and its DFA. All DFAs live in one flat transition array so that a batch
of environments running *different* formulas advances with one gather:
``next = table[row_base[f] + (state << bits[f]) + local_valuation]``.

A table's width depends on the formula's own propositions (DESIGN.md section 5), so each formula has
its own ``bits[f]``; a step first maps the environment's valuation over the whole alphabet to the
formula's local valuation (``gather``). For a small alphabet (Symbol: 5 propositions) every table
is instead expanded to the whole alphabet once, and the step skips the gather.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ltl_datagen.automaton import DFA
from ltl_datagen.corpus import Corpus, tree_from_arrays
from ltl_datagen.errors import CorpusError as DatagenCorpusError
from ltl_datagen.errors import UnsupportedFormulaError
from ltl_datagen.formula import Formula

from .errors import ArgumentError, CorpusError, FormulaTransformError, SelectionError

#: Bit position used to pad ``gather``: valuations are non-negative int64, so this bit is 0.
_PAD_BIT = 62
#: Alphabets up to this many propositions get tables expanded to the full alphabet.
EXPAND_LIMIT = 8
#: What the observation's formula arrays show: the formula as given, or progressed (see
#: :class:`FormulaBank`).
FORMULA_VIEWS = ("static", "progressed")
#: Smallest default ``max_nodes`` of the progressed view, which is this or the split's largest
#: progressed tree, whichever is larger. Why a floor and not the largest tree over all splits
#: (the static view's rule): progressed trees are known only after every formula's DFA is built
#: and walked, so one split's env cannot know another split's; the networks read trees of any
#: width (``EnvSpec.check_compatible`` does not compare it), and a floor keeps most corpora's
#: train and test envs on one observation space. Measured on the default Symbol corpus (300
#: formulas per split): the largest progressed tree has 23-26 nodes in the size 1-10 splits, 56 in
#: test-11-15 and 105 in test-16-20 (mean 11 / 17 / 27); on the default Craft corpus (closer-until
#: forms, 1,000 per split) 89 / 92 / 249 / 423 (test-in / 1-10 / 11-15 / 16-20; 11 formulas of
#: test-16-20 exceed 256; mean 11 / 14 / 21 / 46 over DFA states).
PROGRESSED_MAX_NODES = 256


def split_positions(corpus: Corpus, split: str) -> np.ndarray:
    """Row positions of ``split``; ltl-datagen's error for an unknown split or an empty corpus,
    re-raised as this package's :class:`CorpusError` (which is both)."""
    try:
        return corpus.split_indices(split)
    except DatagenCorpusError as exc:
        raise CorpusError(str(exc)) from exc


class FormulaBank:
    """Trees and DFAs of the formulas of ``split``, indexed by position ``0..n-1`` in the split.

    Each formula is first written in the networks' operators (:func:`run_form`); ``transform``
    then rewrites it into the one the environment runs (Craft: closer-until);
    ``compile(row, formula)`` turns the (transformed) formula of corpus row ``row`` into its DFA
    over ``alphabet``. DFAs
    are compiled lazily, the first time a formula is drawn (:meth:`ensure_compiled`), because a
    Craft corpus of thousands of formulas would otherwise spend minutes in Spot at construction.

    ``view="progressed"`` (LTL2Action's task representation): the formula arrays an environment
    shows follow its DFA state ``q``: they hold the formula progressed through the episode so far
    (:func:`ltl_datagen.progression.state_formulas`, one tree per DFA state, equivalent to
    progressing along the actual prefix because every prefix reaching ``q`` leaves the same
    continuations). All of a split's DFAs and state trees are built at construction, so that a
    step only indexes a table with ``state_base[f] + q``, as fast as it steps the DFA.
    """

    def __init__(
        self,
        corpus: Corpus,
        split: str,
        *,
        alphabet: Sequence[str],
        vocabulary: dict[str, int],
        max_nodes: int | None,
        transform: Callable[[Formula], Formula] | None,
        compile: Callable[[int, Formula], DFA],
        view: str = "static",
    ) -> None:
        if view not in FORMULA_VIEWS:
            raise ArgumentError(
                f"formula_view must be one of {', '.join(FORMULA_VIEWS)}, got {view!r}"
            )
        self.view = view
        self.alphabet = tuple(alphabet)
        self.vocabulary = vocabulary
        self.split = split
        self._compile = compile
        positions = split_positions(corpus, split)
        ops, left, right = (corpus.column(c) for c in ("tree_ops", "tree_left", "tree_right"))
        # max_nodes defaults to the largest tree over ALL splits, so train and test envs of one
        # corpus share one observation space (and one network input size).
        sizes = []
        chosen = set(positions.tolist())
        self.formulas: list[Formula] = []
        self.run_formulas: list[Formula] = []
        ids = corpus.column("id")
        for i in range(len(corpus)):  # row order: split order too (positions are increasing)
            f = tree_from_arrays(ops[i], left[i], right[i])
            g = run_form(f, transform, ids[i], corpus)
            sizes.append(g.size)
            if i in chosen:
                self.formulas.append(f)
                self.run_formulas.append(g)
        split_needed = max(f.size for f in self.run_formulas)
        # progressed: widened further once the state trees are built (_build_state_trees)
        needed = max(sizes) if view == "static" else max(PROGRESSED_MAX_NODES, split_needed)
        self._width_given = max_nodes is not None
        if max_nodes is None:
            max_nodes = needed
        if max_nodes < split_needed:
            raise SelectionError(
                f"max_nodes={max_nodes} is smaller than the largest formula tree of split "
                f"{split!r} ({split_needed} nodes); pass max_nodes>={split_needed} or leave it None"
            )
        self.max_nodes = int(max_nodes)
        self.positions = positions
        self.ids = np.asarray(corpus.column("id"), dtype=np.int64)[positions]
        self.elements = np.asarray(corpus.column("elements"), dtype=np.int64)[positions]
        n = len(positions)
        self.n = n
        self.kinds = np.zeros((n, self.max_nodes), dtype=np.int16)
        self.children = np.full((n, self.max_nodes, 2), -1, dtype=np.int16)
        self.mask = np.zeros((n, self.max_nodes), dtype=np.int8)
        for j, g in enumerate(self.run_formulas):
            k, c = g.tree_arrays(vocabulary)
            self.kinds[j, : len(k)] = k
            self.children[j, : len(k)] = c
            self.mask[j, : len(k)] = 1
        self._id_to_pos = {int(r): j for j, r in enumerate(self.ids)}

        self.expand = len(self.alphabet) <= EXPAND_LIMIT
        self.n_gather = len(self.alphabet)
        self.state_base = np.full(n, -1, dtype=np.int64)
        self.row_base = np.zeros(n, dtype=np.int64)
        self.bits = np.zeros(n, dtype=np.int64)
        self.gather = np.full((n, self.n_gather), _PAD_BIT, dtype=np.int64)
        self.n_states = np.zeros(n, dtype=np.int64)
        self._table = np.zeros(1024, dtype=np.int32)
        self._table_len = 0
        self._acc = np.zeros(256, dtype=bool)
        self._dead = np.zeros(256, dtype=bool)
        self._acc_len = 0
        self.dfas: dict[int, DFA] = {}
        # progressed view: one tree per (formula, DFA state) at row state_base[f] + q, stored
        # ragged (a Craft test split holds 1.3M nodes in 28k states, 423 in its largest tree):
        # the tree of row r is nodes state_start[r] .. state_start[r] + state_size[r] - 1
        self.state_start = np.zeros(0, dtype=np.int64)
        self.state_size = np.zeros(0, dtype=np.int64)
        self.state_node_kinds = np.zeros(0, dtype=np.int16)
        self.state_node_children = np.full((0, 2), -1, dtype=np.int16)
        if view == "progressed":
            self.ensure_compiled(np.arange(n))
            self._build_state_trees()

    # ------------------------------------------------------------------ lookup
    def position_of(self, row_id: int) -> int:
        """Position in the split of corpus row ``row_id`` (``SelectionError`` if absent)."""
        try:
            return self._id_to_pos[int(row_id)]
        except KeyError:
            raise SelectionError(
                f"formula id {row_id} is not in split {self.split!r} of this corpus"
            ) from None

    def candidates(self, max_elements: int | None) -> np.ndarray:
        """Positions whose raw formula has at most ``max_elements`` elements (all if None)."""
        if max_elements is None:
            return np.arange(self.n)
        cand = np.flatnonzero(self.elements <= max_elements)
        if cand.size == 0:
            raise SelectionError(
                f"no formula of split {self.split!r} has <= {max_elements} elements (the smallest "
                f"has {int(self.elements.min())}); raise the curriculum limit"
            )
        return cand

    # ------------------------------------------------------------------ automata
    def ensure_compiled(self, positions: np.ndarray) -> None:
        """Compile (once) the DFAs of the given positions and append them to the flat tables."""
        todo = np.unique(positions[self.state_base[positions] < 0])
        for p in todo.tolist():
            self._add(p, self._compile(int(self.positions[p]), self.run_formulas[p]))

    def dfa(self, position: int) -> DFA:
        self.ensure_compiled(np.array([position]))
        return self.dfas[position]

    def _add(self, p: int, dfa: DFA) -> None:
        table = dfa.table
        if self.expand:
            local = dfa.local_valuations(np.arange(1 << len(self.alphabet)), self.alphabet)
            table = table[:, local]
            self.bits[p] = len(self.alphabet)
        else:
            g = dfa.gather_bits(self.alphabet)
            self.gather[p, : len(g)] = g
            self.bits[p] = len(g)
        flat = np.ascontiguousarray(table, dtype=np.int32).reshape(-1)
        self._table = _grow(self._table, self._table_len + flat.size)
        self._table[self._table_len : self._table_len + flat.size] = flat
        self.row_base[p] = self._table_len
        self._table_len += flat.size
        s = dfa.n_states
        self._acc = _grow(self._acc, self._acc_len + s)
        self._dead = _grow(self._dead, self._acc_len + s)
        self._acc[self._acc_len : self._acc_len + s] = dfa.accepting
        self._dead[self._acc_len : self._acc_len + s] = dfa.dead
        self.state_base[p] = self._acc_len
        self.n_states[p] = s
        self._acc_len += s
        self.dfas[p] = dfa

    def _build_state_trees(self) -> None:
        from ltl_datagen.progression import state_formulas

        sizes = np.zeros(self._acc_len, dtype=np.int64)
        starts = np.zeros(self._acc_len, dtype=np.int64)
        stored = 0
        kinds: list[np.ndarray] = []
        children: list[np.ndarray] = []
        for p in range(self.n):
            base = int(self.state_base[p])
            for q, g in enumerate(state_formulas(self.run_formulas[p], self.dfas[p])):
                if self._width_given and g.size > self.max_nodes:
                    raise SelectionError(
                        f"formula id {int(self.ids[p])} of split {self.split!r} progresses to a "
                        f"tree of {g.size} nodes in DFA state {q}, more than max_nodes="
                        f"{self.max_nodes}; pass max_nodes>={g.size} or leave it None"
                    )
                k, c = g.tree_arrays(self.vocabulary)
                sizes[base + q], starts[base + q] = len(k), stored
                stored += len(k)
                kinds.append(k)
                children.append(c)
        self.state_size, self.state_start = sizes, starts
        self.state_node_kinds = np.concatenate(kinds).astype(np.int16)
        self.state_node_children = np.concatenate(children).astype(np.int16).reshape(-1, 2)
        widest = int(sizes.max())
        if widest > self.max_nodes:  # only without a given max_nodes: widen to the split's
            self._widen(widest)

    def _widen(self, width: int) -> None:
        """Grow ``max_nodes`` (and the static tree arrays, padded) to ``width``."""
        extra = width - self.max_nodes
        self.kinds = np.pad(self.kinds, ((0, 0), (0, extra)))
        self.children = np.pad(self.children, ((0, 0), (0, extra), (0, 0)), constant_values=-1)
        self.mask = np.pad(self.mask, ((0, 0), (0, extra)))
        self.max_nodes = width

    def trees(self, f: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(kinds, children, mask)`` each environment shows: its formula's tree, or in the
        progressed view the tree of its DFA state (gathered from the ragged store, padded)."""
        if self.view == "static":
            return self.kinds[f], self.children[f], self.mask[f]
        row = self.state_base[f] + state
        size = self.state_size[row]
        n = len(row)
        # (env, slot) of every node shown, and where it is stored: work per node, not per slot
        env = np.repeat(np.arange(n), size)
        slot = np.arange(len(env)) - np.repeat(np.cumsum(size) - size, size)
        at = np.repeat(self.state_start[row], size) + slot
        kinds = np.zeros((n, self.max_nodes), dtype=np.int16)
        children = np.full((n, self.max_nodes, 2), -1, dtype=np.int16)
        mask = np.zeros((n, self.max_nodes), dtype=np.int8)
        kinds[env, slot] = self.state_node_kinds[at]
        children[env, slot] = self.state_node_children[at]
        mask[env, slot] = 1
        return kinds, children, mask

    # ------------------------------------------------------------------ stepping
    def local_valuations(self, f: np.ndarray, valuations: np.ndarray) -> np.ndarray:
        """Each environment's valuation over the alphabet, restricted to its formula's bits."""
        if self.expand:
            return valuations
        g = self.gather[f]
        bits = (valuations[:, None] >> g) & 1
        return (bits << np.arange(self.n_gather, dtype=np.int64)).sum(axis=1)

    def next_state(self, f: np.ndarray, state: np.ndarray, valuations: np.ndarray) -> np.ndarray:
        """DFA successor for every environment (``f``: formula positions, all compiled)."""
        local = self.local_valuations(f, valuations)
        return self._table[self.row_base[f] + (state << self.bits[f]) + local].astype(np.int64)

    def accepting(self, f: np.ndarray, state: np.ndarray) -> np.ndarray:
        return self._acc[self.state_base[f] + state]

    def dead(self, f: np.ndarray, state: np.ndarray) -> np.ndarray:
        return self._dead[self.state_base[f] + state]


def run_form(
    formula: Formula, transform: Callable[[Formula], Formula] | None, row_id: int, corpus: Corpus
) -> Formula:
    """The tree an environment serves for a corpus formula: in core operators, then transformed.

    Why here: corpora may hold any operator of Spot's syntax (a formula list written by hand,
    ``a -> X b``), the networks have sub-networks for ``! & | X F G U`` only, and the rewrite
    (:meth:`ltl_datagen.formula.Formula.to_core`) keeps the language, so the corpus's DFA stays
    right. Done once per corpus formula at construction, never per step; a formula already in
    core operators costs one walk over its tree.
    """
    try:
        core = formula.to_core()
    except UnsupportedFormulaError as exc:
        raise FormulaTransformError(
            f"corpus {corpus.path or '<in memory>'}, formula id {row_id}: {exc}"
        ) from None
    return transform(core) if transform is not None else core


def _grow(a: np.ndarray, size: int) -> np.ndarray:
    if size <= a.size:
        return a
    out = np.zeros(max(size, 2 * a.size), dtype=a.dtype)
    out[: a.size] = a
    return out
