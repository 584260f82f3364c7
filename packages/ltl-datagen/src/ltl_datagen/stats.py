"""Corpus statistics: the paper's formula table, acceptance ratios, and the best blind agent.

"Best formula-blind agent": the largest share of a split's formulas that one single trace
satisfies. A deterministic agent that ignores the formula always emits one trace, so this is what
a "no language" baseline can score at best. It is searched over every trace "one valuation, then one
valuation held to the end" (constants included; every pair for Symbol, 4,096 pairs for Craft), over
accepted traces sampled uniformly from the split's own formulas (a trace accepted by one formula
is the natural candidate to be accepted by many), then the three best are improved by hill
climbing (change one letter while that solves more formulas). A search, so a lower bound on the
true maximum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .corpus import Corpus
from .counting import sample_accepted


def _solved(runners: list, traces: np.ndarray) -> np.ndarray:
    """How many of the formulas accept each trace (domain valuations, shape ``(R, T)``)."""
    hits = np.zeros(len(traces), dtype=np.int64)
    for dfa, bits in runners:
        local = np.zeros(traces.shape, dtype=np.int64)
        for i, b in enumerate(bits):
            local |= ((traces >> b) & 1) << i
        hits += dfa.accepting[dfa.run(local)]
    return hits


def _hill_climb(runners: list, trace: np.ndarray, solved: int, n_valuations: int):
    """Improve a trace one letter at a time while some change solves more formulas."""
    horizon = len(trace)
    while True:
        neighbours = np.repeat(trace[None, :], horizon * n_valuations, axis=0)
        pos = np.repeat(np.arange(horizon), n_valuations)
        neighbours[np.arange(len(neighbours)), pos] = np.tile(np.arange(n_valuations), horizon)
        hits = _solved(runners, neighbours)
        j = int(hits.argmax())
        if hits[j] <= solved:
            return trace, solved
        trace, solved = neighbours[j], int(hits[j])


@dataclass
class SplitStats:
    split: str
    n: int
    propositions: tuple[float, float]
    elements: tuple[float, float]
    depth: tuple[float, float]
    dfa_states: tuple[float, float]
    ratio_quantiles: dict[str, float]
    blind_share: float
    blind_trace: list[int]
    probes: int


def _mean_sd(x: np.ndarray) -> tuple[float, float]:
    return (float(x.mean()), float(x.std())) if x.size else (float("nan"), float("nan"))


def split_stats(corpus: Corpus, split: str, probe_formulas: int = 500, seed: int = 0) -> SplitStats:
    """Statistics of one split; ``probe_formulas`` formulas each contribute 2 sampled traces."""
    idx = corpus.split_indices(split)
    t = corpus.table.take(idx)
    col = lambda name: np.asarray(t.column(name).to_numpy(zero_copy_only=False), dtype=float)
    ratios = col("accept_ratio")
    records = list(corpus.records(split))
    domain, horizon = corpus.domain, corpus.horizon
    rng = np.random.default_rng(seed)
    n_val = 1 << domain.k
    # One valuation then another held to the end (constants included): the shape that solves
    # most formulas the constant filter lets through. All pairs for Symbol, a sample for Craft.
    if n_val * n_val <= 4096:
        first, rest = np.divmod(np.arange(n_val * n_val), n_val)
    else:
        first, rest = rng.integers(0, n_val, (2, 4096))
        first[:n_val], rest[:n_val] = np.arange(n_val), np.arange(n_val)
    probes = [np.concatenate([first[:, None], np.repeat(rest[:, None], horizon - 1, axis=1)], 1)]
    chosen = rng.choice(len(records), size=min(probe_formulas, len(records)), replace=False)
    for j in chosen:
        r = records[int(j)]
        if r.accepted_count > 0:
            probes.append(sample_accepted(r.dfa, horizon, domain, 2, int(rng.integers(2**63))))
    traces = np.concatenate(probes)
    runners = [(r.dfa, r.dfa.gather_bits(domain.propositions)) for r in records]
    hits = _solved(runners, traces)
    best_trace, best = traces[0], -1
    for start in np.argsort(-hits, kind="stable")[:3]:
        trace, solved = _hill_climb(runners, traces[start], int(hits[start]), n_val)
        if solved > best:
            best_trace, best = trace, solved
    q = [0.0, 0.1, 0.5, 0.9, 1.0]
    return SplitStats(
        split=split,
        n=len(records),
        propositions=_mean_sd(col("propositions")),
        elements=_mean_sd(col("elements")),
        depth=_mean_sd(col("depth")),
        dfa_states=_mean_sd(col("dfa_states")),
        ratio_quantiles={f"q{int(p * 100)}": float(np.quantile(ratios, p)) for p in q},
        blind_share=best / len(records),
        blind_trace=best_trace.tolist(),
        probes=len(traces),
    )


def format_table(rows: list[SplitStats], domain_props: tuple[str, ...]) -> str:
    """The paper's table layout plus ratio quantiles and the blind-agent bound."""
    head = (
        f"{'split':<12}{'n':>7}  {'symbols':>12}  {'tree nodes':>13}  {'tree depth':>12}  "
        f"{'DFA states':>12}"
    )
    lines = [head, "-" * len(head)]
    pm = lambda m: f"{m[0]:5.2f} ± {m[1]:4.2f}"
    for s in rows:
        lines.append(
            f"{s.split:<12}{s.n:>7}  {pm(s.propositions):>12}  {pm(s.elements):>13}  "
            f"{pm(s.depth):>12}  {pm(s.dfa_states):>12}"
        )
    lines += [
        "",
        "acceptance ratio (accepted traces / all traces of the horizon):",
        f"{'split':<12}" + "".join(f"{k:>11}" for k in rows[0].ratio_quantiles),
    ]
    for s in rows:
        lines.append(f"{s.split:<12}" + "".join(f"{v:11.3g}" for v in s.ratio_quantiles.values()))
    lines += ["", "best formula-blind agent (largest share of a split solved by one trace):"]
    for s in rows:
        trace = " ".join(_valuation_str(v, domain_props) for v in s.blind_trace)
        lines.append(
            f"{s.split:<12}{s.blind_share:7.3f}  over {s.probes} probe traces;  best: {trace}"
        )
    return "\n".join(lines)


def _valuation_str(v: int, props: tuple[str, ...]) -> str:
    true = [p for i, p in enumerate(props) if (v >> i) & 1]
    return "{" + ",".join(true) + "}"
