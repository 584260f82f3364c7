"""A direct, textbook evaluator of LTLf on one finite trace.

It is deliberately naive (recursion over positions, no automata) so that it can serve as the
independent oracle the automata and the environments are tested against. The semantics is Spot's
LTLf (DESIGN.md section 2): traces are non-empty, ``X`` is weak next (true at the last position),
``X[!]`` strong next, ``F``/``G``/``U``/``R``/``W``/``M`` range over the remaining positions.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

from .formula import Formula

Valuation = frozenset[str] | set[str]


def holds(formula: Formula, trace: Sequence[Valuation], position: int = 0) -> bool:
    """Whether ``trace[position:]`` satisfies ``formula`` (``trace`` must be non-empty)."""
    if not trace:
        raise ValueError("LTLf traces are non-empty")
    frozen = tuple(frozenset(v) for v in trace)
    return _holds(formula, frozen, position)


@lru_cache(maxsize=200_000)
def _holds(f: Formula, w: tuple[frozenset[str], ...], i: int) -> bool:
    n = len(w)
    op = f.op
    if op == "ap":
        return f.name in w[i]
    if op == "true":
        return True
    if op == "false":
        return False
    c = f.children
    if op == "!":
        return not _holds(c[0], w, i)
    if op == "&":
        return _holds(c[0], w, i) and _holds(c[1], w, i)
    if op == "|":
        return _holds(c[0], w, i) or _holds(c[1], w, i)
    if op == "->":
        return (not _holds(c[0], w, i)) or _holds(c[1], w, i)
    if op == "<->":
        return _holds(c[0], w, i) == _holds(c[1], w, i)
    if op == "xor":
        return _holds(c[0], w, i) != _holds(c[1], w, i)
    if op == "X":
        return i == n - 1 or _holds(c[0], w, i + 1)
    if op == "X[!]":
        return i < n - 1 and _holds(c[0], w, i + 1)
    if op == "F":
        return any(_holds(c[0], w, j) for j in range(i, n))
    if op == "G":
        return all(_holds(c[0], w, j) for j in range(i, n))
    if op == "U":
        # f U g: g at some j >= i, f at every k in [i, j)
        for j in range(i, n):
            if _holds(c[1], w, j):
                return True
            if not _holds(c[0], w, j):
                return False
        return False
    if op == "M":
        # f M g = g U (f & g): f & g at some j >= i, g at every k in [i, j)
        for j in range(i, n):
            if not _holds(c[1], w, j):
                return False
            if _holds(c[0], w, j):
                return True
        return False
    if op in ("R", "W"):
        # f R g = !(!f U !g);  f W g = (f U g) | G f.
        if op == "R":
            return not _holds(Formula("U", (Formula("!", (c[0],)), Formula("!", (c[1],)))), w, i)
        return _holds(Formula("U", c), w, i) or all(_holds(c[0], w, j) for j in range(i, n))
    raise ValueError(f"unknown operator {op!r}")
