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

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from .errors import UnsupportedFormulaError
from .formula import CORE_OPERATORS, Formula, _chain_operands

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


def _chain(op: str, parts: Iterable[Formula]) -> Formula:
    """``&`` or ``|`` of ``parts``: flattened, folded, de-duplicated, sorted by printed form."""
    absorbing, neutral = (FALSE, TRUE) if op == "&" else (TRUE, FALSE)
    seen: dict[str, Formula] = {}
    for p in parts:
        for q in _chain_operands(p, op):
            if q == absorbing:
                return absorbing
            if q != neutral:
                seen.setdefault(str(q), q)
    if not seen:
        return neutral
    items = set(seen.values())
    if any(neg(q) in items for q in items):  # f & !f = false, f | !f = true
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
    """
    props = dfa.propositions
    n, width = dfa.table.shape
    sink = dfa.accepting & (dfa.table == np.arange(n)[:, None]).all(axis=1)
    out: list[Formula | None] = [None] * n

    def settle(q: int, g: Formula) -> Formula:
        return FALSE if dfa.dead[q] else TRUE if sink[q] else g

    out[0] = settle(0, simplify(formula))
    layer = [0]
    letters = [frozenset(p for i, p in enumerate(props) if (v >> i) & 1) for v in range(width)]
    while layer:
        found: dict[int, Formula] = {}
        for q in layer:
            for v in range(width):
                d = int(dfa.table[q, v])
                if out[d] is not None:
                    continue
                g = settle(d, progress(out[q], letters[v]))  # type: ignore[arg-type]
                best = found.get(d)
                if best is None or (g.size, str(g)) < (best.size, str(best)):
                    found[d] = g
        for d, g in found.items():
            out[d] = g
        layer = sorted(found)
    missing = [q for q in range(n) if out[q] is None]
    if missing:
        raise ValueError(f"DFA states {missing} are unreachable from state 0 (not a minimal DFA)")
    return out  # type: ignore[return-value]
