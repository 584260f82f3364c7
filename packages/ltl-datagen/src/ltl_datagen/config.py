"""Every option of a corpus run, checked before any work: what ``generate`` and ``shards`` share.

:class:`GenerationConfig` is the whole input of :func:`~.generate.make_corpus` besides the worker
count: the corpus is a function of it alone, it is written into the corpus metadata, and its
fingerprint keeps a resumed run from mixing in shards made with other options.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import asdict, dataclass, field
from typing import Any

from .domains import Domain, get_domain
from .errors import GenerationError, LtlDatagenError
from .hardness import HardnessConfig
from .mutation import DiversityConfig

#: Largest formula (operators + propositions) a size range may ask for. Why a bound at all: Spot's
#: translation is exponential in the worst case and random formulas start to hit it past about 30
#: elements. Measured on the 2-core development machine, one 8,192-candidate Symbol task takes
#: about 2 s at 26-30 elements, 49 s at 36-40 and over 150 s at 41-50; a 256-candidate task at
#: 81-100 did not finish in 100 s. The paper's largest test formulas have 20 elements.
MAX_ELEMENTS = 30

#: Default ``blind_cap`` per domain: no probe trace may solve more than this share of a split.
#: Why 0.10 for Symbol: DESIGN.md section 3 caps the best blind trace at 15% of a split; the cap
#: is enforced on the two-piece probes, and hill climbing from the best probe finds traces a few
#: points above it (README, "Corpus generation"), so the probes are held lower than the 15% that
#: counts. Craft has none: its valuations come from a robot's moves, not from a free choice, and
#: DESIGN.md measures Craft's blind ceiling with the trained no-language agent.
DEFAULT_BLIND_CAP: dict[str, float | None] = {"symbol": 0.10, "craft": None}


@dataclass(frozen=True)
class SplitSpec:
    """One split to generate: its name, size range and how many formulas it holds."""

    name: str
    size_range: tuple[int, int]
    target: int
    pairs: bool = False


@dataclass(frozen=True)
class GenerationConfig:
    """Every knob of ``ltl-datagen make``; all of it goes into the corpus metadata."""

    domain: str = "symbol"
    n_train: int = 10_000
    n_test: int = 1_000
    seed: int = 0
    train_sizes: tuple[int, int] = (1, 10)
    test_sizes: tuple[tuple[int, int], ...] = ((1, 10), (11, 15), (16, 20))
    size_prior: str = "uniform"
    hardness: HardnessConfig = field(default_factory=HardnessConfig)
    diversity: DiversityConfig = field(default_factory=DiversityConfig)
    batch_size: int = 8192
    craft_maps: int = 4
    solvability: str | None = None  # "module:function" of the solvability check, if any
    max_tasks_per_split: int = 20_000  # a split that cannot fill stops here (shortfall reported)
    #: Largest share of a split any two-piece probe trace may solve (None: no cap); see
    #: :class:`~.blind.ProbeCap` and :data:`DEFAULT_BLIND_CAP`.
    blind_cap: float | None = None
    #: Task ``t`` learns which probes the cap has filled from the first ``t - cap_lag`` tasks
    #: (:func:`~.generate._task_stream`); also the most tasks in flight at once. Part of the
    #: options because the corpus depends on it; workers beyond ``cap_lag + 1`` would idle.
    cap_lag: int = 16
    #: At most this many training formulas per skeleton (the formula with its propositions
    #: blanked); 0: no limit. Why: the out-of-domain splits are new skeletons, and what training
    #: lacks for them is skeleton diversity (README: 10,000 default training formulas hold 2,925
    #: skeletons).
    train_per_skeleton: int = 0

    def __post_init__(self) -> None:
        if self.size_prior not in ("uniform", "trees"):
            raise LtlDatagenError(
                f"size prior must be 'uniform' or 'trees', not {self.size_prior!r}"
            )
        for lo, hi in (self.train_sizes, *self.test_sizes):
            if not 1 <= lo <= hi:
                raise LtlDatagenError(f"size range {lo}-{hi} is empty or starts below 1")
            if hi > MAX_ELEMENTS:
                raise LtlDatagenError(
                    f"size range {lo}-{hi} goes above {MAX_ELEMENTS} elements, the largest this "
                    "generator supports (Spot's translation time explodes on larger formulas)"
                )
        _check_disjoint(self.test_sizes)
        if self.n_train < 0 or self.n_test < 0:
            raise LtlDatagenError("set sizes must be non-negative")
        if self.batch_size < 1:
            raise LtlDatagenError("batch size must be positive")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise LtlDatagenError(f"seed must be a non-negative integer, not {self.seed!r}")
        _check_feasible(self.hardness, get_domain(self.domain))
        if not isinstance(self.cap_lag, int) or self.cap_lag < 0:
            raise LtlDatagenError(f"cap lag must be a non-negative integer, not {self.cap_lag!r}")
        if not isinstance(self.train_per_skeleton, int) or self.train_per_skeleton < 0:
            raise LtlDatagenError(
                "train per skeleton must be a non-negative integer, not "
                f"{self.train_per_skeleton!r}"
            )
        if self.blind_cap is not None and not 0 < self.blind_cap <= 1:  # also refuses nan
            raise LtlDatagenError(f"blind cap must be in (0, 1], not {self.blind_cap}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if not d["train_per_skeleton"]:  # added later: absent at its default, so that the
            del d["train_per_skeleton"]  # fingerprints of earlier runs stay valid for --resume
        d["train_sizes"] = list(self.train_sizes)
        d["test_sizes"] = [list(r) for r in self.test_sizes]
        return d

    def fingerprint(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]

    def splits(self) -> list[SplitSpec]:
        specs = [SplitSpec("train", self.train_sizes, self.n_train, pairs=True)]
        specs += [SplitSpec(f"test-{lo}-{hi}", (lo, hi), self.n_test) for lo, hi in self.test_sizes]
        return specs


def _check_disjoint(ranges: tuple[tuple[int, int], ...]) -> None:
    """Out-of-domain test ranges must not repeat or overlap.

    A repeated range would give two splits one name and one set of shard files (the second
    silently replacing the first); overlapping ones would measure the same sizes twice.
    """
    ordered = sorted(ranges)
    for (lo1, hi1), (lo2, hi2) in itertools.pairwise(ordered):
        if (lo1, hi1) == (lo2, hi2):
            raise LtlDatagenError(f"test size range {lo1}-{hi1} is given twice")
        if lo2 <= hi1:
            raise LtlDatagenError(
                f"test size ranges {lo1}-{hi1} and {lo2}-{hi2} overlap; each out-of-domain "
                "split needs sizes of its own"
            )


def _check_feasible(hard: HardnessConfig, domain: Domain) -> None:
    """Refuse hardness settings that no formula can pass, before any work is done."""
    if not 1 <= hard.horizon <= 31:
        raise LtlDatagenError(f"horizon must be in 1..31, not {hard.horizon}")
    if not 0 <= hard.max_accept_ratio <= 1:  # also refuses nan
        raise LtlDatagenError(
            f"max accept ratio must be in [0, 1], not {hard.max_accept_ratio}"
        )
    bits = domain.k * hard.horizon
    if hard.max_accept_ratio < 2.0**-bits:
        # An accepted formula accepts at least one of the 2**bits traces.
        raise GenerationError(
            f"--max-accept-ratio {hard.max_accept_ratio:g} is below the smallest non-zero "
            f"acceptance ratio at horizon {hard.horizon} over {domain.k} propositions "
            f"(1/2^{bits} = {2.0**-bits:.3g}): no formula can pass"
        )
    if hard.reject_constant and hard.horizon == 1:
        raise GenerationError(
            "with --horizon 1 every trace is a constant sequence, so the constant-sequence "
            "filter rejects every formula: raise --horizon or pass --allow-constant"
        )
    if hard.reject_two_piece and hard.horizon <= 2:
        raise GenerationError(
            f"with --horizon {hard.horizon} every trace is a two-piece sequence, so "
            "--reject-two-piece rejects every formula: raise --horizon or pass --allow-two-piece"
        )


