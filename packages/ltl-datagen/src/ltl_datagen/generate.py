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
import json
import shutil
import time
import zlib
from collections import Counter, deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from joblib import effective_n_jobs

from .bitparallel import batch_constant_accepted, evaluate, traces_to_masks
from .blind import ProbeCap, make_probes, probe_solved, split_bound, stack_dfas
from .config import GenerationConfig, SplitSpec
from .corpus import FormulaRecord, dfa_from_row, write_corpus
from .domains import Domain, get_domain
from .errors import AutomatonTooLarge, GenerationError, LtlDatagenError, first_line
from .files import atomic_write_text
from .formula import Formula
from .hardness import (
    OVER_CAP,
    HardnessConfig,
    Verdict,
    cached_rejection,
    judge,
    judged_by,
    remember_rejection,
    sampled_too_easy,
)
from .mutation import find_partner
from .shards import ShardStore
from .trees import sample_trees, tree_counts

SOLVABILITY_GROUP = "ltl_datagen.solvability"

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


def solvability_check(domain: str) -> Callable[..., bool] | None:
    """The solvability check registered for ``domain``, loaded (None if no package has one)."""
    spec = find_solvability(domain)
    return _load_callable(spec) if spec else None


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
    exclude: frozenset[str] | SharedSet = frozenset(),
    exclude_skeletons: frozenset[str] | SharedSet = frozenset(),
    banned: np.ndarray | None = None,
    known: SharedRejections | None = None,
    report: bool = False,
) -> dict:
    """Generate one task's accepted formulas (pairs for train). Pure function of its inputs.

    ``exclude``/``exclude_skeletons`` (training formulas and their skeletons, for the test
    splits) are skipped before any automaton is built; the coordinator enforces them again.
    ``banned`` are indices of blind probe traces (:func:`.blind.make_probes`) already full under
    the split's cap: a formula that accepts one would be refused by the coordinator whatever
    else happens, so it is dropped here, before Spot (bit-parallel, exact) or, for a mutant,
    before it is kept as a partner.

    ``known``: raw trees that the workers of a local pool rejected in earlier splits
    (:class:`SharedRejections`), remembered before the task starts; with ``report`` the task
    returns the raw trees it rejects itself under ``"rejections"`` (hex key, reason), for the
    coordinator to share. Only speed depends on either.
    """
    domain = get_domain(config.domain)
    hard = config.hardness
    if known is not None:
        _absorb(known.path, known.digest, config.domain, hard)
    learned: list[list[str]] = []
    exclude, exclude_skeletons = _resolve(exclude), _resolve(exclude_skeletons)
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
    probes = make_probes(domain, hard.horizon)
    banned = np.zeros(0, dtype=np.int64) if banned is None else np.asarray(banned, np.int64)
    if banned.size and survive.any():
        idx = np.flatnonzero(survive)
        hit = _accepts_any(batch.take(idx), probes.traces(banned), domain, hard.horizon)
        survive[idx[hit]] = False
        stats["rejected: accepts a full blind probe"] += int(hit.sum())
    timing["constant_filter_s"] += time.perf_counter() - t2

    def blocked(v: Verdict) -> bool:
        """A mutant accepts a probe that is full under the cap (counted)."""
        if not banned.size:
            return False
        st = stack_dfas([(v.dfa.propositions, v.dfa.table, v.dfa.accepting)], domain)
        if not probe_solved(st, probes)[0, banned].any():
            return False
        stats["rejected: mutant accepts a full blind probe"] += 1
        return True

    def unsolvable(f: Formula) -> bool:
        """The Craft check (if any) rejects ``f``; counted and timed in the task's stats."""
        if solvable is None:
            return False
        start = time.perf_counter()
        try:
            ok = solvable(
                f,
                horizon=hard.horizon,
                n_maps=config.craft_maps,
                seed=stable_seed(config.seed, str(f)),
            )
        except AutomatonTooLarge:
            timing["solvability_s"] += time.perf_counter() - start
            stats[f"rejected: {OVER_CAP}"] += 1
            return True
        timing["solvability_s"] += time.perf_counter() - start
        if not ok:
            stats["rejected: unsolvable on sampled maps"] += 1
        return not ok

    lo, hi = split.size_range
    seen: set[str] = set()
    items: list[dict] = []
    candidates = np.flatnonzero(survive)
    tk = time.perf_counter()
    raw_keys = batch.pattern_keys(candidates, domain.k)
    timing["spot_and_count_s"] += time.perf_counter() - tk
    tk = time.perf_counter()
    known = [cached_rejection(domain, k, hard) for k in raw_keys]
    timing["spot_and_count_s"] += time.perf_counter() - tk
    tk = time.perf_counter()
    # Sampled only where no cached verdict answers first (most candidates are cached renamings).
    fresh = np.array([r is None for r in known], dtype=bool)
    easy = np.zeros(len(candidates), dtype=bool)
    if fresh.any():
        easy[fresh] = sampled_too_easy(batch.take(candidates[fresh]), domain, hard)
    timing["sampled_ratio_s"] += time.perf_counter() - tk
    for i, raw_key, reason, too_easy in zip(candidates.tolist(), raw_keys, known, easy.tolist()):
        ts = time.perf_counter()
        if reason is None:  # rejected by an earlier candidate of this task, perhaps
            reason = cached_rejection(domain, raw_key, hard)
        if reason is not None:  # a renaming of this very tree was rejected: same verdict
            stats["cached_rejections"] += 1
            stats[f"rejected: {reason}"] += 1
            timing["spot_and_count_s"] += time.perf_counter() - ts
            continue
        f, canon = batch.to_formula(i, domain).canonical_pair()  # printed canonical tree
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
        verdict = judge(f, domain, hard, constant_checked=hard.reject_constant, text=canon,
                        sampled_easy=too_easy)
        stats[judged_by(verdict)] += 1
        timing["spot_and_count_s"] += time.perf_counter() - ts
        if not verdict.accepted:
            remember_rejection(domain, raw_key, hard, verdict.reason)
            if report and verdict.reason != OVER_CAP:
                learned.append([raw_key.hex(), verdict.reason])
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
        while partner is not None and (blocked(partner) or unsolvable(partner.formula)):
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
    result = {"task": task, "items": items, "stats": dict(stats), "timing": dict(timing)}
    if report:
        result["rejections"] = learned
    return result


#: Probe traces evaluated per bit-parallel pass (bounds the (nodes, trees, traces) array).
_PROBE_BATCH = 512


def _accepts_any(batch, traces: np.ndarray, domain: Domain, horizon: int) -> np.ndarray:
    """Whether each tree accepts at least one of ``traces`` (exact LTLf, no automaton)."""
    out = np.zeros(len(batch), dtype=bool)
    for lo in range(0, len(traces), _PROBE_BATCH):
        masks = traces_to_masks(traces[lo : lo + _PROBE_BATCH], domain.k)
        out |= evaluate(batch, masks, horizon, domain).any(axis=1)
    return out


def stable_seed(seed: int, canonical: str) -> int:
    """The seed of a formula's solvability check (its maps): a function of the run's seed and the
    canonical formula alone, so a formula gets the same maps in every task and every run."""
    return (seed * 1_000_003 + zlib.crc32(canonical.encode())) % 2**32


def _row(v: Verdict) -> dict[str, Any]:
    rec = FormulaRecord(
        id=-1, split="", formula=v.formula, dfa=v.dfa, accepted_count=v.count, accept_ratio=v.ratio
    )
    row = rec.to_row()
    del row["id"], row["split"], row["pair_id"], row["mutant"], row["source_id"]
    return row


# ----------------------------------------------------------------------------- driver
@dataclass
class SplitResult:
    rows: list[dict]
    stats: Counter
    timing: Counter
    tasks: int
    wall_s: float


class _Done:
    """A finished result with a future's interface (shards read back, work run inline)."""

    def __init__(self, value: dict) -> None:
        self.value = value

    def result(self) -> dict:
        return self.value

    def cancel(self) -> bool:
        return False


@dataclass(frozen=True)
class SharedSet:
    """A set of strings a local process pool's workers read from a file once, instead of
    unpickling it with every task: a test split's tasks each took the whole training split
    (10,000 formulas and their skeletons, 0.3 MB pickled, about 3 ms of CPU per task to send and
    rebuild) for tasks of about 37 ms."""

    path: str
    digest: str


def share_file(folder: Path, values: frozenset[str]) -> SharedSet:
    """Write ``values`` (sorted, JSON) under ``folder`` once; the handle workers resolve."""
    return SharedSet(*_write_shared(folder, "shared", sorted(values)))


def _write_shared(folder: Path, kind: str, payload: list) -> tuple[str, str]:
    """``payload`` as JSON in a file of ``folder`` named by its digest, written once (atomically);
    ``(path, digest)``, which :func:`_read_checked` verifies when a worker reads it."""
    text = json.dumps(payload)
    digest = hashlib.sha256(text.encode()).hexdigest()
    path = folder / f"{kind}.{digest[:32]}.json"
    if not path.exists():
        atomic_write_text(path, text)
    return str(path), digest


def _resolve(values: frozenset[str] | SharedSet) -> frozenset[str]:
    return _read_shared(values.path, values.digest) if isinstance(values, SharedSet) else values


@lru_cache(maxsize=4)
def _read_shared(path: str, digest: str) -> frozenset[str]:
    return frozenset(json.loads(_read_checked(path, digest)))


def _read_checked(path: str, digest: str) -> str:
    text = Path(path).read_text(encoding="utf-8")
    if hashlib.sha256(text.encode()).hexdigest() != digest:
        raise LtlDatagenError(f"{path} changed while the run was using it; rerun with --resume")
    return text


@dataclass(frozen=True)
class SharedRejections:
    """Raw sampled trees (:meth:`.trees.TreeBatch.pattern_keys`) that the workers of a local pool
    rejected in earlier splits, with the reasons, in a file of the run's shard folder.

    Why: each worker remembers its own rejections (:func:`.hardness.remember_rejection`), so a
    worker judged again, with Spot, what the other had rejected. Test-1-10 draws from train's
    sizes: a worker that starts it knowing both workers' training rejections makes 16% fewer
    Spot calls (measured: 300 test-1-10 tasks after 400 against 800 training tasks). Verdicts are
    pure functions of the tree, so this changes only speed.
    """

    path: str
    digest: str


def share_rejections(folder: Path, rejections: dict[str, str]) -> SharedRejections:
    """Write ``rejections`` (raw key in hex -> reason) under ``folder`` once; the handle."""
    return SharedRejections(*_write_shared(folder, "rejections", sorted(rejections.items())))


@lru_cache(maxsize=4)
def _absorb(path: str, digest: str, domain_name: str, hard: HardnessConfig) -> None:
    """Remember every rejection of a :class:`SharedRejections` file (once per worker)."""
    domain = get_domain(domain_name)
    for key, reason in json.loads(_read_checked(path, digest)):
        remember_rejection(domain, bytes.fromhex(key), hard, reason)


#: Tasks in flight per worker. Results are consumed in task order, so a worker that has finished
#: the tasks behind a slow one idles once the window is full: with joblib's 2 per worker, the
#: test-1-10 split of the default Symbol corpus (5,396 tasks of about 37 ms) kept its 2 workers
#: busy 82% of its wall time. (The cap lag bounds it as well: at most ``cap_lag + 1`` in flight.)
WINDOW_PER_WORKER = 8


class TaskPool:
    """Where tasks run: inline (one worker), a loky process pool, or a dask cluster.

    Only :meth:`submit` and :attr:`window` (how many tasks to keep in flight:
    :data:`WINDOW_PER_WORKER` per worker) differ; results are always taken back in task order by
    :func:`_task_stream`, so the corpus does not depend on which pool ran them.
    """

    def __init__(self, backend: str, jobs: int, client=None) -> None:
        self.client = client
        self.executor = None
        self.window = 1
        if client is not None:
            self.window = WINDOW_PER_WORKER * max(1, sum(client.nthreads().values()))
        elif backend == "loky" and effective_n_jobs(jobs) > 1:
            from joblib.externals.loky import get_reusable_executor

            self.executor = get_reusable_executor(max_workers=effective_n_jobs(jobs))
            self.window = WINDOW_PER_WORKER * effective_n_jobs(jobs)
        #: Raw-tree rejections the tasks reported (hex key -> reason), for later splits' tasks
        #: (:class:`SharedRejections`). None where nothing needs sharing (inline: one process
        #: remembers all) or cannot be (dask workers may not see this machine's files).
        self.rejections: dict[str, str] | None = {} if self.executor is not None else None

    def known_rejections(
        self, store: ShardStore, size_range: tuple[int, int]
    ) -> SharedRejections | None:
        """The reported rejections a split's tasks can meet, as a file (None if there are none).

        A raw key has one byte per column of its task's batch, and a batch is as wide as its
        largest tree, so only keys as long as the split's sizes can ever match."""
        lo, hi = size_range
        chosen = {k: r for k, r in (self.rejections or {}).items() if lo <= len(k) // 2 <= hi}
        return share_rejections(store.root, chosen) if chosen else None

    def share(self, store: ShardStore, values: frozenset[str]) -> frozenset[str] | SharedSet:
        """``values`` as tasks should receive them: through a file in the run's shard folder for
        a local process pool (read once per worker), as they are inline or on dask (whose
        workers may not share this machine's files)."""
        if self.executor is None or not values:
            return values
        return share_file(store.root, values)

    def submit(self, fn: Callable[..., dict], *args: Any):
        if self.client is not None:
            return self.client.submit(fn, *args, pure=False)
        if self.executor is not None:
            return self.executor.submit(fn, *args)
        return _Done(fn(*args))


def _task_stream(
    pool: TaskPool,
    config: GenerationConfig,
    spec: SplitSpec,
    index: int,
    store: ShardStore,
    exclude: frozenset[str] | SharedSet,
    exclude_skeletons: frozenset[str] | SharedSet,
    banned: Callable[[], np.ndarray],
    known: SharedRejections | None = None,
) -> Iterator[tuple[dict, bool]]:
    """Task results in task order, ``(result, read_from_a_shard)``.

    Task ``t`` is given ``banned()`` as it stood once exactly ``max(0, t - cap_lag)`` tasks had
    been consumed: the probes the blind cap had filled by then. That is a function of the seed and
    options alone, so workers may skip what the cap would refuse anyway without the corpus
    depending on how many workers there are. It is why task ``t`` waits for ``t - cap_lag``
    results before it is dispatched (at most ``cap_lag + 1`` tasks in flight).
    """
    lag = config.cap_lag
    pending: deque[tuple[Any, bool]] = deque()
    snapshots = {0: banned()}  # consumed count -> banned probes at that point
    next_task = consumed = 0
    try:
        while True:
            while len(pending) < pool.window and next_task - lag <= consumed:
                hit = store.load(spec.name, next_task)
                if hit is not None:
                    pending.append((_Done(hit), True))
                else:
                    snap = snapshots[max(0, next_task - lag)]
                    pending.append((pool.submit(
                        run_task, config, spec, index, next_task, exclude, exclude_skeletons, snap,
                        known, pool.rejections is not None,
                    ), False))
                next_task += 1
            future, cached = pending.popleft()
            yield future.result(), cached
            consumed += 1
            snapshots[consumed] = banned()
            for c in [c for c in snapshots if c < next_task - lag]:
                del snapshots[c]
    finally:
        # Tasks dispatched past the end of a split are not needed.
        for future, _ in pending:
            future.cancel()


def generate_split(
    pool: TaskPool,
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
        cap = _probe_cap(config, spec.target)
        no_probes = np.zeros(0, dtype=np.int64)
        stream = _task_stream(
            pool, config, spec, index, store, pool.share(store, train),
            pool.share(store, frozenset(excluded_skeletons)),
            (lambda: no_probes) if cap is None else cap.saturated,
            pool.known_rejections(store, spec.size_range),
        )
        per_skeleton = config.train_per_skeleton if spec.name == "train" else 0
        skeletons: Counter = Counter()
        for result, cached in stream:
            tasks += 1
            learned = result.pop("rejections", None)
            if learned and pool.rejections is not None:
                pool.rejections.update(learned)
            if not cached:
                store.save(spec.name, result)
            stats.update(result["stats"])
            timing.update(result["timing"])
            items = result["items"]
            tc = time.perf_counter()
            solved = cap.solved(items) if cap is not None and items else None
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
                if per_skeleton and any(
                    skeletons[k] + c > per_skeleton
                    for k, c in Counter(m["skeleton"] for m in members).items()
                ):
                    stats["dropped: skeleton at its training cap"] += len(members)
                    continue
                if solved is not None and not cap.admit(solved[j : j + len(members)]):
                    stats["dropped: a blind probe trace would exceed the cap"] += len(members)
                    continue
                pair_id = len(rows) // 2 if spec.pairs else -1
                for k, m in enumerate(members):
                    rows.append({**m, "pair_id": pair_id, "mutant": spec.pairs and k == 1})
                    seen.add(m["formula"])
                    skeletons[m["skeleton"]] += 1
                if bar is not None:
                    bar.update(len(members))
                if len(rows) >= spec.target:
                    break
            timing["blind_cap_s"] += time.perf_counter() - tc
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


def _probe_cap(config: GenerationConfig, target: int) -> ProbeCap | None:
    if config.blind_cap is None:
        return None
    return ProbeCap(config.blind_cap, target, get_domain(config.domain), config.hardness.horizon)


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
            results = _generate(config, store, TaskPool(backend, jobs, client), progress)
        except GenerationError:
            shutil.rmtree(store.root, ignore_errors=True)
            raise
        except BaseException:
            store.discard_if_empty()
            raise
    finally:
        if client is not None:
            client.close()
    rows = shuffle_splits(_assemble(config, results), config.seed)
    blind = _blind_bounds(config, rows)
    stats = _stats(config, results, time.perf_counter() - start, jobs, backend)
    stats["blind"] = blind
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
    pool: TaskPool,
    progress: Callable[..., Any] | None,
) -> dict[str, SplitResult]:
    """Every split in order, each from its own ordered task stream."""
    seen: set[str] = set()
    results: dict[str, SplitResult] = {}
    train_skeletons: set[str] = set()
    for index, spec in enumerate(config.splits()):
        results[spec.name] = generate_split(
            pool, config, spec, index, store, seen, train_skeletons, progress
        )
        if spec.name == "train":
            train_skeletons = {r["skeleton"] for r in results["train"].rows}
    return results


def _assemble(config: GenerationConfig, results: dict[str, SplitResult]) -> list[dict]:
    train = results["train"].rows
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(1_000,)))
    n_in = min(config.n_test, len(train))
    cap = _probe_cap(config, n_in)
    if cap is None:
        pick = rng.choice(len(train), size=n_in, replace=False)
    else:
        # A random subset of a capped train split can exceed the cap by chance: draw in a
        # random order and skip rows that would lift a probe above it.
        order = rng.permutation(len(train))
        solved = cap.solved([train[int(j)] for j in order])
        pick = []
        for j, s in zip(order, solved):
            if len(pick) == n_in:
                break
            if cap.admit(s[None]):
                pick.append(int(j))
        pick = np.asarray(pick, dtype=np.int64)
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


def shuffle_splits(rows: list[dict], seed: int) -> list[dict]:
    """Rows of each split in a seeded random order (a diversity pair stays together, A before B);
    ids renumbered in the new order and test-in's ``source_id`` pointed at its train row's new id.

    Generation order is not random: the blind cap admits a probe's formulas until its share is
    used up, so early tasks hold more of them, and the first formulas of a split in generation
    order were a biased sample (of the default corpus's test-in, the trace a trained formula-blind
    agent settled on solved 0.19 of the first 512 formulas and 0.098 of the whole split).
    Shuffled, every prefix of a split is a uniform sample, which is what ``--max-formulas``
    evaluations and ``head()`` readers assume.
    """
    by_split: dict[str, list[dict]] = {}
    for r in rows:
        by_split.setdefault(r["split"], []).append(r)
    out: list[dict] = []
    new_id: dict[tuple[str, int], int] = {}
    for index, (name, members) in enumerate(by_split.items()):
        groups: dict[tuple[int, int], list[dict]] = {}  # a diversity pair moves as one
        for k, r in enumerate(members):
            pair = r.get("pair_id", -1)
            groups.setdefault((0, pair) if pair >= 0 else (1, k), []).append(r)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2_000, index)))
        keys = list(groups)
        for j in rng.permutation(len(keys)):
            for member in groups[keys[int(j)]]:
                row = dict(member)
                new_id[(name, row["id"])] = len(out)
                row["id"] = len(out)
                out.append(row)
    for row in out:
        if row["split"] == "test-in" and row.get("source_id", -1) >= 0:
            row["source_id"] = new_id[("train", row["source_id"])]
    return out


def _blind_bounds(config: GenerationConfig, rows: list[dict]) -> dict[str, Any]:
    """Per split, the best formula-blind trace ``stats`` finds (:func:`.blind.blind_bound`)."""
    domain = get_domain(config.domain)
    by_split: dict[str, list[dict]] = {}
    for r in rows:
        by_split.setdefault(r["split"], []).append(r)
    out: dict[str, Any] = {"cap": config.blind_cap}
    for name, members in by_split.items():
        start = time.perf_counter()
        bound = split_bound([dfa_from_row(r) for r in members], domain, config.hardness.horizon)
        out[name] = {**bound.to_dict(), "search_s": round(time.perf_counter() - start, 3)}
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
        "jobs": effective_n_jobs(jobs) if backend == "loky" else jobs,
        "backend": backend,
        "solvability": config.solvability or "none (no check registered for this domain)",
        "splits": per_split,
    }
