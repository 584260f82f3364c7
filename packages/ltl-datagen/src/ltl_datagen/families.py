"""Formula families people write, for evaluating agents beyond random corpus formulas.

Corpus formulas are random trees that passed a hardness filter. The tasks people give an agent
look different: the task samplers of LTL2Action (Vaezipoor et al., ICML 2021: sequences of
eventualities, possibly two in parallel, and chains of "avoid q until p", with or without a
global safety constraint) and Dwyer, Avrunin & Corbett's specification patterns (ICSE 1999:
absence, universality, existence, response, precedence). They are far easier by acceptance ratio,
and several are satisfied by holding one valuation still, which the corpus's constant filter
keeps out of training, so they test something the corpus does not.

Each family is a generator over the domain's propositions (distinct ones within a formula, drawn
with a seeded generator). ``ltl-datagen families`` writes one split per family into a corpus
file that ``ltl-agent eval`` evaluates like any other (no training split). For a domain whose
episodes happen on maps (Craft), a family keeps only formulas that the domain's solvability check
(the one ``make`` uses) finds solvable on one of its random maps, as a corpus formula must be.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .domains import Domain
from .errors import AutomatonTooLarge, LtlDatagenError
from .formula import parse

Draw = Callable[[np.random.Generator, list[str]], str]


def _pick(rng: np.random.Generator, props: list[str], k: int) -> list[str]:
    return [str(p) for p in rng.choice(props, size=k, replace=False)]


def _sequence(ps: list[str]) -> str:
    """F(p1 & F(p2 & ... F pk)): visit p1, then p2, ... (LTL2Action's sequences)."""
    text = f"F {ps[-1]}"
    for p in reversed(ps[:-1]):
        text = f"F({p} & {text})"
    return text


def _until_chain(pairs: list[tuple[str, str]]) -> str:
    """!q1 U (p1 & (!q2 U (p2 & ...))): reach each p while avoiding its q (LTL2Action's until
    tasks)."""
    q, p = pairs[-1]
    text = f"!{q} U {p}"
    for q, p in reversed(pairs[:-1]):
        text = f"!{q} U ({p} & ({text}))"
    return text


def _seq(rng, props):
    return _sequence(_pick(rng, props, int(rng.integers(2, min(4, len(props)) + 1))))


def _seq_safety(rng, props):
    k = int(rng.integers(2, min(4, len(props) - 1) + 1))
    ps = _pick(rng, props, k + 1)
    return f"{_sequence(ps[:k])} & G !{ps[k]}"


def _parallel(rng, props):
    ps = _pick(rng, props, 4)
    return f"{_sequence(ps[:2])} & {_sequence(ps[2:])}"


def _until(rng, props):
    k = int(rng.integers(1, min(3, len(props) // 2) + 1))
    ps = _pick(rng, props, 2 * k)
    return _until_chain([(ps[2 * i], ps[2 * i + 1]) for i in range(k)])


def _until_safety(rng, props):
    k = int(rng.integers(1, min(2, (len(props) - 1) // 2) + 1))
    ps = _pick(rng, props, 2 * k + 1)
    return f"({_until_chain([(ps[2 * i], ps[2 * i + 1]) for i in range(k)])}) & G !{ps[-1]}"


def _one(template: str) -> Draw:
    def draw(rng, props):
        ps = _pick(rng, props, template.count("{"))
        return template.format(*ps)

    return draw


#: name -> (generator, where it comes from). Dwyer's patterns in their global scope, written in
#: Spot syntax (``W`` and ``->`` are rewritten into the networks' operators by ``to_core``).
FAMILIES: dict[str, tuple[Draw, str]] = {
    "sequence": (_seq, "LTL2Action: a sequence of 2-4 eventualities"),
    "sequence-safety": (_seq_safety, "LTL2Action: a sequence of 2-4 eventualities & G !q"),
    "parallel": (_parallel, "LTL2Action: two sequences of 2 in parallel"),
    "until": (_until, "LTL2Action: a chain of 1-3 'avoid q until p'"),
    "until-safety": (_until_safety, "LTL2Action: a chain of 1-2 'avoid q until p' & G !r"),
    "absence": (_one("G !{}"), "Dwyer: absence, globally"),
    "universality": (_one("G {}"), "Dwyer: universality, globally"),
    "existence": (_one("F {}"), "Dwyer: existence, globally"),
    "response": (_one("G({} -> F {})"), "Dwyer: response (p is always followed by q)"),
    "precedence": (_one("!{1} W {0}"), "Dwyer: precedence (q never before p)"),
    "eventually-avoid": (_one("F {} & G !{}"), "existence with a global safety constraint"),
    "recurrence": (_one("G F {}"), "recurrence (on finite traces: p at the last step)"),
}


def family_formulas(name: str, domain: Domain, n: int, seed: int) -> list[str]:
    """Up to ``n`` distinct formulas of family ``name`` (fewer when the family has fewer)."""
    if name not in FAMILIES:
        raise LtlDatagenError(f"unknown family {name!r}; known: {', '.join(FAMILIES)}")
    draw = FAMILIES[name][0]
    props = list(domain.propositions)
    rng = np.random.default_rng([seed, sorted(FAMILIES).index(name)])
    seen: dict[str, None] = {}
    misses = 0
    while len(seen) < n and misses < 50 * n + 100:  # small families run out of new formulas
        text = draw(rng, props)
        if text in seen:
            misses += 1
        seen[text] = None
    return list(seen)


#: Candidates drawn per formula wanted when a family is filtered by solvability.
SOLVABLE_DRAWS = 4


def solvable_family_formulas(
    name: str,
    domain: Domain,
    n: int,
    seed: int,
    check: Callable[..., bool],
    horizon: int,
    n_maps: int = 4,
) -> tuple[list[str], int]:
    """The first ``n`` formulas of family ``name`` (in draw order, from up to
    ``SOLVABLE_DRAWS * n`` distinct ones) that ``check`` finds solvable within ``horizon`` steps
    on one of ``n_maps`` random maps, seeded per formula exactly as ``make`` seeds them; and how
    many candidates were checked. A formula whose check passes a memory cap is dropped."""
    from .generate import stable_seed

    kept: list[str] = []
    tried = 0
    for text in family_formulas(name, domain, SOLVABLE_DRAWS * n, seed):
        if len(kept) == n:
            break
        tried += 1
        f = parse(text, domain)
        try:
            ok = check(f, horizon=horizon, n_maps=n_maps,
                       seed=stable_seed(seed, str(f.canonicalize())))
        except AutomatonTooLarge:
            ok = False
        if ok:
            kept.append(text)
    return kept, tried
