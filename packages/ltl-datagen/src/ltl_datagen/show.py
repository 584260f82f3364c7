"""Human-readable description of one formula: tree, canonical form, DFA, exact counts."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .automaton import DFA, compile_formula, domain_propositions
from .counting import acceptance_ratio, accepted_count
from .domains import CRAFT, SYMBOL, Domain
from .errors import LtlDatagenError
from .formula import Formula, parse

#: Horizon of the count when neither ``--horizon`` nor a corpus gives one (the corpora's default).
DEFAULT_HORIZON = 15

#: Most distinct propositions a formula given on the command line may name. Why: its DFA, its
#: guards (one Boolean minimisation per transition) and the count run over all ``2**n``
#: valuations; 9 (the Craft alphabet) takes about 2 s, 10 took 9 s and 315 MB, 12 did not finish
#: in a minute.
MAX_SHOW_PROPOSITIONS = 9


def render_tree(f: Formula) -> str:
    """The parse tree drawn with box characters, one node per line."""
    lines: list[str] = []

    def visit(n: Formula, prefix: str, last: bool, root: bool) -> None:
        label = str(n) if n.is_ap else n.op
        lines.append(label if root else f"{prefix}{'└── ' if last else '├── '}{label}")
        child_prefix = "" if root else prefix + ("    " if last else "│   ")
        for i, c in enumerate(n.children):
            visit(c, child_prefix, i == len(n.children) - 1, False)

    visit(f, "", True, True)
    return "\n".join(lines)


def guard_text(dfa: DFA, valuations: np.ndarray) -> str:
    """A compact Boolean formula (Spot's irredundant sum of products) for a set of valuations."""
    import spot

    props = dfa.propositions
    if len(valuations) == dfa.table.shape[1]:
        return "1"
    terms = [
        spot.formula.And(
            [
                spot.formula.ap(p) if (v >> i) & 1 else spot.formula.Not(spot.formula.ap(p))
                for i, p in enumerate(props)
            ]
        )
        for v in valuations
    ]
    opts = spot.tl_simplifier_options()
    opts.boolean_to_isop = True
    return str(spot.tl_simplifier(opts).simplify(spot.formula.Or(terms)))


def render_dfa(dfa: DFA) -> str:
    lines = [
        f"DFA: {dfa.n_states} states over ({', '.join(dfa.propositions) or 'no propositions'})"
    ]
    for s in range(dfa.n_states):
        flags = [
            x
            for x, on in (
                ("initial", s == 0),
                ("accepting", dfa.accepting[s]),
                ("dead", dfa.dead[s]),
            )
            if on
        ]
        lines.append(f"  state {s}" + (f" ({', '.join(flags)})" if flags else ""))
        for d in np.unique(dfa.table[s]):
            vals = np.flatnonzero(dfa.table[s] == d)
            lines.append(f"    [{guard_text(dfa, vals)}] -> {int(d)}")
    return "\n".join(lines)


def _pick_domain(f: Formula, name: str | None) -> Domain:
    if name is not None:
        return {"symbol": SYMBOL, "craft": CRAFT}[name]
    props = f.propositions()
    for d in (SYMBOL, CRAFT):
        if props <= set(d.propositions):
            return d
    return Domain("formula", tuple(sorted(props)), (), ())


def describe(
    text: str, corpus: Path | None, domain: str | None, horizon: int | None = None
) -> str:
    """Everything ``ltl-datagen show`` prints.

    With ``corpus``, ``text`` is a row id and the corpus fixes the domain (``domain``, if given,
    must agree, since counting a Craft formula over the Symbol alphabet means nothing);
    ``horizon`` may differ from the corpus's, to see the same formula counted at another length.
    """
    header = []
    if corpus is not None:
        from .corpus import read_corpus

        try:
            row_id = int(text)
        except ValueError:
            raise LtlDatagenError(
                f"with --corpus, FORMULA must be a row id, not {text!r}"
            ) from None
        c = read_corpus(corpus)
        if domain is not None and domain != c.domain.name:
            raise LtlDatagenError(
                f"--domain {domain} does not apply: {corpus} is a {c.domain.name} corpus"
            )
        rec = c.find(row_id)
        f, dom = rec.formula, c.domain
        header.append(f"row {row_id} of {corpus} (split {rec.split})")
        if horizon is not None and horizon != c.horizon:
            header.append(f"counted at horizon {horizon}; the corpus uses {c.horizon}")
        horizon = horizon or c.horizon
    else:
        dom_obj = None if domain is None else {"symbol": SYMBOL, "craft": CRAFT}[domain]
        f = parse(text, dom_obj)
        n_props = len(f.propositions())
        if n_props > MAX_SHOW_PROPOSITIONS:
            raise LtlDatagenError(
                f"formula names {n_props} propositions; show handles at most "
                f"{MAX_SHOW_PROPOSITIONS} (its automaton and count grow as 2^propositions)"
            )
        dom = _pick_domain(f, domain)
        if dom.name not in ("symbol", "craft"):
            header.append(
                "note: not every proposition is in the symbol or the craft domain, so the count "
                f"is over the formula's own propositions ({', '.join(map(_ap, dom.propositions))})"
            )
        horizon = horizon or DEFAULT_HORIZON
    dfa = compile_formula(f, domain_propositions(f, dom))
    count = accepted_count(dfa, horizon, dom.k)
    total = 1 << (dom.k * horizon)
    out = [
        *header,
        f"formula:    {f}",
        f"canonical:  {f.canonical}",
        f"skeleton:   {f.skeleton()}",
        f"elements:   {f.size}   propositions: {len(f.propositions())}   depth: {f.depth} "
        "(a single proposition has depth 0)",
        "",
        "parse tree:",
        render_tree(f),
        "",
        render_dfa(dfa),
        "",
        f"accepted traces of length {horizon} over the {dom.name} alphabet "
        f"({dom.k} propositions): {count} of {total}",
        f"acceptance ratio: {acceptance_ratio(count, horizon, dom.k):.6g}",
    ]
    return "\n".join(out)


def _ap(name: str) -> str:
    return str(Formula("ap", (), name))
