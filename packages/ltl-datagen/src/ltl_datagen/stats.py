"""Corpus statistics: the paper's formula table, acceptance ratios, and the best blind agent.

"Best formula-blind agent": the largest share of a split's formulas that one single trace
satisfies. A deterministic agent that ignores the formula always emits one trace, so this is what
a "no language" baseline can score at best. The search is :func:`.blind.split_bound`: every
two-piece trace ``u^i v^(T-i)`` (exhaustive for Symbol), accepted traces sampled from the split's
own formulas, then hill climbing. A search, so a lower bound on the true maximum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blind import BlindBound, split_bound
from .corpus import Corpus


@dataclass
class SplitStats:
    split: str
    n: int
    propositions: tuple[float, float]
    elements: tuple[float, float]
    depth: tuple[float, float]
    dfa_states: tuple[float, float]
    ratio_quantiles: dict[str, float]
    blind: BlindBound
    skeletons: int = 0
    """Distinct skeletons (formulas with their propositions blanked) among the split's formulas:
    how many structures training shows, which out-of-domain splits test for new ones of."""


def _mean_sd(x: np.ndarray) -> tuple[float, float]:
    return (float(x.mean()), float(x.std())) if x.size else (float("nan"), float("nan"))


def split_stats(corpus: Corpus, split: str, probe_formulas: int = 500, seed: int = 0) -> SplitStats:
    """Statistics of one split; ``probe_formulas`` formulas each contribute 2 sampled traces."""
    idx = corpus.split_indices(split)
    t = corpus.table.take(idx)
    col = lambda name: np.asarray(t.column(name).to_numpy(zero_copy_only=False), dtype=float)
    ratios = col("accept_ratio")
    records = list(corpus.records(split))
    bound = split_bound(
        [r.dfa for r in records], corpus.domain, corpus.horizon, seed, probe_formulas
    )
    q = [0.0, 0.1, 0.5, 0.9, 1.0]
    return SplitStats(
        split=split,
        n=len(records),
        propositions=_mean_sd(col("propositions")),
        elements=_mean_sd(col("elements")),
        depth=_mean_sd(col("depth")),
        dfa_states=_mean_sd(col("dfa_states")),
        ratio_quantiles={f"q{int(p * 100)}": float(np.quantile(ratios, p)) for p in q},
        blind=bound,
        skeletons=len(set(t.column("skeleton").to_pylist())),
    )


def format_table(rows: list[SplitStats], domain_props: tuple[str, ...]) -> str:
    """The paper's table layout plus ratio quantiles and the blind-agent bound."""
    head = (
        f"{'split':<12}{'n':>7}  {'symbols':>12}  {'tree nodes':>13}  {'tree depth':>12}  "
        f"{'DFA states':>12}  {'skeletons':>9}"
    )
    lines = [head, "-" * len(head)]
    pm = lambda m: f"{m[0]:5.2f} ± {m[1]:4.2f}"
    for s in rows:
        lines.append(
            f"{s.split:<12}{s.n:>7}  {pm(s.propositions):>12}  {pm(s.elements):>13}  "
            f"{pm(s.depth):>12}  {pm(s.dfa_states):>12}  {s.skeletons:>9}"
        )
    lines += [
        "",
        "acceptance ratio (accepted traces / all traces of the horizon):",
        f"{'split':<12}" + "".join(f"{k:>11}" for k in rows[0].ratio_quantiles),
    ]
    for s in rows:
        lines.append(f"{s.split:<12}" + "".join(f"{v:11.3g}" for v in s.ratio_quantiles.values()))
    lines += ["", "best formula-blind agent (largest share of a split solved by one trace; "
              f"searched: {rows[0].blind.method}):"]
    for s in rows:
        trace = " ".join(_valuation_str(v, domain_props) for v in s.blind.trace)
        lines.append(
            f"{s.split:<12}{s.blind.share:7.3f}  (best two-piece probe {s.blind.probe_share:.3f});"
            f"  best: {trace}"
        )
    return "\n".join(lines)


def _valuation_str(v: int, props: tuple[str, ...]) -> str:
    true = [p for i, p in enumerate(props) if (v >> i) & 1]
    return "{" + ",".join(true) + "}"
