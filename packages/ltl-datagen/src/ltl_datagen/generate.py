"""The corpus pipeline: tasks of random candidates, filtered in parallel, merged in order.

Determinism whatever the number of workers: work is cut into *tasks*, each a fixed batch of
candidates drawn from its own seed (``SeedSequence(seed, spawn_key=(split, task))``). A task's
output depends on nothing else. The coordinator consumes task results strictly in task order,
deduplicates and applies the split exclusions in that order, and stops once the split is full, so
the corpus is a function of the seed and the options alone. Workers only change how many tasks
run at once (extra tasks computed past the end are discarded).

Resumability: every finished task is written as a JSON shard under ``<output>.parts/``
(:mod:`shards`); a rerun with ``resume=True`` reads those instead of recomputing, and yields the
same corpus.

Per candidate, the cost that matters (about 1 in 1,500 passes): trees are sampled and checked on
all constant sequences in batched numpy (:mod:`bitparallel`, exact LTLf), and only survivors
(about 2%) reach Spot.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import itertools
import json
import shutil
import time
import warnings
import zlib
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bitparallel import batch_constant_accepted
from .corpus import FormulaRecord, write_corpus
from .domains import Domain, get_domain
from .errors import GenerationError, LtlDatagenError, first_line
from .formula import Formula
from .hardness import HardnessConfig, Verdict, judge
from .mutation import DiversityConfig, find_partner
from .shards import ShardStore
from .trees import sample_trees, tree_counts

SOLVABILITY_GROUP = "ltl_datagen.solvability"

#: Largest formula (operators + propositions) a size range may ask for. Why a bound at all: Spot's
#: translation is exponential in the worst case and random formulas start to hit it past about 30
#: elements. Measured on the 2-core development machine, one 8,192-candidate Symbol task takes
#: about 2 s at 26-30 elements, 49 s at 36-40 and over 150 s at 41-50; a 256-candidate task at
#: 81-100 did not finish in 100 s. The paper's largest test formulas have 20 elements.
MAX_ELEMENTS = 30

#: A split that has not accepted a single formula after this many candidates gives up with a
#: :class:`GenerationError`. Why this number: candidates per formula, measured on test-1-10 (the
#: hardest split): about 2,700 with the defaults (README), 26,000 with the paper's 1e-6 ratio,
#: 100,000 at --horizon 5 and 407,000 at --horizon 4; at --horizon 3 none came in 2,000,000.
#: 10,000,000 is 25 times the slowest working setting measured (a false stop has probability
#: about e^-25), while a hopeless one (``--train-sizes 1-1``, a size range no formula of which
#: passes the filter) stops after 1,221 tasks of 8,192 candidates, seconds to a few minutes,
#: instead of running through ``max_tasks_per_split`` tasks (about 45 minutes) to an empty corpus.
MAX_CANDIDATES_WITHOUT_FORMULA = 10_000_000

#: Counters of a task that are not reasons for rejecting a candidate (see :func:`_top_rejections`).
_NOT_REJECTIONS = frozenset(
    {"candidates", "spot_calls", "cached_rejections", "hard", "mutants", "not_diverse"}
)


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

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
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


def _top_rejections(stats: Counter, n: int = 3) -> str:
    reasons = Counter({k: v for k, v in stats.items() if k not in _NOT_REJECTIONS and v})
    reasons["rejected: constant sequence accepted"] += reasons.pop("constant_rejected", 0)
    return ", ".join(f"{k.removeprefix('rejected: ')} {v:,}" for k, v in reasons.most_common(n))


def _hopeless(spec: SplitSpec, stats: Counter, tasks: int) -> GenerationError:
    lo, hi = spec.size_range
    return GenerationError(
        f"split {spec.name} ({lo}-{hi} elements): no formula passed the filters in "
        f"{stats['candidates']:,} candidates ({tasks:,} tasks; {_top_rejections(stats)}); "
        "these options are unlikely ever to fill it: widen the size range or relax the filter "
        "(--max-accept-ratio, --allow-constant, a longer --horizon)"
    )


def find_solvability(domain: str) -> str | None:
    """The entry point (``module:attr``) another package registered for ``domain``, if any."""
    for ep in importlib.metadata.entry_points(group=SOLVABILITY_GROUP):
        if ep.name == domain:
            return ep.value
    return None


def _load_callable(spec: str) -> Callable[..., bool]:
    module, _, attr = spec.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _size_sampler(config: GenerationConfig, domain: Domain, size_range: tuple[int, int]):
    lo, hi = size_range
    sizes = np.arange(lo, hi + 1)
    if config.size_prior == "uniform":
        p = np.full(len(sizes), 1.0 / len(sizes))
    else:  # proportional to the number of trees: uniform over all trees in the range
        c = tree_counts(hi, domain.k, len(domain.unary_ops), len(domain.binary_ops))
        w = np.array([float(c[s]) for s in sizes])
        p = w / w.sum()
    return lambda rng, n: rng.choice(sizes, size=n, p=p)


def run_task(
    config: GenerationConfig,
    split: SplitSpec,
    split_index: int,
    task: int,
    exclude: frozenset[str] = frozenset(),
    exclude_skeletons: frozenset[str] = frozenset(),
) -> dict:
    """Generate one task's accepted formulas (pairs for train). Pure function of its inputs.

    ``exclude``/``exclude_skeletons`` (training formulas and their skeletons, for the test
    splits) are skipped before any automaton is built; the coordinator enforces them again.
    """
    domain = get_domain(config.domain)
    hard = config.hardness
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(split_index, task)))
    solvable = _load_callable(config.solvability) if config.solvability else None
    stats: Counter[str] = Counter()
    timing: Counter[str] = Counter()
    t0 = time.perf_counter()
    sizes = _size_sampler(config, domain, split.size_range)(rng, config.batch_size)
    batch = sample_trees(sizes, domain, rng)
    t1 = time.perf_counter()
    if hard.reject_constant:
        survive = ~batch_constant_accepted(batch, domain, hard.horizon)
    else:
        survive = np.ones(len(batch), dtype=bool)
    t2 = time.perf_counter()
    timing["sample_s"] += t1 - t0
    timing["constant_filter_s"] += t2 - t1
    stats["candidates"] = len(batch)
    stats["constant_rejected"] = int((~survive).sum())

    def unsolvable(f: Formula) -> bool:
        """The Craft check (if any) rejects ``f``; counted and timed in the task's stats."""
        if solvable is None:
            return False
        start = time.perf_counter()
        ok = solvable(
            f,
            horizon=hard.horizon,
            n_maps=config.craft_maps,
            seed=_stable_seed(config.seed, str(f)),
        )
        timing["solvability_s"] += time.perf_counter() - start
        if not ok:
            stats["rejected: unsolvable on sampled maps"] += 1
        return not ok

    lo, hi = split.size_range
    seen: set[str] = set()
    items: list[dict] = []
    for i in np.flatnonzero(survive):
        ts = time.perf_counter()
        f = batch.to_formula(int(i), domain).canonicalize()
        canon = str(f)  # the printed canonical tree is the canonical string
        if not lo <= f.size <= hi:
            stats["size_changed_by_canonical_form"] += 1
            continue
        if canon in seen:
            stats["duplicate"] += 1
            continue
        seen.add(canon)
        if canon in exclude or (exclude_skeletons and f.skeleton() in exclude_skeletons):
            stats["excluded: formula or skeleton in train"] += 1
            continue
        verdict = judge(f, domain, hard)
        stats["cached_rejections" if verdict.cached else "spot_calls"] += 1
        timing["spot_and_count_s"] += time.perf_counter() - ts
        if not verdict.accepted:
            stats[f"rejected: {verdict.reason}"] += 1
            continue
        if unsolvable(f):
            continue
        stats["hard"] += 1
        if not split.pairs:
            items.append(_row(verdict))
            continue
        tm = time.perf_counter()
        sub: dict[str, int] = {}
        partner = find_partner(
            verdict, split.size_range, domain, hard, config.diversity, rng, seen, sub
        )
        while partner is not None and unsolvable(partner.formula):
            seen.add(str(partner.formula))
            partner = find_partner(
                verdict, split.size_range, domain, hard, config.diversity, rng, seen, sub
            )
        timing["mutation_s"] += time.perf_counter() - tm
        stats.update(sub)
        if partner is None:
            stats["no diverse partner"] += 1
            continue
        seen.add(str(partner.formula))
        items.append(_row(verdict))
        items.append(_row(partner))
    timing["total_s"] += time.perf_counter() - t0
    return {"task": task, "items": items, "stats": dict(stats), "timing": dict(timing)}


def _stable_seed(seed: int, canonical: str) -> int:
    return (seed * 1_000_003 + zlib.crc32(canonical.encode())) % 2**32


def _row(v: Verdict) -> dict[str, Any]:
    rec = FormulaRecord(
        id=-1, split="", formula=v.formula, dfa=v.dfa, accepted_count=v.count, accept_ratio=v.ratio
    )
    row = rec.to_row()
    del row["id"], row["split"], row["pair_id"], row["mutant"], row["source_id"]
    return row


def _return_shard(result: dict) -> dict:
    return result


# ----------------------------------------------------------------------------- driver
@dataclass
class SplitResult:
    rows: list[dict]
    stats: Counter
    timing: Counter
    tasks: int
    wall_s: float


def _task_stream(
    parallel,
    config: GenerationConfig,
    spec: SplitSpec,
    index: int,
    store: ShardStore,
    exclude: frozenset[str],
    exclude_skeletons: frozenset[str],
) -> Iterator[tuple[dict, bool]]:
    from joblib import delayed

    cached: list[bool] = []

    def jobs():
        for task in itertools.count():
            hit = store.load(spec.name, task)
            cached.append(hit is not None)
            yield (
                delayed(_return_shard)(hit)
                if hit is not None
                else delayed(run_task)(config, spec, index, task, exclude, exclude_skeletons)
            )

    results = parallel(jobs())
    try:
        for task, result in enumerate(results):
            yield result, cached[task]
    finally:
        with warnings.catch_warnings():
            # Tasks dispatched past the end of a split are cancelled on purpose.
            warnings.filterwarnings(
                "ignore", message=".*(cancelled|not used)", category=UserWarning
            )
            results.close()


def generate_split(
    parallel,
    config: GenerationConfig,
    spec: SplitSpec,
    index: int,
    store: ShardStore,
    seen: set[str],
    excluded_skeletons: set[str],
    progress: Callable[..., Any] | None = None,
) -> SplitResult:
    """Fill one split from the ordered task stream; ``seen`` is updated with its formulas."""
    rows: list[dict] = []
    stats: Counter = Counter()
    timing: Counter = Counter()
    tasks = 0
    start = time.perf_counter()
    bar = progress(total=spec.target, desc=spec.name) if progress and spec.target else None
    try:
        if spec.target == 0:
            return SplitResult(rows, stats, timing, 0, 0.0)
        train = frozenset(seen) if spec.name != "train" else frozenset()
        stream = _task_stream(
            parallel, config, spec, index, store, train, frozenset(excluded_skeletons)
        )
        for result, cached in stream:
            tasks += 1
            if not cached:
                store.save(spec.name, result)
            stats.update(result["stats"])
            timing.update(result["timing"])
            items = result["items"]
            group = 2 if spec.pairs else 1
            for j in range(0, len(items), group):
                members = items[j : j + group]
                canon = [m["formula"] for m in members]
                if any(c in seen for c in canon) or len(set(canon)) < len(canon):
                    stats["dropped: duplicate across tasks or splits"] += len(members)
                    continue
                if any(m["skeleton"] in excluded_skeletons for m in members):
                    stats["dropped: skeleton seen in train"] += len(members)
                    continue
                room = spec.target - len(rows)
                members = members[:room]
                pair_id = len(rows) // 2 if spec.pairs else -1
                for k, m in enumerate(members):
                    rows.append({**m, "pair_id": pair_id, "mutant": spec.pairs and k == 1})
                    seen.add(m["formula"])
                if bar is not None:
                    bar.update(len(members))
                if len(rows) >= spec.target:
                    break
            if bar is not None:
                bar.set_postfix(
                    tried=_si(stats["candidates"]), spot=_si(stats["spot_calls"]), refresh=False
                )
            if len(rows) >= spec.target or tasks >= config.max_tasks_per_split:
                stream.close()
                break
            if not rows and stats["candidates"] >= MAX_CANDIDATES_WITHOUT_FORMULA:
                stream.close()
                raise _hopeless(spec, stats, tasks)
    finally:
        if bar is not None:
            bar.close()
    if not rows:  # a split asked for stopped at max_tasks_per_split with nothing (tiny batches)
        raise _hopeless(spec, stats, tasks)
    return SplitResult(rows, stats, timing, tasks, time.perf_counter() - start)


def _si(x: float) -> str:
    for unit, div in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if x >= div:
            return f"{x / div:.1f}{unit}"
    return str(int(x))


def parts_folder(output: Path) -> Path:
    """Where a run writing ``output`` keeps its finished tasks: ``<output>.parts``."""
    return output.with_name(output.name + ".parts")


def make_corpus(
    config: GenerationConfig,
    output: Path,
    *,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[..., Any] | None = None,
    work_dir: Path | None = None,
) -> dict[str, Any]:
    """Generate every split and write the corpus atomically; returns the statistics written.

    Everything that can fail at the start (options, the dask scheduler, the output folder) is
    checked before the shard folder ``<output>.parts`` is made. If the run then fails, the folder
    is kept for ``--resume`` when it holds finished tasks, and removed when it holds none or when
    the options proved unable to fill a split (a rerun with them would fail the same way).
    """
    if jobs == 0 or jobs < -1:
        raise LtlDatagenError(
            f"jobs must be a number of workers (1, 2, ...) or -1 for all cores, not {jobs}"
        )
    domain = get_domain(config.domain)
    client = _connect(backend, scheduler)
    try:
        store = ShardStore(work_dir or parts_folder(output), config, resume)
        start = time.perf_counter()
        try:
            results = _generate(config, store, jobs, backend, progress)
        except GenerationError:
            shutil.rmtree(store.root, ignore_errors=True)
            raise
        except BaseException:
            store.discard_if_empty()
            raise
    finally:
        if client is not None:
            client.close()
    rows = _assemble(config, results)
    stats = _stats(config, results, time.perf_counter() - start, jobs, backend)
    params = config.to_dict()
    try:
        write_corpus(output, rows, domain, config.hardness.horizon, params=params, stats=stats)
    except OSError as exc:
        raise LtlDatagenError(
            f"cannot write {output}: {exc.strerror or exc}; the finished tasks are kept in "
            f"{store.root}: rerun with --resume"
        ) from None
    shutil.rmtree(store.root, ignore_errors=True)
    return stats


#: Seconds to wait for a dask scheduler before giving up with a clear error.
DASK_CONNECT_TIMEOUT_S = 20


def _connect(backend: str, scheduler: str | None):
    """The dask client for ``backend == "dask"`` (None for loky), or a one-line error."""
    if backend == "loky":
        if scheduler:
            raise LtlDatagenError("--scheduler applies to --backend dask only")
        return None
    if backend != "dask":
        raise LtlDatagenError(f"unknown backend {backend!r}; choose 'loky' or 'dask'")
    if not scheduler:
        raise LtlDatagenError("--backend dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    try:
        from distributed import Client
    except ImportError:
        raise LtlDatagenError(
            "the dask backend needs dask.distributed: pip install 'ltl-datagen[dask]'"
        ) from None
    try:
        return Client(scheduler, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
    except (OSError, ValueError, TimeoutError) as exc:
        raise LtlDatagenError(
            f"cannot reach dask scheduler {scheduler}: {first_line(exc)}"
        ) from None



def _generate(
    config: GenerationConfig,
    store: ShardStore,
    jobs: int,
    backend: str,
    progress: Callable[..., Any] | None,
) -> dict[str, SplitResult]:
    """Every split in order, each from its own ordered task stream."""
    from joblib import Parallel, parallel_config

    seen: set[str] = set()
    results: dict[str, SplitResult] = {}
    with parallel_config(backend=backend, n_jobs=jobs if backend == "loky" else -1):
        train_skeletons: set[str] = set()
        for index, spec in enumerate(config.splits()):
            # A fresh Parallel per split: a reused one can hand a split results of tasks
            # cancelled at the end of the previous split (seen with joblib 1.6 generators).
            parallel = Parallel(return_as="generator", pre_dispatch="2*n_jobs")
            results[spec.name] = generate_split(
                parallel, config, spec, index, store, seen, train_skeletons, progress
            )
            if spec.name == "train":
                train_skeletons = {r["skeleton"] for r in results["train"].rows}
    return results


def _assemble(config: GenerationConfig, results: dict[str, SplitResult]) -> list[dict]:
    train = results["train"].rows
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(1_000,)))
    pick = rng.choice(len(train), size=min(config.n_test, len(train)), replace=False)
    out: list[dict] = []

    def add(row: dict, split: str, **kw: Any) -> None:
        out.append(
            {
                "pair_id": -1,
                "mutant": False,
                "source_id": -1,
                **row,
                **kw,
                "id": len(out),
                "split": split,
            }
        )

    for row in train:
        add(row, "train")
    for j in np.sort(pick):
        add(train[int(j)], "test-in", source_id=int(j))
    for name in results:
        if name != "train":
            for row in results[name].rows:
                add(row, name)
    return out


def _stats(
    config: GenerationConfig, results: dict[str, SplitResult], wall: float, jobs: int, backend: str
) -> dict[str, Any]:
    per_split = {}
    for name, res in results.items():
        n = len(res.rows)
        cands = res.stats.get("candidates", 0)
        calls = res.stats.get("spot_calls", 0)
        per_split[name] = {
            "formulas": n,
            "tasks": res.tasks,
            "wall_s": round(res.wall_s, 3),
            "counters": dict(sorted(res.stats.items())),
            "cpu_s": {k: round(v, 3) for k, v in sorted(res.timing.items())},
            "candidates_per_formula": round(cands / n, 1) if n else None,
            "spot_calls_per_formula": round(calls / n, 2) if n else None,
        }
        if n < next(s.target for s in config.splits() if s.name == name):
            per_split[name]["shortfall"] = True
    return {
        "wall_s": round(wall, 3),
        "jobs": jobs,
        "backend": backend,
        "solvability": config.solvability or "none (no check registered for this domain)",
        "splits": per_split,
    }
