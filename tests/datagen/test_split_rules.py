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
from typing import ClassVar

import numpy as np
import pytest

from ltl_datagen import generate, hardness
from ltl_datagen.blind import make_probes, probe_solved, stack_rows
from ltl_datagen.config import GenerationConfig, SplitSpec
from ltl_datagen.domains import SYMBOL
from ltl_datagen.errors import GenerationError
from ltl_datagen.formula import parse
from ltl_datagen.hardness import HardnessConfig


class ScriptedPool:
    """Returns task ``t``'s scripted result for ``submit(run_task, config, spec, index, t, ...)``
    and records what each task was given (its exclusions)."""

    window = 1
    rejections = None  # an inline-like pool: nothing shared between workers

    def __init__(self, results: list[dict]) -> None:
        self.results = results
        self.calls: list[tuple] = []
        self.banned: list = []

    def share(self, store, values):
        return values

    def known_rejections(self, store, size_range):
        return None

    def submit(self, fn, config, spec, index, task, exclude, exclude_skeletons, banned,
               known=None, report=False):
        assert fn is generate.run_task and index == 1  # the split's index, as _run passes it
        self.calls.append((task, exclude, exclude_skeletons))
        self.banned.append(banned)
        return generate._Done(self.results[task])


class MemoryStore:
    def __init__(self, cached: dict[int, dict] | None = None, split: str = "") -> None:
        self.cached = cached or {}
        self.split = split
        self.saved: list[int] = []

    def load(self, split, task):
        return self.cached.get(task)

    def save(self, split, result):
        assert split == self.split
        self.saved.append(result["task"])


def _item(formula: str, skeleton: str | None = None) -> dict:
    return {"formula": formula, "skeleton": skeleton or f"sk({formula})"}


def _task(t: int, items: list[dict], candidates: int = 10, **stats) -> dict:
    return {"task": t, "items": items, "stats": {"candidates": candidates, **stats},
            "timing": {"total_s": 0.5}}


def _run(spec, results, *, seen=(), excluded=(), config=None, store=None, progress=None):
    pool = ScriptedPool(results)
    seen_set, store = set(seen), store or MemoryStore(split=spec.name)
    out = generate.generate_split(pool, config or GenerationConfig(), spec, 1, store, seen_set,
                                  set(excluded), progress)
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
    store = MemoryStore(cached={0: _task(0, [_item("a")])}, split="test-1-10")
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
    monkeypatch.setattr(generate, "MAX_CANDIDATES_WITHOUT_FORMULA", 30)
    results = [_task(t, [], candidates=10, **{"rejected: constant": 10}) for t in range(5)]
    pool = ScriptedPool(results)
    with pytest.raises(GenerationError) as exc:
        generate.generate_split(pool, GenerationConfig(), SplitSpec("test-1-10", (1, 10), 5), 1,
                                MemoryStore(split="test-1-10"), set(), set())
    assert "test-1-10" in str(exc.value)
    assert len(pool.calls) == 3  # 30 candidates reach the budget of 30: task 3 is never asked for
    # a split that runs out of tasks with nothing is an error too, not an empty split
    with pytest.raises(GenerationError):
        _run(SplitSpec("test-1-10", (1, 10), 5), results[:2],
             config=GenerationConfig(max_tasks_per_split=2))


def test_an_empty_split_asks_for_no_task():
    FakeBar.made = []
    out, pool, *_ = _run(SplitSpec("test-1-10", (1, 10), 0), [], progress=FakeBar)
    assert out.rows == [] and out.tasks == 0 and pool.calls == []
    assert out.stats == Counter() and out.timing == Counter() and out.wall_s == 0.0
    assert isinstance(out.stats, Counter) and isinstance(out.timing, Counter)
    assert FakeBar.made == []  # no progress bar for a split with nothing to do


class FakeBar:
    """A tqdm stand-in that records what the coordinator tells it."""

    made: ClassVar[list] = []

    def __init__(self, total=None, desc=None) -> None:
        self.total, self.desc, self.updates, self.postfix, self.closed = total, desc, [], [], False
        FakeBar.made.append(self)

    def update(self, n) -> None:
        self.updates.append(n)

    def set_postfix(self, **kw) -> None:
        self.postfix.append(kw)

    def close(self) -> None:
        self.closed = True


class FakeClock:
    """``time.perf_counter`` advancing by exactly one second a call."""

    def __init__(self) -> None:
        self.now = 100.0

    def perf_counter(self) -> float:
        self.now += 1.0
        return self.now


def test_progress_shows_rows_candidates_and_spot_calls(monkeypatch):
    FakeBar.made = []
    spec = SplitSpec("test-11-15", (11, 15), 3)
    results = [_task(0, [_item("a"), _item("b")], candidates=1500, spot_calls=20),
               _task(1, [_item("c"), _item("d")], candidates=2_500_000, spot_calls=1000)]
    _run(spec, results, progress=FakeBar)
    (bar,) = FakeBar.made
    assert (bar.total, bar.desc, bar.updates, bar.closed) == (3, "test-11-15", [1, 1, 1], True)
    assert bar.postfix == [{"tried": "1.5k", "spot": "20", "refresh": False},
                           {"tried": "2.5M", "spot": "1.0k", "refresh": False}]


def test_timings_add_up_over_tasks(monkeypatch):
    monkeypatch.setattr(generate, "time", FakeClock())
    spec = SplitSpec("test-1-10", (1, 10), 3)
    results = [_task(t, [_item(f"f{t}")]) for t in range(3)]
    out, *_ = _run(spec, results)
    pairs, *_ = _run(SplitSpec("train", (1, 10), 2, pairs=True),
                     [_task(0, [_item("p"), _item("q")])])
    assert [type(r["pair_id"]) for r in pairs.rows] == [int, int]
    # one tick per task for the cap's bookkeeping; the wall time spans every call in between
    assert out.timing["blind_cap_s"] == 3.0 and out.timing["total_s"] == 1.5
    assert out.wall_s == 7.0  # start, 2 calls per task, end: 8 ticks, 7 seconds apart
    assert isinstance(out.rows[0]["pair_id"], int)


class FakeCap:
    """A blind cap that refuses every item whose formula starts with "x" and reports probe 7
    as saturated once anything was admitted."""

    def __init__(self) -> None:
        self.admitted = 0
        self.asked: list = []

    def saturated(self):
        return np.array([7] if self.admitted else [], dtype=np.int64)

    def solved(self, items):
        return np.array([[m["formula"].startswith("x")] for m in items])

    def admit(self, solved) -> bool:
        self.asked.append(solved.shape[0])
        if solved.any():
            return False
        self.admitted += 1
        return True


def test_the_blind_cap_refuses_items_and_its_saturated_probes_reach_later_tasks(monkeypatch):
    caps = []
    monkeypatch.setattr(generate, "_probe_cap",
                        lambda config, target: caps.append((config, target)) or cap)
    cap = FakeCap()
    config = GenerationConfig(blind_cap=0.1, cap_lag=0)
    spec = SplitSpec("train", (1, 10), 4, pairs=True)
    results = [_task(0, [_item("a"), _item("b"), _item("x1"), _item("c")]),
               _task(1, [_item("x2"), _item("d"), _item("e"), _item("f")]),
               _task(2, [])]
    out, pool, seen, _ = _run(spec, results, config=config)
    assert caps == [(config, 4)]
    assert [r["formula"] for r in out.rows] == ["a", "b", "e", "f"]
    assert out.stats["dropped: a blind probe trace would exceed the cap"] == 4  # two pairs
    assert cap.asked == [2, 2, 2, 2]  # one pair at a time
    assert "x1" not in seen and "c" not in seen
    # task 0 was dispatched before anything was admitted, task 1 after (cap_lag 0)
    assert [b.tolist() for b in pool.banned] == [[], [7]]


def test_without_a_cap_every_task_is_told_no_probe_is_full():
    _, pool, *_ = _run(SplitSpec("test-1-10", (1, 10), 2),
                       [_task(0, [_item("a")]), _task(1, [_item("b")])])
    assert all(b.dtype == np.int64 and b.shape == (0,) for b in pool.banned)


def test_drop_counts_add_up_over_tasks():
    config = GenerationConfig(train_per_skeleton=1)
    spec = SplitSpec("train", (1, 10), 3)
    results = [_task(0, [_item("a", "s"), _item("b", "s"), _item("g", "old"), _item("c", "t")]),
               _task(1, [_item("d", "s"), _item("h", "old"), _item("e", "u")]),
               _task(2, [_item("i", "old")])]
    out, *_ = _run(spec, results, config=config, excluded={"old"})
    assert [r["formula"] for r in out.rows] == ["a", "c", "e"]
    assert out.stats["dropped: skeleton at its training cap"] == 2
    assert out.stats["dropped: skeleton seen in train"] == 2  # task 2 is never consumed


def test_items_after_the_target_in_the_same_task_are_not_counted():
    out, *_ = _run(SplitSpec("test-1-10", (1, 10), 2),
                   [_task(0, [_item("a"), _item("b"), _item("a"), _item("z", "old")])],
                   excluded={"old"})
    assert [r["formula"] for r in out.rows] == ["a", "b"]
    assert "dropped: duplicate across tasks or splits" not in out.stats
    assert "dropped: skeleton seen in train" not in out.stats


# ---------------------------------------------------------------- run_task on a real batch


@pytest.fixture(autouse=True)
def fresh_rejection_memory(monkeypatch):
    """run_task's outcome counts depend on the process's memory of rejected patterns; every test
    starts from an empty one, so what earlier tests (or an earlier mutant) left cannot leak in."""
    monkeypatch.setattr(hardness, "_REJECTED", {})


#: Default filters, a batch of 20,000 trees of 5-9 elements: about a second a task, and every
#: outcome occurs (duplicates, canonical forms that change size, each rejection reason, hard).
SMALL = GenerationConfig(domain="symbol", seed=5, batch_size=20_000)
TEST_SPEC = SplitSpec("test-1-10", (5, 9), 50)


def _outcomes(stats: dict) -> int:
    """Candidates accounted for: every candidate ends under exactly one of these."""
    return (stats.get("constant_rejected", 0) + stats.get("size_changed_by_canonical_form", 0)
            + stats.get("duplicate", 0) + stats.get("excluded: formula or skeleton in train", 0)
            + stats.get("hard", 0)
            + sum(v for k, v in stats.items()
                  if k.startswith("rejected: ") and not k.startswith("rejected: mutant")))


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


def test_run_task_consults_and_feeds_the_rejection_memory(monkeypatch):
    """Rejections are remembered per renaming pattern (with the task's filter settings and the
    reason) and a remembered pattern is rejected without Spot, under its remembered reason."""
    remembered = []
    monkeypatch.setattr(generate, "remember_rejection",
                        lambda domain, key, hard, reason: remembered.append((key, hard, reason)))
    monkeypatch.setattr(generate, "cached_rejection", lambda domain, key, hard: None)
    spec = SplitSpec("test-1-10", (5, 9), 50)
    generate.run_task(SMALL, spec, 2, 3)
    assert remembered and all(k is not None and h is SMALL.hardness and r
                              for k, h, r in remembered)
    asked = []

    def planted(domain, key, hard):
        asked.append((domain.name, key, hard))
        return "planted reason"

    monkeypatch.setattr(generate, "cached_rejection", planted)
    result = generate.run_task(SMALL, spec, 2, 3)
    st = result["stats"]
    assert result["items"] == [] and st.get("spot_calls", 0) == 0
    assert st["rejected: planted reason"] == st["cached_rejections"] == len(asked) > 0
    assert all(d == "symbol" and k is not None and h is SMALL.hardness for d, k, h in asked)
    assert st["candidates"] == _outcomes(st)


def test_run_task_drops_what_a_full_probe_trace_solves_before_spot():
    """``banned`` probes (full under the split's cap) remove exactly the formulas that accept
    one of them, candidates and partners alike, and nothing else."""
    probes = make_probes(SYMBOL, SMALL.hardness.horizon)
    free = generate.run_task(SMALL, TEST_SPEC, 2, 0)["items"]
    solved = probe_solved(stack_rows(free, SYMBOL), probes)
    banned = np.flatnonzero(solved.any(axis=0))[:100]
    assert banned.size
    hit = solved[:, banned].any(axis=1)
    assert 0 < hit.sum() < len(free)
    capped = generate.run_task(SMALL, TEST_SPEC, 2, 0, banned=banned)
    assert [r["formula"] for r in capped["items"]] == [r["formula"]
                                                       for r, h in zip(free, hit) if not h]
    st = capped["stats"]
    assert st["rejected: accepts a full blind probe"] >= hit.sum()
    assert st["candidates"] == _outcomes(st)
    pairs = generate.run_task(SMALL, SplitSpec("train", (5, 9), 50, pairs=True), 0, 1,
                              banned=banned)
    rows = pairs["items"]
    assert rows and not probe_solved(stack_rows(rows, SYMBOL), probes)[:, banned].any()
    assert pairs["stats"]["rejected: mutant accepts a full blind probe"] > 0
    assert pairs["stats"]["candidates"] == _outcomes(pairs["stats"])


class Spies:
    """Counts what run_task asks of the filter: judge calls (and how many came from the
    rejection memory) and pattern-memory hits, to check its counters exactly."""

    def __init__(self, monkeypatch) -> None:
        self.judged = self.judged_cached = self.judged_sampled = self.pattern_hits = 0
        real_judge, real_cached = generate.judge, generate.cached_rejection

        def judge(f, domain, hard, **kwargs):
            v = real_judge(f, domain, hard, **kwargs)
            self.judged += 1
            self.judged_cached += bool(v.cached)
            self.judged_sampled += bool(v.sampled)
            return v

        def cached(domain, key, hard):
            reason = real_cached(domain, key, hard)
            self.pattern_hits += reason is not None
            return reason

        monkeypatch.setattr(generate, "judge", judge)
        monkeypatch.setattr(generate, "cached_rejection", cached)


def test_run_task_counts_spot_calls_memory_hits_and_phase_times_exactly(monkeypatch):
    """With a clock that ticks once per reading, each phase's time is a count of its steps."""
    monkeypatch.setattr(generate, "time", FakeClock())
    spies = Spies(monkeypatch)
    result = generate.run_task(SMALL, TEST_SPEC, 2, 0)
    st, timing = result["stats"], result["timing"]
    assert st["spot_calls"] == spies.judged - spies.judged_cached - spies.judged_sampled > 1
    assert st["sampled_rejections"] == spies.judged_sampled > 0
    assert st["cached_rejections"] == spies.judged_cached + spies.pattern_hits > 0
    assert set(timing) == {"sample_s", "constant_filter_s", "spot_and_count_s", "sampled_ratio_s",
                           "total_s"}
    assert timing["sample_s"] == 1 and timing["constant_filter_s"] == 2
    assert timing["sampled_ratio_s"] == 1  # one bit-parallel pass over the task's fresh candidates
    # pattern keys, the memory's first answers, then one span per candidate it or judge answered
    assert timing["spot_and_count_s"] == 2 + spies.pattern_hits + spies.judged
    assert timing["total_s"] > sum(v for k, v in timing.items() if k != "total_s")
    assert set(result) == {"task", "items", "stats", "timing"} and result["task"] == 0
    pairs = generate.run_task(SMALL, SplitSpec("train", (5, 9), 50, pairs=True), 0, 1)
    assert pairs["task"] == 1
    formulas = [r["formula"] for r in pairs["items"]]
    assert len(set(formulas)) == len(formulas)  # no partner twice, no partner as a candidate
    assert set(pairs["timing"]) == {"sample_s", "constant_filter_s", "spot_and_count_s",
                                    "sampled_ratio_s", "mutation_s", "total_s"}
    assert pairs["timing"]["mutation_s"] == pairs["stats"]["hard"] > 1


def test_every_partner_a_full_probe_solves_is_refused_and_counted(monkeypatch):
    """A partner that accepts a full probe is refused and the search goes on; each refusal is
    one count (here every probe check says yes, so every partner is refused)."""
    checks, proposed = [], []
    monkeypatch.setattr(generate, "probe_solved",
                        lambda stack, probes: checks.append(1) or np.ones((1, probes.size), bool))
    real = generate.find_partner

    def find_partner(*args):
        v = real(*args)
        if v is not None:
            proposed.append(str(v.formula))
        return v

    monkeypatch.setattr(generate, "find_partner", find_partner)
    spec = SplitSpec("train", (5, 9), 50, pairs=True)
    result = generate.run_task(SMALL, spec, 0, 1, banned=np.array([3]))
    st = result["stats"]
    assert result["items"] == [] and st["hard"] == st["no diverse partner"] > 0
    assert st["rejected: mutant accepts a full blind probe"] == len(checks) == len(proposed)
    # a refused partner is never proposed again, and the search goes on after a refusal
    assert len(set(proposed)) == len(proposed) and len(proposed) > st["hard"]


def fake_check_factory(calls: list):
    """A solvability check for Symbol formulas: refuses those holding ``b``, is over its memory
    cap on those holding ``e`` (both outcomes the generator must count apart)."""
    from ltl_datagen.errors import AutomatonTooLarge

    def check(f, *, horizon, n_maps, seed):
        calls.append((str(f), horizon, n_maps, seed))
        props = f.propositions()
        if "e" in props:
            raise AutomatonTooLarge(str(f), "test states", 10, 5)
        return "b" not in props

    return check


def test_run_task_applies_the_solvability_check_to_formulas_and_partners(monkeypatch):
    calls, loaded = [], []
    monkeypatch.setattr(generate, "_load_callable",
                        lambda spec: loaded.append(spec) or fake_check_factory(calls))
    monkeypatch.setattr(generate, "time", FakeClock())
    config = GenerationConfig(domain="symbol", seed=5, batch_size=20_000, craft_maps=3,
                              solvability="somewhere:check")
    free = generate.run_task(SMALL, TEST_SPEC, 2, 0)["items"]
    result = generate.run_task(config, TEST_SPEC, 2, 0)
    st, rows = result["stats"], result["items"]
    assert loaded == ["somewhere:check"]
    assert [c[0] for c in calls] == [r["formula"] for r in free]  # each hard formula, once
    assert all(c[1:3] == (SMALL.hardness.horizon, 3) for c in calls)
    assert all(c[3] == generate.stable_seed(5, c[0]) for c in calls)
    props = [parse(r["formula"], SYMBOL).propositions() for r in free]
    kept = [r["formula"] for r, p in zip(free, props) if "b" not in p and "e" not in p]
    refused = sum("b" in p and "e" not in p for p in props)
    assert [r["formula"] for r in rows] == kept and refused != len(kept)  # counts tell apart
    assert st["rejected: unsolvable on sampled maps"] == refused > 1
    assert st[f"rejected: {generate.OVER_CAP}"] == sum("e" in p for p in props) > 1
    assert result["timing"]["solvability_s"] == len(calls)
    assert st["candidates"] == _outcomes(st)
    # partners go through the same check: none of a kept pair holds "b" or "e"
    calls.clear()
    pairs = generate.run_task(config, SplitSpec("train", (5, 9), 50, pairs=True), 0, 4)
    assert pairs["items"] and len(calls) > len(pairs["items"]) // 2
    assert all(not {"b", "e"} & parse(r["formula"], SYMBOL).propositions()
               for r in pairs["items"])


def test_run_task_without_the_constant_filter_or_with_the_tree_prior():
    for config in (
        GenerationConfig(domain="symbol", seed=5, batch_size=3000,
                         hardness=HardnessConfig(reject_constant=False)),
        GenerationConfig(domain="symbol", seed=5, batch_size=20_000, size_prior="trees"),
    ):
        result = generate.run_task(config, TEST_SPEC, 2, 0)
        st = result["stats"]
        assert st["candidates"] == config.batch_size == _outcomes(st)
        if not config.hardness.reject_constant:
            assert st["constant_rejected"] == 0 and st["spot_calls"] > 0
            # no banned probe given is no probe banned (the constant trace, probe 0, included)
            probes = make_probes(SYMBOL, config.hardness.horizon)
            assert probe_solved(stack_rows(result["items"], SYMBOL), probes)[:, 0].any()
            empty = generate.run_task(config, TEST_SPEC, 2, 0, banned=np.zeros(0, np.int64))
            assert empty["items"] == result["items"]
        else:  # the tree prior draws more large trees than the uniform one
            sizes = [parse(r["formula"], SYMBOL).size for r in result["items"]]
            assert sizes and min(sizes) >= 5


def test_canonical_forms_at_both_ends_of_the_size_range_are_kept():
    """A loose filter (no constant filter, ratio up to 0.5) keeps small formulas, so both ends
    of the range 3-5 are reached; a canonical form outside the range is counted, not kept."""
    loose = GenerationConfig(domain="symbol", seed=5, batch_size=3000, hardness=HardnessConfig(
        max_accept_ratio=0.5, reject_constant=False))
    result = generate.run_task(loose, SplitSpec("test-1-10", (3, 5), 5000), 2, 0)
    sizes = {parse(r["formula"], SYMBOL).size for r in result["items"]}
    assert sizes == {3, 4, 5}
    assert result["stats"]["size_changed_by_canonical_form"] > 0
