"""The hardness filter of DESIGN.md section 3, decided exactly on the minimal DFA.

A formula is rejected if its DFA has one state, it accepts no trace of length T, some constant
sequence (one valuation repeated T times) is accepted, or its acceptance ratio exceeds
``max_accept_ratio``. Why 1e-3 and not the paper's 1e-6 by default: at 1e-6 almost every surviving
formula has the shape "one valuation, then a constant", a narrow and repetitive corpus (measured
evidence in DESIGN.md section 3). Both thresholds stay one option away.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from .automaton import DFA, compile_formula, domain_propositions
from .bitparallel import evaluate, traces_to_masks
from .counting import acceptance_ratio, count_table
from .domains import Domain
from .errors import AutomatonTooLarge
from .formula import Formula
from .trees import TreeBatch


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
    dfa: DFA | None  # None only for a rejection without an automaton (cache, cap, sampling)
    count: int
    ratio: float
    reason: str  # "" if accepted, else why it was rejected
    rows: list[list[int]] | None = None  # count table, reused for uniform trace sampling
    cached: bool = False
    sampled: bool = False  # rejected by :func:`sampled_too_easy`, no automaton built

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


#: Uniform random traces a tree is evaluated on before Spot (:func:`sampled_too_easy`), and the
#: bound on the chance that a formula at the ratio cap is rejected by them.
SAMPLED_TRACES = 512
SAMPLED_FALSE_REJECT = 1e-15
TOO_EASY = "acceptance ratio too high"


@lru_cache(maxsize=8)
def _sample_masks(k: int, horizon: int) -> np.ndarray:
    """Proposition masks of :data:`SAMPLED_TRACES` uniform traces: one fixed, seeded set."""
    rng = np.random.default_rng(np.random.SeedSequence(0x1DEA, spawn_key=(k, horizon)))
    return traces_to_masks(rng.integers(0, 1 << k, size=(SAMPLED_TRACES, horizon)), k)


@lru_cache(maxsize=64)  # asked once per task and per partner search, with a few distinct caps
def sampled_threshold(n: int, max_ratio: float, bound: float = SAMPLED_FALSE_REJECT) -> int | None:
    """Fewest accepted of ``n`` uniform traces that rejects with false-reject chance <= ``bound``.

    For a formula of acceptance ratio ``p <= max_ratio`` the accepted count is Binomial(n, p),
    and by the Chernoff bound ``P(X >= t) <= exp(-n D(t/n || max_ratio))`` (``D`` the binary
    relative entropy, increasing in the ratio below ``t/n``). ``None`` where no count can
    (a cap near 1).
    """
    need = math.log(1 / bound)
    for t in range(math.floor(n * max_ratio) + 1, n + 1):
        a = t / n
        d = a * math.log(a / max_ratio)
        if a < 1:
            d += (1 - a) * math.log((1 - a) / (1 - max_ratio))
        if n * d >= need:
            return t
    return None


def sampled_too_easy(batch: TreeBatch, domain: Domain, config: HardnessConfig) -> np.ndarray:
    """Trees that accept so many of a fixed set of uniform traces that their ratio is over the cap.

    A cheap stand-in for the automaton's exact count on the clearly easy: bit-parallel LTLf on
    :data:`SAMPLED_TRACES` seeded uniform traces, rejecting at :func:`sampled_threshold`'s count,
    so a formula whose exact ratio is within the cap is refused with chance below
    :data:`SAMPLED_FALSE_REJECT` (and the traces are one fixed set, so the outcome is a function
    of the formula alone, the same in every task and worker). With it the default Symbol command
    writes the same rows as without it. Trees over the domain's operators.
    """
    t = sampled_threshold(SAMPLED_TRACES, config.max_accept_ratio)
    if t is None or not len(batch):
        return np.zeros(len(batch), dtype=bool)
    accepted = evaluate(batch, _sample_masks(domain.k, config.horizon), config.horizon, domain)
    return accepted.sum(axis=1) >= t


def judge(
    formula: Formula, domain: Domain, config: HardnessConfig, constant_checked: bool = False,
    text: str | None = None, sampled_easy: bool = False,
) -> Verdict:
    """Compile a canonical formula and apply the filter; cheap checks first.

    Rejections are remembered per process by :func:`pattern_key`, so a renaming of a formula
    already rejected costs no automaton. Only speed depends on this cache, never the outcome.
    ``constant_checked``: the caller has already found, exactly, that no constant sequence
    satisfies the formula (the bit-parallel filter on the tree it came from), so the automaton
    is not asked again. ``sampled_easy``: :func:`sampled_too_easy` found the tree it came from
    too easy, so it is rejected without an automaton. ``text``: the formula's printed form,
    when the caller has it.
    """
    key = pattern_key(formula, text)
    reason = cached_rejection(domain, key, config)
    if reason is not None:
        return Verdict(formula, None, -1, float("nan"), reason, cached=True)
    if sampled_easy:
        verdict = Verdict(formula, None, -1, float("nan"), TOO_EASY, sampled=True)
    else:
        verdict = _judge(formula, domain, config, constant_checked)
    remember_rejection(domain, key, config, verdict.reason)
    return verdict


def judged_by(v: Verdict) -> str:
    """The stats counter a verdict goes under: what it cost (cache, sampling, or a Spot call)."""
    return "cached_rejections" if v.cached else "sampled_rejections" if v.sampled else "spot_calls"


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
        return Verdict(formula, dfa, count, ratio, TOO_EASY)
    return Verdict(formula, dfa, count, ratio, "", rows)
