"""LTLf progression: what remains to be satisfied after one letter of the trace.

Progression (Bacchus and Kabanza's formula update; LTL2Action's task representation) rewrites a
formula ``f`` and the letter ``s`` read at the current position into ``progress(f, s)``, the formula
the rest of the trace must satisfy. For a letter that is **not the last** (there is a next
position) and any non-empty continuation ``v``::

    s v |= f    iff    v |= progress(f, s)

with, over ``! & | X F G U`` and propositions,

* ``progress(p) = true`` if ``p`` is in ``s`` else ``false``; ``!``, ``&``, ``|`` go inside;
* ``progress(X f) = f`` (weak or strong alike: a next position exists);
* ``progress(F f) = progress(f) | F f``, ``progress(G f) = progress(f) & G f``;
* ``progress(f U g) = progress(g) | (progress(f) & (f U g))``.

At the **last** letter :func:`holds_at_last` decides the formula instead, with Spot's finite-trace
semantics: weak ``X`` holds there, ``F f``, ``G f`` and ``f U g`` reduce to ``f``, ``f`` and ``g``.

Every result is built by constructors that keep formulas small (constant folding, ``true`` and
``false`` absorption, ``!!f = f``, flattened, sorted and de-duplicated ``&``/``|`` chains, ``f & !f
= false``, ``F F f = F f``, ``G G f = G f``, ``true U g = F g``). Each rule is an identity of LTLf
over non-empty traces; ``X false`` is *not* folded (weak next: it holds at the last position).
Tests check the lemma above by exact counting against the DFA state the prefix reaches.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

import numpy as np

from .errors import UnsupportedFormulaError
from .formula import CORE_OPERATORS, Formula, _chain_operands, _print

if TYPE_CHECKING:
    from .automaton import DFA

TRUE = Formula("true")
FALSE = Formula("false")
_DUAL = {"&": "|", "|": "&"}


def neg(f: Formula) -> Formula:
    if f == TRUE:
        return FALSE
    if f == FALSE:
        return TRUE
    if f.op == "!":
        return f.children[0]
    return Formula("!", (f,))


def _chain(op: str, parts: Iterable[Formula], text: Callable[[Formula], str] = str) -> Formula:
    """``&`` or ``|`` of ``parts``: flattened, folded, de-duplicated, sorted by printed form.

    ``text`` is ``str`` or a memoised equivalent (printing is one-to-one, so equal printed forms
    are equal formulas)."""
    absorbing, neutral = (FALSE, TRUE) if op == "&" else (TRUE, FALSE)
    seen: dict[str, Formula] = {}
    for p in parts:
        for q in _chain_operands(p, op):
            if q == absorbing:
                return absorbing
            if q != neutral:
                seen.setdefault(text(q), q)
    if not seen:
        return neutral
    # f & !f = false, f | !f = true: a negated operand whose operand is there too
    if any(q.op == "!" and text(q.children[0]) in seen for q in seen.values()):
        return absorbing
    ordered = [seen[k] for k in sorted(seen)]
    tree = ordered[0]
    for q in ordered[1:]:
        tree = Formula(op, (tree, q))
    return tree


def conj(*parts: Formula) -> Formula:
    return _chain("&", parts)


def disj(*parts: Formula) -> Formula:
    return _chain("|", parts)


def next_(f: Formula) -> Formula:
    return TRUE if f == TRUE else Formula("X", (f,))  # weak X: X false holds at the last position


def eventually(f: Formula) -> Formula:
    if f in (TRUE, FALSE) or f.op == "F":
        return f
    return Formula("F", (f,))


def always(f: Formula) -> Formula:
    if f in (TRUE, FALSE) or f.op == "G":
        return f
    return Formula("G", (f,))


def until(f: Formula, g: Formula) -> Formula:
    if g in (TRUE, FALSE) or f in (FALSE, g):
        return g
    if f == TRUE:
        return eventually(g)
    return Formula("U", (f, g))


def simplify(f: Formula) -> Formula:
    """``f`` rebuilt bottom-up through the constructors above (same language)."""
    op = f.op
    if f.is_ap or op in ("true", "false"):
        return f
    if op not in CORE_OPERATORS:
        raise UnsupportedFormulaError(
            f"progression is defined over ! & | X F G U; rewrite {str(f)!r} with "
            "Formula.to_core() first"
        )
    kids = [simplify(c) for c in f.children]
    if op == "!":
        return neg(kids[0])
    if op in ("&", "|"):
        return _chain(op, kids)
    if op == "X":
        return next_(kids[0])
    if op == "F":
        return eventually(kids[0])
    if op == "G":
        return always(kids[0])
    return until(kids[0], kids[1])


def progress(f: Formula, letter: frozenset[str] | set[str]) -> Formula:
    """What the trace must satisfy from the next position on, given that ``letter`` (the set of
    true propositions) is read at a position that is not the last. ``f`` should be simplified
    (:func:`simplify`); the result is."""
    op = f.op
    if f.is_ap:
        return TRUE if f.name in letter else FALSE
    if op in ("true", "false"):
        return f
    if op == "!":
        return neg(progress(f.children[0], letter))
    if op in ("&", "|"):
        return _chain(op, (progress(c, letter) for c in f.children))
    if op == "X":
        return f.children[0]
    if op == "F":
        return disj(progress(f.children[0], letter), f)
    if op == "G":
        return conj(progress(f.children[0], letter), f)
    if op == "U":
        left, right = f.children
        return disj(progress(right, letter), conj(progress(left, letter), f))
    raise UnsupportedFormulaError(
        f"progression is defined over ! & | X F G U, not {op!r}; use Formula.to_core() first"
    )


def holds_at_last(f: Formula, letter: frozenset[str] | set[str]) -> bool:
    """Whether ``f`` holds at the last position of a trace, where ``letter`` is read."""
    op = f.op
    if f.is_ap:
        return f.name in letter
    if op in ("true", "false"):
        return op == "true"
    if op == "!":
        return not holds_at_last(f.children[0], letter)
    if op == "&":
        return all(holds_at_last(c, letter) for c in f.children)
    if op == "|":
        return any(holds_at_last(c, letter) for c in f.children)
    if op == "X":
        return True
    if op in ("F", "G"):
        return holds_at_last(f.children[0], letter)
    if op == "U":
        return holds_at_last(f.children[1], letter)
    raise UnsupportedFormulaError(
        f"progression is defined over ! & | X F G U, not {op!r}; use Formula.to_core() first"
    )


def accepts(f: Formula, trace: Iterable[frozenset[str] | set[str]]) -> bool:
    """Whether the non-empty finite ``trace`` satisfies ``f``, by progression alone."""
    letters = list(trace)
    if not letters:
        raise ValueError("LTLf traces are non-empty")
    g = simplify(f)
    for letter in letters[:-1]:
        g = progress(g, letter)
    return holds_at_last(g, letters[-1])


def state_formulas(formula: Formula, dfa: DFA) -> list[Formula]:
    """One progressed formula per state of ``formula``'s minimal DFA.

    State ``q`` gets the smallest progression of ``formula`` along a shortest prefix that reaches
    it (breadth first; ties broken by printed form; the prefixes through the previous layer's
    representatives), with two equivalent replacements:
    a dead state is ``false`` and the accepting state that no letter leaves is ``true``. Why one
    formula per state and not per prefix: every prefix that reaches ``q`` leaves the same set of
    continuations (the DFA's residual), so every progression of it denotes the same language as
    this representative; an environment can then serve progressed formulas by indexing a table
    with its DFA state, as fast as it steps the DFA. What LTL2Action shows its agent after a
    different prefix is an equivalent formula, not always the same tree.

    Each state is progressed through all of its letters at once (:class:`_LetterProgression`),
    not letter by letter: a Craft formula's DFA can read 4,096 letters in each of hundreds of
    states, but a subformula progresses to only a few distinct formulas over all of them. The
    result is the one :func:`progress` gives letter by letter (a test compares the two).
    """
    props = dfa.propositions
    n, width = dfa.table.shape
    sink = dfa.accepting & (dfa.table == np.arange(n)[:, None]).all(axis=1)
    out: list[Formula | None] = [None] * n

    def settle(q: int, g: Formula) -> Formula:
        return FALSE if dfa.dead[q] else TRUE if sink[q] else g

    out[0] = settle(0, simplify(formula))
    layer = [0]
    progression = _LetterProgression(props, width)
    while layer:
        found: dict[int, Formula] = {}
        unsettled = np.array([g is None for g in out])
        for q in layer:
            targets = dfa.table[q].astype(np.int64)
            fresh = unsettled[targets]
            if not fresh.any():
                continue
            codes, results = progression(out[q])  # type: ignore[arg-type]
            pairs = np.unique(targets[fresh] * len(results) + codes[fresh])
            for d, k in zip((pairs // len(results)).tolist(), (pairs % len(results)).tolist()):
                g = settle(d, results[k])
                best = found.get(d)
                if best is None or progression.rank(g) < progression.rank(best):
                    found[d] = g
        for d, g in found.items():
            out[d] = g
        layer = sorted(found)
    missing = [q for q in range(n) if out[q] is None]
    if missing:
        raise ValueError(f"DFA states {missing} are unreachable from state 0 (not a minimal DFA)")
    return out  # type: ignore[return-value]


class _LetterProgression:
    """:func:`progress` of a formula through every letter of a DFA's alphabet at once.

    Calling it on ``f`` gives ``(codes, results)``: ``progress(f, letter v) == results[codes[v]]``
    for every letter ``v`` (bit ``i`` of ``v`` is ``propositions[i]``), with ``results``
    distinct. Built bottom-up by the same constructors as :func:`progress`, node by node, so
    each node costs numpy work over the letters plus Python work per *distinct* result; results
    are memoised per subformula, which the states of one DFA share. Printed forms and sizes are
    memoised per node object (a node's from its children's), because the constructors sort by
    printed form and the formulas share most of their subtrees.
    """

    def __init__(self, propositions: tuple[str, ...], width: int) -> None:
        self._bit = {p: i for i, p in enumerate(propositions)}
        self._letters = np.arange(width, dtype=np.int64)
        self._memo: dict[str, tuple[np.ndarray, list[Formula]]] = {}
        # id(node) -> (node, printed form, size); the node is kept so that its id stays its own
        self._nodes: dict[int, tuple[Formula, str, int]] = {}

    def _node(self, f: Formula) -> tuple[Formula, str, int]:
        hit = self._nodes.get(id(f))
        if hit is None:
            if f.children:
                kids = [self._node(c) for c in f.children]
                hit = (f, _print(f, [k[1] for k in kids]), 1 + sum(k[2] for k in kids))
            else:
                hit = (f, str(f), 1)
            self._nodes[id(f)] = hit
        return hit

    def text(self, f: Formula) -> str:
        return self._node(f)[1]

    def rank(self, f: Formula) -> tuple[int, str]:
        """The order :func:`state_formulas` picks representatives by: size, then printed form."""
        _, text, size = self._node(f)
        return size, text

    def __call__(self, f: Formula) -> tuple[np.ndarray, list[Formula]]:
        key = self.text(f)
        hit = self._memo.get(key)
        if hit is None:
            hit = self._memo[key] = self._progress(f)
        return hit

    def _constant(self, g: Formula) -> tuple[np.ndarray, list[Formula]]:
        return np.zeros(len(self._letters), dtype=np.int64), [g]

    def _map(self, part: tuple[np.ndarray, list[Formula]],
             build: Callable[[Formula], Formula]) -> tuple[np.ndarray, list[Formula]]:
        codes, results = part
        return self._distinct(codes, [build(r) for r in results])

    def _pair(self, a: tuple[np.ndarray, list[Formula]], b: tuple[np.ndarray, list[Formula]],
              build: Callable[[Formula, Formula], Formula]) -> tuple[np.ndarray, list[Formula]]:
        (ca, ra), (cb, rb) = a, b
        keys, inverse = np.unique(ca * len(rb) + cb, return_inverse=True)
        built = [build(ra[k // len(rb)], rb[k % len(rb)]) for k in keys.tolist()]
        return self._distinct(inverse.reshape(-1), built)

    def _distinct(self, codes: np.ndarray,
                  results: list[Formula]) -> tuple[np.ndarray, list[Formula]]:
        """``(codes, results)`` with equal results merged, so that later products stay small."""
        index: dict[str, int] = {}
        kept: list[Formula] = []
        remap = np.empty(len(results), dtype=np.int64)
        for i, r in enumerate(results):
            j = index.setdefault(self.text(r), len(kept))
            if j == len(kept):
                kept.append(r)
            remap[i] = j
        return remap[codes], kept

    def _progress(self, f: Formula) -> tuple[np.ndarray, list[Formula]]:
        op, text = f.op, self.text
        if f.is_ap:
            bit = self._bit.get(f.name)  # type: ignore[arg-type]
            if bit is None:
                return self._constant(FALSE)  # a proposition the alphabet never makes true
            return (self._letters >> bit) & 1, [FALSE, TRUE]
        if op in ("true", "false"):
            return self._constant(f)
        if op == "!":
            return self._map(self(f.children[0]), neg)
        if op in ("&", "|"):
            return self._pair(self(f.children[0]), self(f.children[1]),
                              lambda a, b: _chain(op, (a, b), text))
        if op == "X":
            return self._constant(f.children[0])
        if op == "F":
            return self._map(self(f.children[0]), lambda r: _chain("|", (r, f), text))
        if op == "G":
            return self._map(self(f.children[0]), lambda r: _chain("&", (r, f), text))
        if op == "U":
            left, right = f.children
            return self._pair(self(right), self(left),
                              lambda r, lft: _chain("|", (r, _chain("&", (lft, f), text)), text))
        raise UnsupportedFormulaError(
            f"progression is defined over ! & | X F G U, not {op!r}; use Formula.to_core() first"
        )
