"""The hardness filter of DESIGN.md section 3, decided exactly on the minimal DFA.

A formula is rejected if its DFA has one state, it accepts no trace of length T, some constant
sequence (one valuation repeated T times) is accepted, or its acceptance ratio exceeds
``max_accept_ratio``. Why 1e-3 and not the paper's 1e-6 by default: at 1e-6 almost every surviving
formula has the shape "one valuation, then a constant", a narrow and repetitive corpus (measured
evidence in DESIGN.md section 3). Both thresholds stay one option away.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass

import numpy as np

from .automaton import DFA, compile_formula, domain_propositions
from .counting import acceptance_ratio, count_table
from .domains import Domain
from .errors import AutomatonTooLarge
from .formula import Formula


@dataclass(frozen=True)
class HardnessConfig:
    """Every threshold of the filter; written into the corpus metadata."""

    horizon: int = 15
    max_accept_ratio: float = 1e-3
    reject_constant: bool = True
    #: Also reject formulas accepted by "one valuation, then one valuation held to the end".
    #: Off by default (DESIGN.md section 3 does not ask for it); see ``ltl-datagen stats``: with
    #: the default filter one such trace alone solves about a quarter of a Symbol corpus.
    reject_two_piece: bool = False
    min_states: int = 2

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Verdict:
    """The outcome of the filter for one canonical formula, with what it computed."""

    formula: Formula
    dfa: DFA | None  # None only for a rejection answered from the cache
    count: int
    ratio: float
    reason: str  # "" if accepted, else why it was rejected
    rows: list[list[int]] | None = None  # count table, reused for uniform trace sampling
    cached: bool = False

    @property
    def accepted(self) -> bool:
        return not self.reason


def constant_accepted(dfa: DFA, horizon: int, domain: Domain) -> bool:
    """Whether some valuation repeated ``horizon`` times is accepted."""
    local = np.unique(dfa.local_valuations(np.arange(1 << domain.k), domain))
    state = np.zeros(local.shape, dtype=np.int64)
    for _ in range(horizon):
        state = dfa.table[state, local]
    return bool(dfa.accepting[state].any())


def two_piece_accepted(dfa: DFA, horizon: int, domain: Domain) -> bool:
    """Whether some trace ``u v v ... v`` (``horizon`` letters) is accepted."""
    local = np.unique(dfa.local_valuations(np.arange(1 << domain.k), domain))
    state = np.broadcast_to(dfa.table[0, local][:, None], (len(local), len(local)))
    for _ in range(horizon - 1):
        state = dfa.table[state, local[None, :]]
    return bool(dfa.accepting[state].any())


#: A printed formula's words: a quoted proposition, or a bare word (an operator keyword or a
#: proposition; Spot quotes a proposition that would read as a keyword).
_WORD = re.compile(r'"(?:[^"\\]|\\.)*"|[A-Za-z_.][A-Za-z0-9_.]*')
_KEYWORDS = frozenset({"X", "F", "G", "U", "R", "W", "M", "xor", "true", "false"})


def pattern_key(formula: Formula, text: str | None = None) -> str:
    """The printed formula with propositions renamed ``p0, p1, ...`` in order of first occurrence.

    Every reason to reject is invariant under renaming propositions (a bijection of valuations
    preserves automaton size, constant sequences and counts), so one verdict serves all renamings:
    two formulas with one key are renamings of each other. ``text``: ``str(formula)`` when the
    caller has it. The renaming works on the printed words, and the operands are not sorted
    again after it: 10 times cheaper than renaming the tree and re-sorting it (9 against 90 us a
    Symbol candidate), for about 5% fewer hits (measured on 30 training tasks).
    """
    names: dict[str, str] = {}

    def rename(m: re.Match) -> str:
        word = m.group(0)
        if word in _KEYWORDS:
            return word
        return names.setdefault(word, f"p{len(names)}")

    return _WORD.sub(rename, str(formula) if text is None else text)


#: The rejection reason of a formula whose compilation passed a memory cap of the automaton module
#: (the same words the Craft solvability search's cap is counted under).
OVER_CAP = "automaton over memory cap"
_REJECTED: dict[tuple[str, str | bytes, HardnessConfig], str] = {}
#: About 150 bytes an entry: a worker stays under 150 MB of remembered rejections.
_CACHE_LIMIT = 1_000_000


def cached_rejection(domain: Domain, pattern: str | bytes, config: HardnessConfig) -> str | None:
    """Why a formula with this renaming-invariant ``pattern`` was rejected before, if it was.

    ``pattern`` is a :func:`pattern_key` (canonical formula) or a
    :meth:`~.trees.TreeBatch.pattern_keys` entry (raw sampled tree); the two kinds never collide.
    """
    return _REJECTED.get((domain.name, pattern, config))


def remember_rejection(
    domain: Domain, pattern: str | bytes, config: HardnessConfig, reason: str
) -> None:
    """Remember a rejection for every renaming of ``pattern`` (this process only).

    A memory-cap rejection is never remembered: it depends on Spot's automaton for the exact
    syntax, which may differ between renamings.
    """
    if not reason or reason == OVER_CAP:
        return
    if len(_REJECTED) >= _CACHE_LIMIT:
        _REJECTED.clear()
    _REJECTED[(domain.name, pattern, config)] = reason


def judge(
    formula: Formula, domain: Domain, config: HardnessConfig, constant_checked: bool = False,
    text: str | None = None,
) -> Verdict:
    """Compile a canonical formula and apply the filter; cheap checks first.

    Rejections are remembered per process by :func:`pattern_key`, so a renaming of a formula
    already rejected costs no automaton. Only speed depends on this cache, never the outcome.
    ``constant_checked``: the caller has already found, exactly, that no constant sequence
    satisfies the formula (the bit-parallel filter on the tree it came from), so the automaton
    is not asked again. ``text``: the formula's printed form, when the caller has it.
    """
    key = pattern_key(formula, text)
    reason = cached_rejection(domain, key, config)
    if reason is not None:
        return Verdict(formula, None, -1, float("nan"), reason, cached=True)
    verdict = _judge(formula, domain, config, constant_checked)
    remember_rejection(domain, key, config, verdict.reason)
    return verdict


def _judge(
    formula: Formula, domain: Domain, config: HardnessConfig, constant_checked: bool = False
) -> Verdict:
    try:
        dfa = compile_formula(formula, domain_propositions(formula, domain))
    except AutomatonTooLarge:
        return Verdict(formula, None, -1, float("nan"), OVER_CAP)
    if dfa.n_states < config.min_states:
        return Verdict(formula, dfa, -1, float("nan"), "trivial automaton")
    if (
        config.reject_constant
        and not constant_checked
        and constant_accepted(dfa, config.horizon, domain)
    ):
        return Verdict(formula, dfa, -1, float("nan"), "constant sequence accepted")
    if config.reject_two_piece and two_piece_accepted(dfa, config.horizon, domain):
        return Verdict(formula, dfa, -1, float("nan"), "two-piece sequence accepted")
    rows = count_table(dfa, config.horizon, domain.k)
    count = rows[config.horizon][0]
    ratio = acceptance_ratio(count, config.horizon, domain.k)
    if count == 0:
        return Verdict(formula, dfa, 0, 0.0, "no accepted trace")
    if ratio > config.max_accept_ratio:
        return Verdict(formula, dfa, count, ratio, "acceptance ratio too high")
    return Verdict(formula, dfa, count, ratio, "", rows)
