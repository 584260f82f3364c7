"""The formula type: an immutable, binary parse tree that round-trips through Spot.

Why our own tree and not Spot's objects directly: the network mirrors a *binary* parse tree,
while Spot flattens ``a & b & c`` into one n-ary node and reorders operands. We therefore take
Spot's parse (which also defines the automaton) and turn each n-ary ``&``/``|`` into a left-deep
chain, operands sorted by their printed form (Spot's own order depends on process history).
:meth:`Formula.to_spot` rebuilds the identical Spot formula, so the tree the
network sees and the automaton the reward uses come from one object and cannot disagree (the
authors' code disagreed on ~46% of formulas, original-code.md section 3).

Printing uses Spot's syntax, parenthesising every binary sub-formula and quoting proposition names
the way Spot prints them (``"a b"``, ``"a-b"``), so any printed formula can be pasted into Spot's
tools and parses back to the same tree.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .domains import Domain
from .errors import FormulaSyntaxError, UnknownPropositionError, UnsupportedFormulaError

#: Every operator a Formula may hold, in the order that fixes node-kind ids (see
#: :func:`node_vocabulary`). The generator uses the first seven (:data:`CORE_OPERATORS`); the rest
#: are accepted from users and rewritten into those by :meth:`Formula.to_core`.
OPERATORS: tuple[str, ...] = (
    "!",
    "&",
    "|",
    "X",
    "F",
    "G",
    "U",
    "R",
    "W",
    "M",
    "->",
    "<->",
    "xor",
    "X[!]",
    "true",
    "false",
)
ARITY: dict[str, int] = {
    "!": 1,
    "X": 1,
    "F": 1,
    "G": 1,
    "X[!]": 1,
    "&": 2,
    "|": 2,
    "U": 2,
    "R": 2,
    "W": 2,
    "M": 2,
    "->": 2,
    "<->": 2,
    "xor": 2,
    "true": 0,
    "false": 0,
}
COMMUTATIVE: frozenset[str] = frozenset({"&", "|", "<->", "xor"})
#: The operators random formulas are drawn from and the agent has sub-networks for.
CORE_OPERATORS: frozenset[str] = frozenset(OPERATORS[:7])

_SPOT_KIND_TO_OP = {
    "Not": "!",
    "And": "&",
    "Or": "|",
    "X": "X",
    "strong_X": "X[!]",
    "F": "F",
    "G": "G",
    "U": "U",
    "R": "R",
    "W": "W",
    "M": "M",
    "Implies": "->",
    "Equiv": "<->",
    "Xor": "xor",
    "tt": "true",
    "ff": "false",
}
_NARY = {"&", "|"}

#: Deepest parse tree :func:`parse` accepts. Why a limit: printing, the Spot conversion and
#: ``depth`` recurse once per level of the tree, two or three Python frames each, and Python's
#: default limit of 1,000 frames was hit from about 330 nested operators (a RecursionError
#: traceback). 200 levels leave room for the callers' frames; a chain of ``n`` operands of ``&``
#: or ``|`` counts as ``n - 1`` levels, as it becomes a left-deep chain. Generated formulas have
#: at most 30 elements.
MAX_DEPTH = 200
#: Largest tree :meth:`Formula.to_core` returns. Why a limit: the rewrites of ``<->`` and ``xor``
#: copy both operands, so each nesting level doubles the tree (12 nested levels pass 4,096
#: elements); a formula people type stays far below, and the cap keeps a pathological one from
#: exhausting memory before anything is printed.
MAX_CORE_ELEMENTS = 4096
_CARET = re.compile(r">>> (?P<text>.*)\n(?P<pad> *)\^+\n(?P<msg>[^\n]+)")


@dataclass(frozen=True, slots=True)
class Formula:
    """An LTL(f) formula as a binary tree.

    ``op`` is ``"ap"`` for a proposition (its name in ``name``) or one of :data:`OPERATORS`.
    Instances are hashable values; build them with :func:`parse`, :func:`ap` and :func:`node`.
    """

    op: str
    children: tuple[Formula, ...] = ()
    name: str | None = None

    # ----------------------------------------------------------------- structure
    @property
    def is_ap(self) -> bool:
        return self.op == "ap"

    def preorder(self) -> tuple[list[Formula], np.ndarray, np.ndarray]:
        """Nodes in pre-order with the pre-order index of each node's left and right child.

        Indices come from positions, not object identity, so subtrees shared between branches
        (e.g. after :meth:`replace_ap`) still get one index per occurrence. -1 = no child.
        """
        nodes = list(self.walk())
        sizes = np.ones(len(nodes), dtype=np.int64)
        left = np.full(len(nodes), -1, dtype=np.int64)
        right = np.full(len(nodes), -1, dtype=np.int64)
        for i in range(len(nodes) - 1, -1, -1):
            arity = len(nodes[i].children)
            if arity >= 1:
                left[i] = i + 1
                sizes[i] += sizes[i + 1]
            if arity == 2:
                right[i] = i + 1 + sizes[i + 1]
                sizes[i] += sizes[right[i]]
        return nodes, left, right

    def walk(self) -> Iterator[Formula]:
        """Nodes in pre-order (parent before children, left before right)."""
        stack = [self]
        while stack:
            n = stack.pop()
            yield n
            stack.extend(reversed(n.children))

    @property
    def size(self) -> int:
        """Elements = operators + propositions (the paper's "tree nodes")."""
        return sum(1 for _ in self.walk())

    @property
    def depth(self) -> int:
        """Height of the tree; **a single proposition has depth 0** (as the authors' statistics)."""
        if not self.children:
            return 0
        return 1 + max(c.depth for c in self.children)

    def propositions(self) -> frozenset[str]:
        """Distinct propositions (the paper's "symbols")."""
        return frozenset(n.name for n in self.walk() if n.is_ap)  # type: ignore[misc]

    def operators(self) -> frozenset[str]:
        return frozenset(n.op for n in self.walk() if not n.is_ap)

    def replace_ap(self, mapping: dict[str, Formula]) -> Formula:
        """Substitute propositions (used e.g. by closer-until style rewrites)."""
        if self.is_ap:
            return mapping.get(self.name, self)  # type: ignore[arg-type]
        return Formula(self.op, tuple(c.replace_ap(mapping) for c in self.children))

    # ----------------------------------------------------------------- printing
    def __str__(self) -> str:
        if self.is_ap:
            return _ap_text(self.name)  # type: ignore[arg-type]
        if not self.children:  # true, false
            return self.op
        return _print(self, [str(c) for c in self.children])

    def __repr__(self) -> str:
        return f"Formula({str(self)!r})"

    # ----------------------------------------------------------------- Spot bridge
    def to_spot(self):  # -> spot.formula
        """The identical Spot formula (Spot re-flattens our left-deep ``&``/``|`` chains)."""
        import spot

        F = spot.formula
        if self.is_ap:
            return F.ap(self.name)
        op = self.op
        if op == "true":
            return F.tt()
        if op == "false":
            return F.ff()
        kids = [c.to_spot() for c in self.children]
        if op == "!":
            return F.Not(kids[0])
        if op == "&":
            return F.And(kids)
        if op == "|":
            return F.Or(kids)
        if op == "X":
            return F.X(kids[0])
        if op == "X[!]":
            # Spot 2.13's Python binding has no strong_X constructor and no op_strong_X constant
            return F.unop(_strong_x_kind(), kids[0])
        if op == "F":
            return F.F(kids[0])
        if op == "G":
            return F.G(kids[0])
        return {
            "U": F.U,
            "R": F.R,
            "W": F.W,
            "M": F.M,
            "->": F.Implies,
            "<->": F.Equiv,
            "xor": F.Xor,
        }[op](*kids)

    @staticmethod
    def from_spot(f) -> Formula:
        """Spot's parse as a binary tree (n-ary ``&``/``|`` become sorted left-deep chains)."""
        return _from_spot(f)[0]

    @property
    def canonical(self) -> str:
        """One string per formula (used for dedup and splits): the printed canonical tree.

        Not ``str(spot.formula)``: Spot's operand order depends on process history.
        """
        return str(self.canonicalize())

    def canonicalize(self) -> Formula:
        """Spot's parse of this formula (its trivial identities, flattening), operands sorted."""
        return self.canonical_pair()[0]

    def canonical_pair(self) -> tuple[Formula, str]:
        """``(canonicalize(), its printed form)`` at the cost of one.

        Spot parses the printed formula (one call; building it node by node through Spot's
        constructors cost twice as much, measured) and :func:`_from_spot` converts back, so the
        generator's hot loop pays for neither a second print nor a per-node round trip.
        """
        import spot

        return _from_spot(spot.formula(str(self)))

    def skeleton(self) -> str:
        """The formula with every proposition blanked, invariant under reordering ``&``/``|``.

        Two formulas with equal skeletons differ only in which propositions they name; the
        out-of-domain test splits share no skeleton with training (original-code.md section 2.7).
        """
        if self.is_ap:
            return "_"
        if self.op in _NARY:
            parts = sorted(c.skeleton() for c in _chain_operands(self, self.op))
            return "(" + f" {self.op} ".join(parts) + ")"
        if len(self.children) == 2:
            left, right = (c.skeleton() for c in self.children)
            if self.op in COMMUTATIVE:
                left, right = sorted((left, right))
            return f"({left} {self.op} {right})"
        if self.children:
            return f"{self.op}({self.children[0].skeleton()})"
        return self.op

    def to_core(self) -> Formula:
        """The same LTLf formula written with ``! & | X F G U`` and propositions only.

        Why: the agent has a sub-network for each of the generator's operators only, while people
        type all of Spot's syntax. Every rewrite is an identity of Spot's finite-trace semantics
        (the tests compare the minimal DFAs of both sides), so the result has the original's
        automaton: ``X[!] f = !X !f`` (``X`` is weak next), ``f -> g = !f | g``,
        ``f <-> g = (f & g) | (!f & !g)``, ``f xor g = (f & !g) | (!f & g)``,
        ``f R g = !(!f U !g)``, ``f W g = (f U g) | G f``, ``f M g = g U (f & g)``.

        ``true`` and ``false`` are folded away (``f & true = f``, ``true U f = F f``,
        ``f W false = G f``, ``X true = true``, ...: rules that hold on non-empty finite traces).
        The one constant no rule removes is ``X false``, "this is the last step" (Spot keeps it;
        ``X[!] true`` becomes ``!X false``); it is written ``X(p & !p)`` with the formula's first
        proposition ``p``, which holds at no step. A formula that folds to ``true`` or ``false``,
        or names no proposition, has no such form: :class:`UnsupportedFormulaError`.

        The result is canonical (Spot's parse of its own text, as :func:`parse` returns); a
        formula already in core operators is returned unchanged, so callers may apply this to
        every formula of a corpus.
        """
        if self.operators() <= CORE_OPERATORS:
            return self
        props = self.propositions()
        if not props:
            raise UnsupportedFormulaError(
                f"formula {_clip(str(self))!r} names no proposition, so it cannot be written with "
                "! & | X F G U (the networks have no node for true or false)"
            )
        core = _CoreRewrite(min(props)).rewrite(self)
        if core.op in ("true", "false"):
            raise UnsupportedFormulaError(
                f"formula {_clip(str(self))!r} is equivalent to {core.op}, which the networks "
                "have no node for; give a formula that depends on its propositions"
            )
        size, depth = _dag_size_and_depth(core)
        if size > MAX_CORE_ELEMENTS or depth > MAX_DEPTH:
            raise UnsupportedFormulaError(
                f"formula {_clip(str(self))!r} written with ! & | X F G U has {size} elements and "
                f"{depth} levels (at most {MAX_CORE_ELEMENTS} and {MAX_DEPTH}: each nested <-> or "
                "xor doubles the tree); simplify the formula"
            )
        return core.canonicalize()

    # ----------------------------------------------------------------- arrays
    def tree_arrays(self, vocabulary: dict[str, int]) -> tuple[np.ndarray, np.ndarray]:
        """Pre-order node kinds and child indices, as consumers (envs, networks) store them.

        Returns ``(kinds, children)``: ``kinds[i]`` is ``vocabulary[op or proposition]``;
        ``children[i] = (left, right)`` with ``-1`` for a missing child. Node 0 is the root and
        every child has a larger index than its parent, so iterating indices backwards visits
        children before parents.
        """
        nodes, left, right = self.preorder()
        kinds = np.empty(len(nodes), dtype=np.int16)
        for i, n in enumerate(nodes):
            key = n.name if n.is_ap else n.op
            try:
                kinds[i] = vocabulary[key]
            except KeyError:
                raise UnsupportedFormulaError(
                    f"formula {str(self)!r}: {key!r} is not in the node vocabulary"
                ) from None
        children = np.stack([left, right], axis=1).astype(np.int16)
        return kinds, children


_TRUE = Formula("true")
_FALSE = Formula("false")


class _CoreRewrite:
    """:meth:`Formula.to_core`'s rewrite: each operator through constructors that fold constants.

    Subtrees are shared, not copied (``f <-> g`` refers to ``f`` twice), so the result is a DAG;
    :func:`_dag_size_and_depth` sizes it before anything walks it as a tree.
    """

    def __init__(self, filler: str) -> None:
        # p & !p: false at every step, for the X false that no rule removes
        self.never = Formula("&", (Formula("!", (ap(filler),)), ap(filler)))

    def rewrite(self, f: Formula) -> Formula:
        if f.is_ap or f.op in ("true", "false"):
            return f
        op = f.op
        a, *rest = (self.rewrite(c) for c in f.children)
        if op == "!":
            return self.not_(a)
        if op == "X":
            return self.x(a)
        if op == "X[!]":
            return self.not_(self.x(self.not_(a)))
        if op in ("F", "G"):
            return self.f_or_g(op, a)
        (b,) = rest
        if op == "&":
            return self.and_(a, b)
        if op == "|":
            return self.or_(a, b)
        if op == "U":
            return self.until(a, b)
        if op == "->":
            return self.or_(self.not_(a), b)
        if op == "<->":
            return self.or_(self.and_(a, b), self.and_(self.not_(a), self.not_(b)))
        if op == "xor":
            return self.or_(self.and_(a, self.not_(b)), self.and_(self.not_(a), b))
        if op == "R":
            return self.not_(self.until(self.not_(a), self.not_(b)))
        if op == "W":
            return self.or_(self.until(a, b), self.f_or_g("G", a))
        if op == "M":
            return self.until(b, self.and_(a, b))
        raise UnsupportedFormulaError(f"unknown operator {op!r}")  # pragma: no cover

    @staticmethod
    def not_(a: Formula) -> Formula:
        if a.op == "true":
            return _FALSE
        if a.op == "false":
            return _TRUE
        return a.children[0] if a.op == "!" else Formula("!", (a,))

    @staticmethod
    def and_(a: Formula, b: Formula) -> Formula:
        if "false" in (a.op, b.op):
            return _FALSE
        if a.op == "true":
            return b
        return a if b.op == "true" else Formula("&", (a, b))

    @staticmethod
    def or_(a: Formula, b: Formula) -> Formula:
        if "true" in (a.op, b.op):
            return _TRUE
        if a.op == "false":
            return b
        return a if b.op == "false" else Formula("|", (a, b))

    def x(self, a: Formula) -> Formula:
        # weak next: X true holds everywhere; X false only at the last step
        if a.op == "true":
            return _TRUE
        return Formula("X", (self.never if a.op == "false" else a,))

    @staticmethod
    def f_or_g(op: str, a: Formula) -> Formula:
        return a if a.op in ("true", "false") else Formula(op, (a,))  # F/G of a constant: itself

    @staticmethod
    def until(a: Formula, b: Formula) -> Formula:
        if b.op in ("true", "false"):
            return b  # a U true = true (traces are non-empty); a U false = false
        if a.op == "true":
            return Formula("F", (b,))
        return b if a.op == "false" else Formula("U", (a, b))


def _dag_size_and_depth(f: Formula) -> tuple[int, int]:
    """Elements and depth of ``f`` as a tree, computed on its shared subtrees without recursion
    (as a tree it may be far larger than in memory)."""
    memo: dict[int, tuple[int, int]] = {}
    stack = [f]
    while stack:
        g = stack[-1]
        if id(g) in memo:
            stack.pop()
            continue
        pending = [c for c in g.children if id(c) not in memo]
        if pending:
            stack.extend(pending)
            continue
        stack.pop()
        kids = [memo[id(c)] for c in g.children]
        memo[id(g)] = (1 + sum(s for s, _ in kids), 1 + max(d for _, d in kids) if kids else 0)
    return memo[id(f)]


#: :func:`_from_spot`'s memo: Spot formula id -> (the Spot formula, our tree, its printed form).
#: Spot hash-conses formulas, so the subformulas of random formulas recur, and each is converted
#: once per process; the Spot formula is kept so that its id is not given to another one while
#: the entry lives. Cleared whole at the limit (about 40 MB).
_FROM_SPOT: dict[int, tuple[object, Formula, str]] = {}
_FROM_SPOT_LIMIT = 100_000


def _from_spot(f) -> tuple[Formula, str]:
    """:meth:`Formula.from_spot` with the printed form of the tree, memoised per Spot formula.

    The operands of an n-ary ``&``/``|`` are sorted by printed form because Spot orders them by
    internal ids that depend on the order in which a process created formulas; the memo hands
    every subtree's printed form up with it, so nothing is printed twice.
    """
    key = f.id()
    hit = _FROM_SPOT.get(key)
    if hit is not None:
        return hit[1], hit[2]
    kind = f.kindstr()
    if kind == "ap":
        name = f.ap_name()
        if name in ARITY:
            # tree_ops, node vocabularies and the networks name nodes by label alone
            raise UnsupportedFormulaError(
                f"proposition {_ap_text(name)} has the name of an operator; rename it"
            )
        tree = Formula("ap", (), name)
        text = _ap_text(name)
    else:
        op = _SPOT_KIND_TO_OP.get(kind)
        if op is None:
            raise UnsupportedFormulaError(
                f"formula {str(f)!r} uses {kind!r}, which is not an LTL operator over propositions "
                "(SERE/PSL operators are not supported)"
            )
        kids = [_from_spot(c) for c in f]
        if op in _NARY:
            kids.sort(key=lambda kid: kid[1])
            tree, text = kids[0]
            for kid, kid_text in kids[1:]:
                tree = Formula(op, (tree, kid))
                text = _print(tree, [text, kid_text])
        elif kids:
            tree = Formula(op, tuple(kid for kid, _ in kids))
            text = _print(tree, [kid_text for _, kid_text in kids])
        else:
            tree = Formula(op)
            text = op
    if len(_FROM_SPOT) >= _FROM_SPOT_LIMIT:
        _FROM_SPOT.clear()
    _FROM_SPOT[key] = (f, tree, text)
    return tree, text


def _wrap(child: Formula, text: str) -> str:
    """A child's printed form as its parent prints it: binary sub-formulas parenthesised."""
    return f"({text})" if len(child.children) == 2 else text


def _print(node: Formula, kid_texts: list[str]) -> str:
    """``str(node)`` of an operator node from its children's printed forms: the printing rules,
    shared by :meth:`Formula.__str__` and :func:`_from_spot`."""
    inner = [_wrap(c, t) for c, t in zip(node.children, kid_texts)]
    if len(inner) == 1:
        return f"{node.op}{'' if node.op == '!' else ' '}{inner[0]}"
    return f"{inner[0]} {node.op} {inner[1]}"


@lru_cache(maxsize=4096)
def _ap_text(name: str) -> str:
    """A proposition as Spot prints it: bare if Spot reads it back bare, else double-quoted."""
    import spot

    return str(spot.formula.ap(name))


@lru_cache(maxsize=1)
def _strong_x_kind() -> int:
    import spot

    return spot.formula("X[!] p").kind()


def _spot_depth(f) -> int:
    """An upper bound on the depth of ``Formula.from_spot(f)``, computed without recursion.

    Exact except for n-ary ``&``/``|``, counted as their longest possible left-deep chain.
    """
    memo: dict[int, int] = {}
    stack = [f]
    while stack:
        g = stack[-1]
        if g.id() in memo:
            stack.pop()
            continue
        kids = list(g)
        pending = [c for c in kids if c.id() not in memo]
        if pending:
            stack.extend(pending)
            continue
        stack.pop()
        memo[g.id()] = max(memo[c.id()] for c in kids) + max(1, len(kids) - 1) if kids else 0
    return memo[f.id()]


def _chain_operands(f: Formula, op: str) -> list[Formula]:
    out: list[Formula] = []
    stack = [f]
    while stack:
        n = stack.pop()
        if n.op == op:
            stack.extend(reversed(n.children))
        else:
            out.append(n)
    return out


def ap(name: str) -> Formula:
    return Formula("ap", (), name)


def node(op: str, *children: Formula) -> Formula:
    """Build an operator node, checking its arity."""
    if op not in ARITY:
        raise UnsupportedFormulaError(f"unknown operator {op!r}")
    if ARITY[op] != len(children):
        raise UnsupportedFormulaError(
            f"operator {op!r} takes {ARITY[op]} operands, got {len(children)}"
        )
    return Formula(op, tuple(children))


def node_vocabulary(domain: Domain, extra: Iterable[str] = ()) -> dict[str, int]:
    """Node-kind ids for a domain: 0 is padding, then :data:`OPERATORS`, then propositions.

    ``extra`` appends more proposition names (the Craft env's ``closer_p`` twins).
    """
    names = [*OPERATORS, *domain.propositions, *extra]
    return {name: i + 1 for i, name in enumerate(names)}


def parse(text: str, domain: Domain | None = None) -> Formula:
    """Parse a formula in Spot's syntax into its canonical binary tree.

    Raises :class:`FormulaSyntaxError` with the column of the first problem, and
    :class:`UnknownPropositionError` if ``domain`` is given and the formula names a proposition
    outside it.
    """
    import spot

    if not isinstance(text, str) or not text.strip():
        raise FormulaSyntaxError(str(text), None, "empty formula")
    try:
        f = spot.formula(text)
    except SyntaxError as exc:
        m = _CARET.search(str(exc))
        if m:
            raise FormulaSyntaxError(text, len(m["pad"]) - 3, m["msg"].strip()) from None
        raise FormulaSyntaxError(text, None, " ".join(str(exc).split())) from None
    if not f.is_ltl_formula():
        raise UnsupportedFormulaError(
            f"formula {text!r} is not plain LTL (SERE/PSL operators are not supported)"
        )
    depth = _spot_depth(f)
    if depth > MAX_DEPTH:
        raise UnsupportedFormulaError(
            f"formula {_clip(text)!r} has a parse tree {depth} levels deep (n operands of & "
            f"or | count as n - 1 levels); at most {MAX_DEPTH} are supported"
        )
    tree = Formula.from_spot(f)
    if domain is not None:
        unknown = sorted(tree.propositions() - set(domain.propositions))
        if unknown:
            raise UnknownPropositionError(
                f"formula {text!r} names {', '.join(map(repr, unknown))}, not propositions of the "
                f"{domain.name} domain ({', '.join(domain.propositions)})"
            )
    return tree


def _clip(text: str, width: int = 60) -> str:
    """``text`` shortened for a one-line message."""
    return text if len(text) <= width else text[: width - 3] + "..."
