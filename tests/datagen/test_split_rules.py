"""The split rules of the corpus pipeline, checked fast and exactly.

:func:`generate.generate_split` (the coordinator) is driven by a scripted task stream, so every
rule is checked on items chosen to hit it: duplicates across tasks and splits, pairs that
lose a member, skeletons of train in a test split, the per-skeleton cap, the exact target, pair
ids and mutant flags, the task budget and the hopeless-split stop. :func:`generate.run_task` is
checked on a real small batch: every candidate is accounted for under exactly one outcome, what
train holds never reaches a test task's output, and its phase timings are sane.
"""

from __future__ import annotations

from collections import Counter

import pytest

from ltl_datagen import generate
from ltl_datagen.config import GenerationConfig, SplitSpec
from ltl_datagen.domains import SYMBOL
from ltl_datagen.errors import GenerationError
from ltl_datagen.formula import parse


class ScriptedPool:
    """Returns task ``t``'s scripted result for ``submit(run_task, config, spec, index, t, ...)``
    and records what each task was given (its exclusions)."""

    window = 1

    def __init__(self, results: list[dict]) -> None:
        self.results = results
        self.calls: list[tuple] = []

    def submit(self, fn, config, spec, index, task, exclude, exclude_skeletons, banned):
        self.calls.append((task, exclude, exclude_skeletons))
        return generate._Done(self.results[task])


class MemoryStore:
    def __init__(self, cached: dict[int, dict] | None = None) -> None:
        self.cached = cached or {}
        self.saved: list[int] = []

    def load(self, split, task):
        return self.cached.get(task)

    def save(self, split, result):
        self.saved.append(result["task"])


def _item(formula: str, skeleton: str | None = None) -> dict:
    return {"formula": formula, "skeleton": skeleton or f"sk({formula})"}


def _task(t: int, items: list[dict], candidates: int = 10, **stats) -> dict:
    return {"task": t, "items": items, "stats": {"candidates": candidates, **stats},
            "timing": {"total_s": 0.5}}


def _run(spec, results, *, seen=(), excluded=(), config=None, store=None):
    pool = ScriptedPool(results)
    seen_set, store = set(seen), store or MemoryStore()
    out = generate.generate_split(pool, config or GenerationConfig(), spec, 1, store, seen_set,
                                  set(excluded))
    return out, pool, seen_set, store


def test_duplicates_across_tasks_and_splits_are_dropped_and_counted():
    spec = SplitSpec("test-1-10", (1, 10), 4)
    results = [
        _task(0, [_item("a"), _item("b"), _item("old")]),
        _task(1, [_item("b"), _item("c")]),
        _task(2, [_item("d"), _item("e")]),
    ]
    out, pool, seen, _ = _run(spec, results, seen={"old"})
    assert [r["formula"] for r in out.rows] == ["a", "b", "c", "d"]
    assert out.stats["dropped: duplicate across tasks or splits"] == 2  # "old", the second "b"
    assert out.tasks == 3 and out.stats["candidates"] == 30 and out.timing["total_s"] == 1.5
    assert seen == {"old", "a", "b", "c", "d"}
    assert all(r["pair_id"] == -1 and r["mutant"] is False for r in out.rows)
    # a test split's tasks are told what train (``seen`` at the start) holds
    assert [c[1] for c in pool.calls] == [frozenset({"old"})] * 3


def test_train_tasks_are_given_no_formula_exclusions():
    spec = SplitSpec("train", (1, 10), 1)
    _, pool, _, _ = _run(spec, [_task(0, [_item("a")])], seen={"x"}, excluded={"sk"})
    assert pool.calls == [(0, frozenset(), frozenset({"sk"}))]


def test_a_pair_is_kept_or_dropped_whole():
    spec = SplitSpec("train", (1, 10), 4, pairs=True)
    results = [_task(0, [
        _item("a"), _item("b"),        # kept: pair 0
        _item("c"), _item("a"),        # partner already in: both dropped
        _item("d"), _item("d"),        # the same formula twice: dropped
        _item("e", "s1"), _item("f", "shared"),  # a skeleton of train: both dropped
        _item("g"), _item("h"),        # kept: pair 1
    ])]
    out, _, seen, _ = _run(spec, results, excluded={"shared"})
    assert [(r["formula"], r["pair_id"], r["mutant"]) for r in out.rows] == [
        ("a", 0, False), ("b", 0, True), ("g", 1, False), ("h", 1, True)]
    assert out.stats["dropped: duplicate across tasks or splits"] == 4
    assert out.stats["dropped: skeleton seen in train"] == 2
    assert "c" not in seen and "e" not in seen


def test_the_split_stops_exactly_at_its_target_and_consumes_no_further_task():
    spec = SplitSpec("test-11-15", (11, 15), 3)
    results = [_task(0, [_item("a"), _item("b")]), _task(1, [_item("c"), _item("d")]),
               _task(2, [_item("e")])]
    out, pool, seen, store = _run(spec, results)
    assert [r["formula"] for r in out.rows] == ["a", "b", "c"]
    assert "d" not in seen and out.tasks == 2 and [c[0] for c in pool.calls] == [0, 1]
    assert store.saved == [0, 1]


def test_an_odd_target_cuts_the_last_pair_to_its_first_member():
    spec = SplitSpec("train", (1, 10), 3, pairs=True)
    out, *_ = _run(spec, [_task(0, [_item("a"), _item("b"), _item("c"), _item("d")])])
    assert [(r["formula"], r["pair_id"], r["mutant"]) for r in out.rows] == [
        ("a", 0, False), ("b", 0, True), ("c", 1, False)]


def test_cached_tasks_are_read_not_recomputed_nor_saved_again():
    spec = SplitSpec("test-1-10", (1, 10), 2)
    store = MemoryStore(cached={0: _task(0, [_item("a")])})
    out, pool, _, store = _run(spec, [None, _task(1, [_item("b")])], store=store)
    assert [r["formula"] for r in out.rows] == ["a", "b"]
    assert [c[0] for c in pool.calls] == [1] and store.saved == [1]


def test_the_per_skeleton_cap_applies_to_train_only_and_counts_members():
    config = GenerationConfig(train_per_skeleton=2)
    items = [_item("a", "s"), _item("b", "s"), _item("c", "s"), _item("d", "t")]
    out, *_ = _run(SplitSpec("train", (1, 10), 3), [_task(0, items)], config=config)
    assert [r["formula"] for r in out.rows] == ["a", "b", "d"]
    assert out.stats["dropped: skeleton at its training cap"] == 1
    test, *_ = _run(SplitSpec("test-1-10", (1, 10), 3), [_task(0, items)], config=config)
    assert [r["formula"] for r in test.rows] == ["a", "b", "c"]


def test_the_task_budget_stops_a_split_short_with_what_it_has():
    config = GenerationConfig(max_tasks_per_split=2)
    results = [_task(0, [_item("a")]), _task(1, []), _task(2, [_item("b")])]
    out, pool, *_ = _run(SplitSpec("test-1-10", (1, 10), 5), results, config=config)
    assert [r["formula"] for r in out.rows] == ["a"] and out.tasks == 2
    assert len(pool.calls) == 2


def test_a_split_with_nothing_after_the_candidate_budget_is_an_error(monkeypatch):
    monkeypatch.setattr(generate, "MAX_CANDIDATES_WITHOUT_FORMULA", 25)
    results = [_task(t, [], candidates=10, **{"rejected: constant": 10}) for t in range(5)]
    pool = ScriptedPool(results)
    with pytest.raises(GenerationError) as exc:
        generate.generate_split(pool, GenerationConfig(), SplitSpec("test-1-10", (1, 10), 5), 1,
                                MemoryStore(), set(), set())
    assert "test-1-10" in str(exc.value)
    assert len(pool.calls) == 3  # 30 candidates pass the budget of 25: task 3 is never asked for
    # a split that runs out of tasks with nothing is an error too, not an empty split
    with pytest.raises(GenerationError):
        _run(SplitSpec("test-1-10", (1, 10), 5), results[:2],
             config=GenerationConfig(max_tasks_per_split=2))


def test_an_empty_split_asks_for_no_task():
    out, pool, *_ = _run(SplitSpec("test-1-10", (1, 10), 0), [])
    assert out.rows == [] and out.tasks == 0 and pool.calls == []


# ---------------------------------------------------------------- run_task on a real batch

#: Default filters, a batch of 20,000 trees of 5-9 elements: about a second a task, and every
#: outcome occurs (duplicates, canonical forms that change size, each rejection reason, hard).
SMALL = GenerationConfig(domain="symbol", seed=5, batch_size=20_000)
TEST_SPEC = SplitSpec("test-1-10", (5, 9), 50)


def _outcomes(stats: dict) -> int:
    """Candidates accounted for: every candidate ends under exactly one of these."""
    return (stats.get("constant_rejected", 0) + stats.get("size_changed_by_canonical_form", 0)
            + stats.get("duplicate", 0) + stats.get("excluded: formula or skeleton in train", 0)
            + stats.get("hard", 0)
            + sum(v for k, v in stats.items() if k.startswith("rejected: ")))


def test_run_task_accounts_for_every_candidate_once_and_times_its_phases():
    result = generate.run_task(SMALL, TEST_SPEC, 2, 0)
    st, timing = result["stats"], result["timing"]
    assert st["candidates"] == SMALL.batch_size == _outcomes(st)
    assert st["hard"] == len(result["items"]) > 0 and st["constant_rejected"] > 0
    assert st["duplicate"] > 0 and st["size_changed_by_canonical_form"] > 0
    phases = ["sample_s", "constant_filter_s", "spot_and_count_s"]
    assert all(timing[k] >= 0 for k in phases)
    assert timing["total_s"] >= sum(timing[k] for k in phases)
    assert timing["total_s"] < 600
    rows = result["items"]
    assert len({r["formula"] for r in rows}) == len(rows)
    assert all(5 <= parse(r["formula"], SYMBOL).size <= 9 for r in rows)


def test_run_task_never_returns_what_train_holds():
    free = generate.run_task(SMALL, TEST_SPEC, 2, 0)["items"]
    formulas = frozenset(r["formula"] for r in free[::2])
    skeletons = frozenset(r["skeleton"] for r in free[1::3])
    blocked = generate.run_task(SMALL, TEST_SPEC, 2, 0, exclude=formulas,
                                exclude_skeletons=skeletons)
    kept = blocked["items"]
    assert not {r["formula"] for r in kept} & formulas
    assert not {r["skeleton"] for r in kept} & skeletons
    # the rest of the task is unchanged: exactly the unblocked formulas remain, counted once
    expected = [r for r in free if r["formula"] not in formulas and r["skeleton"] not in skeletons]
    assert [r["formula"] for r in kept] == [r["formula"] for r in expected]
    excluded = Counter(r["formula"] in formulas or r["skeleton"] in skeletons for r in free)[True]
    assert blocked["stats"]["excluded: formula or skeleton in train"] >= excluded
    assert blocked["stats"]["candidates"] == _outcomes(blocked["stats"])


def test_run_task_pairs_are_a_hard_formula_and_its_diverse_partner():
    spec = SplitSpec("train", (5, 9), 50, pairs=True)
    result = generate.run_task(SMALL, spec, 0, 1)
    st, rows = result["stats"], result["items"]
    assert len(rows) % 2 == 0 and rows
    assert st["hard"] == len(rows) // 2 + st.get("no diverse partner", 0)
    assert st["candidates"] == _outcomes(st)
    assert st["mutants"] > 0
    assert all(a["formula"] != b["formula"] for a, b in zip(rows[::2], rows[1::2]))
