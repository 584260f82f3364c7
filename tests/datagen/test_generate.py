"""End-to-end generation: splits, pairs, disjointness, determinism across jobs, resume, dask."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from ltl_datagen import generate
from ltl_datagen.corpus import read_corpus
from ltl_datagen.domains import CRAFT, SYMBOL
from ltl_datagen.errors import GenerationError, LtlDatagenError
from ltl_datagen.formula import parse
from ltl_datagen.generate import GenerationConfig, make_corpus, run_task
from ltl_datagen.hardness import HardnessConfig, judge
from ltl_datagen.mutation import overlap
from ltl_datagen.shards import ShardStore


def _rows(path):
    return pq.read_table(path).replace_schema_metadata(None)


def test_splits_have_their_sizes_ranges_and_pairs(small_corpus):
    c = read_corpus(small_corpus)
    assert c.splits == ["train", "test-in", "test-1-10", "test-11-15", "test-16-20"]
    n = {s: len(c.split_indices(s)) for s in c.splits}
    assert n == {"train": 40, "test-in": 12, "test-1-10": 12, "test-11-15": 12, "test-16-20": 12}
    ranges = {
        "train": (1, 10),
        "test-in": (1, 10),
        "test-1-10": (1, 10),
        "test-11-15": (11, 15),
        "test-16-20": (16, 20),
    }
    for s in c.splits:
        for r in c.records(s):
            lo, hi = ranges[s]
            assert lo <= r.formula.size <= hi
    train = list(c.records("train"))
    pairs = [r.pair_id for r in train]  # pairs adjacent (A then B), in shuffled order
    assert sorted(pairs) == [i // 2 for i in range(40)] and pairs[::2] == pairs[1::2]
    assert pairs != sorted(pairs)
    assert [r.mutant for r in train] == [i % 2 == 1 for i in range(40)]


def test_every_formula_passes_the_filter_with_the_stored_dfa_and_count(small_corpus):
    c = read_corpus(small_corpus)
    cfg = HardnessConfig(**c.meta["params"]["hardness"])
    for r in c.records():
        again = parse(r.canonical, SYMBOL)
        v = judge(again, SYMBOL, cfg)
        assert v.accepted, (r.canonical, v.reason)
        assert v.count == r.accepted_count and v.dfa == r.dfa
        assert str(again) == r.canonical


def test_pairs_are_diverse(small_corpus):
    c = read_corpus(small_corpus)
    cfg = HardnessConfig(**c.meta["params"]["hardness"])
    train = list(c.records("train"))
    for a, b in zip(train[::2], train[1::2]):
        va, vb = judge(a.formula, SYMBOL, cfg), judge(b.formula, SYMBOL, cfg)
        assert overlap(va, vb, SYMBOL, 200, seed=5) <= 0.25


def test_splits_are_disjoint_by_formula_and_skeleton(small_corpus):
    c = read_corpus(small_corpus)
    by = {s: {r.canonical for r in c.records(s)} for s in c.splits}
    skel = {s: {r.formula.skeleton() for r in c.records(s)} for s in c.splits}
    for s in ("test-1-10", "test-11-15", "test-16-20"):
        assert not by[s] & by["train"]
        assert not skel[s] & skel["train"]
    assert by["test-in"] <= by["train"]
    ids = {r.id: r for r in c.records("train")}
    for r in c.records("test-in"):
        assert ids[r.source_id].canonical == r.canonical
    all_ood = [f for s in ("test-1-10", "test-11-15", "test-16-20") for f in by[s]]
    assert len(all_ood) == len(set(all_ood)) and len(by["train"]) == 40


def test_metadata_records_every_option_and_statistics(small_corpus):
    meta = read_corpus(small_corpus).meta
    params = meta["params"]
    assert params["seed"] == 7 and params["hardness"]["max_accept_ratio"] == 1e-3
    assert params["diversity"] == {"samples": 100, "max_overlap": 0.1, "tries": 30}
    assert set(meta["stats"]["splits"]) == {"train", "test-1-10", "test-11-15", "test-16-20"}
    assert meta["stats"]["splits"]["train"]["counters"]["candidates"] > 0


def test_same_seed_same_corpus_whatever_the_number_of_jobs(tmp_path):
    cfg = GenerationConfig(n_train=10, n_test=4, seed=3, batch_size=2048)
    make_corpus(cfg, tmp_path / "one.parquet", jobs=1)
    make_corpus(cfg, tmp_path / "two.parquet", jobs=2)
    assert _rows(tmp_path / "one.parquet").equals(_rows(tmp_path / "two.parquet"))
    other = GenerationConfig(n_train=10, n_test=4, seed=4, batch_size=2048)
    make_corpus(other, tmp_path / "other.parquet", jobs=1)
    assert not _rows(tmp_path / "one.parquet").equals(_rows(tmp_path / "other.parquet"))


def _cli(*args):
    return [sys.executable, "-m", "ltl_datagen.cli", *args]


def test_resume_after_a_kill_gives_the_same_corpus(tmp_path):
    args = ["make", "--n", "60", "--n-test", "10", "--batch-size", "1024", "--seed", "11"]
    ref = tmp_path / "ref.parquet"
    subprocess.run(_cli(*args, "-o", str(ref)), check=True, capture_output=True)
    out = tmp_path / "out.parquet"
    parts = tmp_path / "out.parquet.parts"
    proc = subprocess.Popen(
        _cli(*args, "-o", str(out)), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 60
    while time.time() < deadline and len(list(parts.glob("train-*.json"))) < 4:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not out.exists() and len(list(parts.glob("*.json"))) >= 4
    again = subprocess.run(_cli(*args, "-o", str(out)), capture_output=True, text=True)
    assert again.returncode != 0 and "--resume" in again.stderr
    subprocess.run(_cli(*args, "-o", str(out), "--resume"), check=True, capture_output=True)
    assert _rows(out).equals(_rows(ref))
    assert not parts.exists()


def test_resume_refuses_shards_made_with_other_options(tmp_path):
    out = tmp_path / "c.parquet"
    cfg = GenerationConfig(n_train=4, n_test=2, batch_size=1024)
    (tmp_path / "c.parquet.parts").mkdir()
    (tmp_path / "c.parquet.parts" / "manifest.json").write_text('{"fingerprint": "0"}')
    with pytest.raises(LtlDatagenError, match="other options"):
        make_corpus(cfg, out, resume=True)
    assert not out.exists()


def test_dask_backend_on_a_local_cluster_gives_the_same_corpus(tmp_path):
    distributed = pytest.importorskip("distributed")
    cfg = GenerationConfig(n_train=8, n_test=3, seed=5, batch_size=2048)
    make_corpus(cfg, tmp_path / "loky.parquet", jobs=1)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        make_corpus(
            cfg, tmp_path / "dask.parquet", backend="dask", scheduler=cluster.scheduler_address
        )
    assert _rows(tmp_path / "loky.parquet").equals(_rows(tmp_path / "dask.parquet"))


@pytest.mark.slow
def test_craft_corpus_uses_craft_propositions_and_no_next(tmp_path):
    from ltl_datagen.generate import find_solvability

    spec = find_solvability("craft")
    cfg = GenerationConfig(
        domain="craft", n_train=6, n_test=2, seed=1, batch_size=2048, solvability=spec
    )
    out = tmp_path / "craft.parquet"
    make_corpus(cfg, out, jobs=1)
    c = read_corpus(out)
    assert c.domain is CRAFT
    for r in c.records():
        assert r.formula.propositions() <= set(CRAFT.propositions)
        assert "X" not in r.formula.operators()
    assert c.meta["stats"]["solvability"] == (spec or "none (no check registered for this domain)")


def test_bad_options_are_clear_errors():
    with pytest.raises(LtlDatagenError, match="size range"):
        GenerationConfig(train_sizes=(5, 2))
    with pytest.raises(LtlDatagenError, match="unknown domain"):
        GenerationConfig(domain="chess")
    assert np.isfinite(HardnessConfig().max_accept_ratio)


def test_a_split_that_finds_nothing_is_an_error_not_an_empty_corpus(tmp_path):
    # tiny batches: the split stops at max_tasks_per_split, long before the candidate budget
    cfg = GenerationConfig(
        n_train=2, n_test=0, train_sizes=(1, 1), batch_size=1, max_tasks_per_split=5
    )
    out = tmp_path / "c.parquet"
    with pytest.raises(GenerationError, match=r"split train .* in 5 candidates \(5 tasks"):
        make_corpus(cfg, out)
    assert list(tmp_path.iterdir()) == []


def test_the_candidate_budget_stops_a_hopeless_split(tmp_path, monkeypatch):
    monkeypatch.setattr(generate, "MAX_CANDIDATES_WITHOUT_FORMULA", 40_000)
    cfg = GenerationConfig(n_train=2, n_test=1, test_sizes=((1, 2),), batch_size=4096)
    with pytest.raises(GenerationError, match=r"split test-1-2 .* 40,960 candidates \(10 tasks"):
        make_corpus(cfg, tmp_path / "c.parquet")
    assert list(tmp_path.iterdir()) == []  # the train shards cannot help a rerun: removed


def test_wrong_shaped_shards_are_recomputed(tmp_path):
    cfg = GenerationConfig(n_train=6, n_test=2, seed=2, batch_size=1024, test_sizes=((11, 12),))
    make_corpus(cfg, tmp_path / "ref.parquet")
    out = tmp_path / "out.parquet"
    store = ShardStore(tmp_path / "out.parquet.parts", cfg, resume=False)
    good = run_task(cfg, cfg.splits()[0], 0, 1)
    row = pq.read_table(tmp_path / "ref.parquet").slice(0, 1).to_pylist()[0]
    item = {k: v for k, v in row.items() if k not in ("id", "split", "pair_id", "mutant")}
    del item["source_id"]
    store.path("train", 0).write_text("{}")
    store.path("train", 1).write_text(json.dumps({**good, "items": [{**item, "dfa_table": "x"}]}))
    store.path("train", 2).write_text(json.dumps({**good, "task": 7}))
    store.path("train", 3).write_text(json.dumps({**good, "task": 3, "stats": {"hard": "many"}}))
    store.path("test-11-12", 0).write_text("[1, 2]")
    make_corpus(cfg, out, resume=True)
    assert _rows(out).equals(_rows(tmp_path / "ref.parquet"))


def test_no_shard_folder_is_left_by_a_run_stopped_before_its_first_task(tmp_path):
    def interrupt(**_):
        raise KeyboardInterrupt

    cfg = GenerationConfig(n_train=2, n_test=0, batch_size=256)
    with pytest.raises(KeyboardInterrupt):
        make_corpus(cfg, tmp_path / "c.parquet", progress=interrupt)
    assert list(tmp_path.iterdir()) == []


def test_an_unreachable_dask_scheduler_is_a_clear_error(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(generate, "DASK_CONNECT_TIMEOUT_S", 1)
    cfg = GenerationConfig(n_train=2, n_test=0)
    with pytest.raises(LtlDatagenError, match=r"cannot reach dask scheduler tcp://127\.0\.0\.1:1"):
        make_corpus(cfg, tmp_path / "c.parquet", backend="dask", scheduler="tcp://127.0.0.1:1")
    assert list(tmp_path.iterdir()) == []


def test_configs_no_formula_can_pass_are_refused_up_front():
    with pytest.raises(GenerationError, match="every trace is a constant"):
        GenerationConfig(hardness=HardnessConfig(horizon=1, max_accept_ratio=0.5))
    with pytest.raises(GenerationError, match="smallest non-zero"):
        # one trace of the 32 of length 1 is a ratio of 1/32
        GenerationConfig(hardness=HardnessConfig(horizon=1, reject_constant=False))
    with pytest.raises(LtlDatagenError, match="overlap"):
        GenerationConfig(test_sizes=((1, 10), (10, 12)))
    with pytest.raises(LtlDatagenError, match="seed"):
        GenerationConfig(seed=-1)
    GenerationConfig(hardness=HardnessConfig(horizon=1, reject_constant=False, max_accept_ratio=1))


def test_every_formula_is_below_the_documented_ratio_by_an_independent_count(small_corpus):
    """Not judge() again: the count is redone from the stored DFA by a plain vector recurrence,
    the ratio compared in exact fractions with the documented 1e-3, and the constant rule checked
    by the textbook LTLf evaluator."""
    from fractions import Fraction

    from ltl_datagen.semantics import holds

    c = read_corpus(small_corpus)
    horizon, k = 15, SYMBOL.k
    constants = [[{p for i, p in enumerate(SYMBOL.propositions) if v >> i & 1}] * horizon
                 for v in range(1 << k)]
    for r in c.records():
        dfa = r.dfa
        free = 2 ** (k - len(dfa.propositions))
        n = [int(a) for a in dfa.accepting]  # traces of length t accepted from each state
        for _ in range(horizon):
            n = [free * sum(n[int(d)] for d in dfa.table[s]) for s in range(dfa.n_states)]
        assert n[0] == r.accepted_count > 0
        assert Fraction(r.accepted_count, 32**horizon) <= Fraction(1, 1000), r.canonical
        assert not any(holds(r.formula, t) for t in constants), r.canonical
        assert dfa.n_states >= 2


def _craft_make(tmp_path, name="craft.parquet", **kw):
    from ltl_datagen.generate import find_solvability

    cfg = GenerationConfig(domain="craft", n_train=2, n_test=1, seed=1, batch_size=2048,
                           test_sizes=((1, 10),), solvability=find_solvability("craft"), **kw)
    make_corpus(cfg, tmp_path / name, jobs=1)
    return cfg, read_corpus(tmp_path / name)


@pytest.fixture(scope="module")
def craft_made(tmp_path_factory):
    """A tiny Craft corpus made with the registered solvability check (about a second)."""
    return _craft_make(tmp_path_factory.mktemp("craft"))


def _unsolvable_count(corpus) -> int:
    splits = corpus.meta["stats"]["splits"].values()
    return sum(s["counters"].get("rejected: unsolvable on sampled maps", 0) for s in splits)


def test_a_craft_make_keeps_only_formulas_the_registered_check_solves(craft_made):
    from ltl_envs.solvability import craft_solvable

    cfg, c = craft_made
    assert cfg.solvability == "ltl_envs.solvability:craft_solvable"
    assert c.meta["stats"]["solvability"] == "ltl_envs.solvability:craft_solvable"
    assert _unsolvable_count(c) >= 1  # with seed 1 the check refuses a hard formula of train
    for r in c.records():
        seed = generate.stable_seed(cfg.seed, r.canonical)
        assert craft_solvable(r.formula, horizon=15, n_maps=cfg.craft_maps, seed=seed)


def test_a_formula_the_craft_check_refuses_is_left_out_and_counted(
    craft_made, tmp_path, monkeypatch
):
    import ltl_envs.solvability as solvability

    _, before = craft_made
    victim = next(before.records("train")).canonical
    real = solvability.craft_solvable
    calls: list[tuple[str, int, int]] = []

    def refuse_victim(f, *, horizon, n_maps, seed):
        calls.append((str(f), horizon, n_maps))
        return str(f) != victim and real(f, horizon=horizon, n_maps=n_maps, seed=seed)

    monkeypatch.setattr(solvability, "craft_solvable", refuse_victim)
    _, after = _craft_make(tmp_path, "after.parquet")
    assert victim not in {r.canonical for r in after.records()}
    assert _unsolvable_count(after) >= _unsolvable_count(before) + 1
    assert (victim, 15, 4) in calls and all(h == 15 and m == 4 for _, h, m in calls)


def test_a_check_over_its_memory_cap_is_counted_under_its_own_reason(monkeypatch):
    from collections import Counter

    from ltl_datagen.config import SplitSpec
    from ltl_datagen.errors import AutomatonTooLarge

    def too_large(f, **kwargs):
        raise AutomatonTooLarge(str(f), "search layer", 10, 1)

    monkeypatch.setattr("ltl_datagen.generate._load_callable", lambda spec: too_large)
    cfg = GenerationConfig(n_train=0, n_test=4, batch_size=8192, solvability="any:check")
    stats: Counter = Counter()
    for task in range(4):  # about 3 candidates per task pass the filter and reach the check
        result = run_task(cfg, SplitSpec("test-11-15", (11, 15), 4), 2, task)
        assert result["items"] == []
        stats.update(result["stats"])
    assert stats["rejected: automaton over memory cap"] > 0
    assert stats["rejected: unsolvable on sampled maps"] == 0 and stats["hard"] == 0


def test_a_compilation_over_its_cap_is_rejected_under_that_reason_and_never_cached(monkeypatch):
    """Below the subset-construction cap the DFA is built; above it, AutomatonTooLarge (a one-line
    user error) and, in the generator, the rejection reason of the memory caps, not cached."""
    from ltl_datagen import automaton, hardness
    from ltl_datagen.config import SplitSpec
    from ltl_datagen.errors import AutomatonTooLarge

    text = "F(a & X(b & X(c & X d)))"

    def built(cap: int) -> bool:
        automaton._compile_cached.cache_clear()
        monkeypatch.setattr(automaton, "MAX_DFA_SUBSETS", cap)
        try:
            automaton.compile_formula(text)
            return True
        except AutomatonTooLarge as e:
            assert f"subset-construction states would be {cap + 1:,} (cap {cap:,})" in str(e)
            return False

    needed = next(cap for cap in range(1, 50) if built(cap))  # the construction's state count
    assert needed > 2 and not built(needed - 1)
    hardness._REJECTED.clear()
    verdict = hardness.judge(parse(text), SYMBOL, HardnessConfig())
    assert verdict.reason == hardness.OVER_CAP and not hardness._REJECTED

    monkeypatch.setattr(automaton, "MAX_DFA_SUBSETS", 2)  # nearly everything is over it now
    automaton._compile_cached.cache_clear()
    cfg = GenerationConfig(n_train=0, n_test=4, batch_size=4096)
    result = run_task(cfg, SplitSpec("test-1-10", (1, 10), 4), 2, 0)
    assert result["stats"]["rejected: automaton over memory cap"] > 0
    automaton._compile_cached.cache_clear()


def test_splits_are_written_in_a_seeded_random_order_with_test_in_pointing_at_its_train_rows():
    """Generation order is biased (the blind cap fills early): the written order is shuffled per
    split, ids follow it, and each test-in row's source_id is the id of an identical train row."""
    from ltl_datagen.generate import shuffle_splits

    rows = [{"id": i, "split": "train", "formula": f"f{i}", "source_id": -1, "pair_id": i // 2,
             "mutant": i % 2 == 1} for i in range(50)]
    rows += [{"id": 50 + k, "split": "test-in", "formula": f"f{j}", "source_id": j}
             for k, j in enumerate(range(0, 50, 5))]
    rows += [{"id": 60 + i, "split": "test-1-10", "formula": f"g{i}", "source_id": -1}
             for i in range(30)]
    out = shuffle_splits(rows, seed=4)
    assert [r["id"] for r in out] == list(range(len(rows)))
    assert [r["split"] for r in out] == [r["split"] for r in rows]  # splits stay contiguous
    for name in ("train", "test-in", "test-1-10"):
        before = [r["formula"] for r in rows if r["split"] == name]
        after = [r["formula"] for r in out if r["split"] == name]
        assert sorted(after) == sorted(before) and after != before
    train = [r for r in out if r["split"] == "train"]
    assert all(a["pair_id"] == b["pair_id"] and not a["mutant"] and b["mutant"]
               for a, b in zip(train[::2], train[1::2]))  # a pair moves as one, A first
    by_id = {r["id"]: r for r in out}
    for r in out:
        if r["split"] == "test-in":
            assert by_id[r["source_id"]]["split"] == "train"
            assert by_id[r["source_id"]]["formula"] == r["formula"]
    assert out == shuffle_splits(rows, seed=4) and out != shuffle_splits(rows, seed=5)


def test_train_per_skeleton_caps_repeated_skeletons_in_train_only(tmp_path):
    """train_per_skeleton=1: every training formula has its own skeleton (without the cap the same
    seed repeats some), the drops are counted, the corpus is the same for any -j, test splits
    still avoid train's skeletons, and the default leaves the fingerprint as before the option."""
    from collections import Counter

    base = dict(n_train=40, n_test=4, seed=5, batch_size=2048, test_sizes=((1, 10),))
    make_corpus(GenerationConfig(**base), tmp_path / "plain.parquet", jobs=1)
    plain = read_corpus(tmp_path / "plain.parquet")
    train_skeletons = Counter(r.formula.skeleton() for r in plain.records("train"))
    assert max(train_skeletons.values()) > 1  # the cap has something to do
    capped_cfg = GenerationConfig(**base, train_per_skeleton=1)
    make_corpus(capped_cfg, tmp_path / "one.parquet", jobs=1)
    make_corpus(capped_cfg, tmp_path / "two.parquet", jobs=2)
    assert _rows(tmp_path / "one.parquet").equals(_rows(tmp_path / "two.parquet"))
    capped = read_corpus(tmp_path / "one.parquet")
    skeletons = [r.formula.skeleton() for r in capped.records("train")]
    assert len(skeletons) == 40 and len(set(skeletons)) == 40
    counters = capped.meta["stats"]["splits"]["train"]["counters"]
    assert counters["dropped: skeleton at its training cap"] > 0
    assert capped.meta["params"]["train_per_skeleton"] == 1
    assert not {r.formula.skeleton() for r in capped.records("test-1-10")} & set(skeletons)
    assert "train_per_skeleton" not in GenerationConfig(**base).to_dict()
    with pytest.raises(LtlDatagenError, match="train per skeleton must be a non-negative"):
        GenerationConfig(**base, train_per_skeleton=-1)


def test_a_test_split_task_reads_its_exclusions_from_a_shared_file_as_it_would_in_memory(
    tmp_path,
):
    """Local worker pools get the training formulas and skeletons through one file per split
    (read once per worker): a task given the handle excludes exactly what it excludes given the
    sets, and a file that changed under the run is an error, not a silent miss. The exclusions
    are the committed default corpus's 10,000 training formulas, which test-1-10 candidates hit."""
    from ltl_datagen.errors import LtlDatagenError

    corpus = read_corpus(Path(__file__).resolve().parents[2] / "corpora" / "symbol.parquet")
    train = corpus.split_indices("train")
    formulas = frozenset(corpus.table["formula"].take(train).to_pylist())
    skeletons = frozenset(corpus.table["skeleton"].take(train).to_pylist())
    cfg = GenerationConfig(seed=7, batch_size=4096)
    index, spec = next((i, s) for i, s in enumerate(cfg.splits()) if s.name == "test-1-10")
    shared = (generate.share_file(tmp_path, formulas), generate.share_file(tmp_path, skeletons))
    assert generate.share_file(tmp_path, formulas) == shared[0]  # written once, same handle
    excluded = "excluded: formula or skeleton in train"
    for task in range(2):
        direct = generate.run_task(cfg, spec, index, task, formulas, skeletons)
        via_file = generate.run_task(cfg, spec, index, task, *shared)
        assert direct["items"] == via_file["items"]
        assert direct["stats"].get(excluded) == via_file["stats"].get(excluded)
    assert direct["stats"][excluded] > 0
    generate._read_shared.cache_clear()
    Path(shared[0].path).write_text('["a"]')
    with pytest.raises(LtlDatagenError, match="changed while the run was using it"):
        generate.run_task(cfg, spec, index, 0, *shared)
    generate._read_shared.cache_clear()
    inline = generate.TaskPool("loky", 1)
    assert inline.share(None, formulas) is formulas  # inline: the set itself


def test_rejections_shared_between_workers_change_speed_only(tmp_path, monkeypatch):
    """A task reports the raw trees it rejects; a task given them (as a local pool's workers get
    them, through a file) answers those trees from memory, with the same items and verdicts."""
    from ltl_datagen import hardness

    cfg = GenerationConfig(seed=5, batch_size=2048)
    train, test = cfg.splits()[0], cfg.splits()[1]
    monkeypatch.setattr(hardness, "_REJECTED", {})
    reported = run_task(cfg, train, 0, 0, report=True)
    assert reported["rejections"] and "rejections" not in run_task(cfg, train, 0, 1)
    assert {r for _, r in reported["rejections"]} <= {
        "trivial automaton", "no accepted trace", "acceptance ratio too high"}
    known = generate.share_rejections(tmp_path, dict(reported["rejections"]))
    monkeypatch.setattr(hardness, "_REJECTED", {})
    cold = run_task(cfg, test, 1, 0)
    monkeypatch.setattr(hardness, "_REJECTED", {})
    generate._absorb.cache_clear()
    warm = run_task(cfg, test, 1, 0, known=known)
    assert warm["items"] == cold["items"]
    assert warm["stats"]["spot_calls"] < cold["stats"]["spot_calls"]
    assert warm["stats"]["cached_rejections"] > cold["stats"].get("cached_rejections", 0)
    for key in ("candidates", "hard", "rejected: trivial automaton"):
        assert warm["stats"].get(key) == cold["stats"].get(key)
    # what a pool offers a split: only keys as wide as its trees can be
    pool = generate.TaskPool("loky", 2)
    pool.rejections = dict(reported["rejections"])
    assert pool.known_rejections(ShardStore(tmp_path / "p", cfg, False), (11, 15)) is None
    assert pool.known_rejections(ShardStore(tmp_path / "q", cfg, False), (1, 10)) is not None
    assert generate.TaskPool("loky", 1).rejections is None  # inline: one memory already


def test_the_sampled_prefilter_changes_speed_only(monkeypatch):
    """Tasks with and without the sampled ratio pre-filter accept the same formulas and reject
    the same number for each reason; with it, fewer candidates reach Spot."""
    from ltl_datagen import hardness, mutation

    cfg = GenerationConfig(seed=11, batch_size=4096)
    train = cfg.splits()[0]
    monkeypatch.setattr(hardness, "_REJECTED", {})
    fast = [run_task(cfg, train, 0, t) for t in range(3)]
    off = lambda batch, domain, config: np.zeros(len(batch), dtype=bool)
    monkeypatch.setattr(generate, "sampled_too_easy", off)
    monkeypatch.setattr(mutation, "sampled_too_easy", off)
    monkeypatch.setattr(hardness, "_REJECTED", {})
    exact = [run_task(cfg, train, 0, t) for t in range(3)]
    for a, b in zip(fast, exact):
        assert a["items"] == b["items"]
        for key in ("hard", "rejected: acceptance ratio too high", "rejected: trivial automaton"):
            assert a["stats"].get(key) == b["stats"].get(key)
    assert sum(a["stats"]["sampled_rejections"] for a in fast) > 0
    spot = lambda runs: sum(r["stats"]["spot_calls"] for r in runs)
    assert spot(fast) < spot(exact)
