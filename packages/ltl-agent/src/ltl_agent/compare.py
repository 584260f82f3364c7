"""A screen against reference runs at equal env steps (``ltl-agent compare``).

Every change in the tried tables is judged the same way: its run's periodic evaluations
(``eval.csv``) beside those of reference runs (the recipe's training seeds) at the same env
steps, and how often it is above all of them or below all of them. Runs that train with the same
``num_envs`` and ``eval_interval`` evaluate at the same steps; only those steps are compared.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from .errors import MetricsError
from .metrics import periodic_success


@dataclass
class Comparison:
    splits: list[str]
    steps: list[int]
    """Env steps at which the screen and every reference evaluated."""
    screen: dict[tuple[int, str], float]
    references: dict[tuple[int, str], list[float]]
    """(steps, split) -> the references' successes (one per reference run)."""

    def tally(self, split: str) -> tuple[int, int]:
        """(evaluations above every reference, evaluations below every reference)."""
        above = sum(self.screen[s, split] > max(self.references[s, split]) for s in self.steps)
        below = sum(self.screen[s, split] < min(self.references[s, split]) for s in self.steps)
        return above, below


def periodic(run: Path) -> dict[tuple[int, str], float]:
    """(env steps, split) -> success of ``run``'s periodic evaluations, averaged over the
    evaluation seeds of that step if there are several."""
    acc: dict[tuple[int, str], list[float]] = defaultdict(list)
    for split, steps, success in periodic_success(run):
        acc[steps, split].append(success)
    return {k: sum(v) / len(v) for k, v in acc.items()}


def compare(screen: Path, references: list[Path], splits: list[str] | None = None,
            max_steps: int | None = None) -> Comparison:
    """The screen's periodic evaluations and the references' at the env steps all of them share
    (up to ``max_steps``), on ``splits`` (default: every split the screen evaluates)."""
    if not references:
        raise MetricsError("compare needs at least one reference run (--against)")
    mine = periodic(screen)
    theirs = [periodic(r) for r in references]
    names = splits or list(dict.fromkeys(split for _, split in mine))  # the file's order
    steps = sorted({s for s, _ in mine})
    steps = [s for s in steps if max_steps is None or s <= max_steps]
    common = [s for s in steps
              if all((s, k) in mine and all((s, k) in t for t in theirs) for k in names)]
    if not common:
        raise MetricsError(
            f"{screen} and the reference runs share no evaluation at equal env steps on "
            f"{', '.join(names)} (a run evaluates every eval_interval updates: compare runs "
            "trained with the same num_envs and eval_interval)")
    return Comparison(
        splits=names, steps=common, screen={(s, k): mine[s, k] for s in common for k in names},
        references={(s, k): [t[s, k] for t in theirs] for s in common for k in names},
    )


def markdown(c: Comparison) -> str:
    """One row per shared evaluation: the screen's success, then the references' range; a last
    row counts the evaluations above / below every reference."""
    head = "| env steps | " + " | ".join(c.splits) + " |\n"
    head += "|---" * (len(c.splits) + 1) + "|\n"
    rows = []
    for s in c.steps:
        cells = [f"{c.screen[s, k]:.3f} ({min(c.references[s, k]):.3f}-"
                 f"{max(c.references[s, k]):.3f})" for k in c.splits]
        rows.append(f"| {s / 1e6:.1f}M | " + " | ".join(cells) + " |\n")
    tallies = [c.tally(k) for k in c.splits]
    n = len(c.steps)
    rows.append("| above / below all | "
                + " | ".join(f"{a} / {b} of {n}" for a, b in tallies) + " |\n")
    note = ("\nThe screen's success at each periodic evaluation (in brackets: min-max over the "
            "reference runs at the same env steps).\n")
    return head + "".join(rows) + note
