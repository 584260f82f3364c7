"""A curriculum that really orders formulas from short to long (paper section III).

The authors sorted their formula list and then sampled from it uniformly, so no curriculum was in
effect (original-code.md section 2.6). Here the train env draws only formulas with at most
``limit`` elements (``set_max_elements``). The rule, checked after every update:

* raise ``limit`` by ``step`` (to the next formula size present in the split, so no update is spent
  on a level that adds no formulas) once at least ``window`` updates were spent at the current
  limit and
  the train success rate over the last ``window`` updates is at least ``threshold``;
* or once ``patience`` updates were spent at the current limit, whatever the success (so a hard
  level cannot stall training);
* when ``limit`` reaches the longest train formula, the curriculum is finished (all formulas).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class Curriculum:
    limit: int
    maximum: int
    step: int = 1
    threshold: float = 0.6
    window: int = 20
    patience: int = 200
    enabled: bool = True
    since: int = 0
    history: list[tuple[int, int]] = field(default_factory=list)
    """(successes, episodes) of the recent updates at the current limit."""
    sizes: list[int] = field(default_factory=list)
    """Formula sizes present in the train split (empty: every integer is a level)."""

    @property
    def max_elements(self) -> int | None:
        """What to pass to ``env.set_max_elements`` (None = every formula)."""
        return None if not self.enabled or self.limit >= self.maximum else self.limit

    def record(self, successes: int, episodes: int) -> bool:
        """Account one update; returns True if the limit was raised."""
        if self.max_elements is None:
            return False
        self.since += 1
        self.history = [*self.history, (int(successes), int(episodes))][-self.window :]
        s = sum(h[0] for h in self.history)
        e = sum(h[1] for h in self.history)
        ready = self.since >= self.window and e > 0 and s / e >= self.threshold
        if ready or self.since >= self.patience:
            target = self.limit + self.step
            bigger = [s for s in self.sizes if s >= target]
            self.limit = min(self.maximum, bigger[0] if bigger else target)
            self.since = 0
            self.history = []
            return True
        return False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Curriculum:
        d = dict(d)
        d["history"] = [tuple(h) for h in d.get("history", [])]
        return cls(**d)
