"""The formula-blind probes, the search bound and the generator's cap (DESIGN.md section 3)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from ltl_datagen import read_corpus
from ltl_datagen.blind import (
    MIN_CAP_FORMULAS,
    ProbeCap,
    blind_bound,
    make_probes,
    probe_solved,
    stack_dfas,
    traces_solved,
)
from ltl_datagen.cli import main
from ltl_datagen.config import GenerationConfig
from ltl_datagen.corpus import META_KEY
from ltl_datagen.domains import CRAFT, SYMBOL
from ltl_datagen.errors import LtlDatagenError
from ltl_datagen.generate import make_corpus


def _stack(records):
    return stack_dfas([(r.dfa.propositions, r.dfa.table, r.dfa.accepting) for r in records], SYMBOL)


def _accepts(record, trace: np.ndarray) -> np.ndarray:
    """The textbook way: run the formula's own DFA over each trace (``(R, T)`` valuations)."""
    dfa = record.dfa
    return dfa.accepting[dfa.run(dfa.local_valuations(trace, SYMBOL))]


def test_probes_are_every_two_piece_trace_for_symbol():
    probes = make_probes(SYMBOL, 15)
    traces = probes.traces()
    assert traces.shape == (32 * 32 * 15, 15)
    # u^i v^(15-i) for every u, v and 1 <= i <= 15 (i = 15: the constant u^15), nothing else.
    want = {
        (u,) * i + (v,) * (15 - i) for u in range(32) for v in range(32) for i in range(1, 16)
    }
    assert {tuple(t) for t in traces.tolist()} == want


def test_craft_probes_are_a_sample_that_holds_every_constant():
    probes = make_probes(CRAFT, 15)
    assert probes.size == 4096 * 15
    constant_pairs = probes.first[probes.first == probes.then]
    assert set(constant_pairs.tolist()) == set(range(512))


def test_probe_evaluation_matches_running_each_dfa(small_corpus):
    corpus = read_corpus(small_corpus)
    records = list(corpus.records())
    probes = make_probes(SYMBOL, corpus.horizon)
    solved = probe_solved(_stack(records), probes)
    traces = probes.traces()
    for f, record in enumerate(records):
        assert np.array_equal(solved[f], _accepts(record, traces)), record.canonical
    some = traces[:: 97]
    want = np.sum([_accepts(r, some) for r in records], axis=0)
    assert np.array_equal(traces_solved(_stack(records), some), want)



def test_probe_evaluation_of_sampled_pairs_in_chunks(small_corpus, monkeypatch):
    """Pairs that are not every (u, v) in order (Craft's sampled probes) take the general lookup;
    formulas split across chunks give the same rows."""
    import ltl_datagen.blind as blind

    corpus = read_corpus(small_corpus)
    records = list(corpus.records())
    rng = np.random.default_rng(5)
    first, then = rng.integers(0, 32, (2, 40))
    first[:3] = then[:3] = 7  # repeated pairs and a constant
    probes = blind.Probes(first, then, corpus.horizon)
    monkeypatch.setattr(blind, "_CHUNK_CELLS", probes.size * 3)  # 3 formulas per chunk
    solved = probe_solved(_stack(records), probes)
    traces = probes.traces()
    assert solved.shape == (len(records), probes.size)
    for f, record in enumerate(records):
        assert np.array_equal(solved[f], _accepts(record, traces)), record.canonical

def test_the_bound_is_achieved_by_its_trace_and_beats_every_probe(small_corpus):
    corpus = read_corpus(small_corpus)
    records = list(corpus.records("train"))
    bound = blind_bound(_stack(records), SYMBOL, corpus.horizon)
    trace = np.array([bound.trace])
    solved = int(sum(_accepts(r, trace)[0] for r in records))
    assert bound.solved == solved and bound.share == solved / len(records)
    hits = probe_solved(_stack(records), make_probes(SYMBOL, corpus.horizon)).sum(axis=0)
    assert bound.probe_share == hits.max() / len(records) <= bound.share


def test_hill_climbing_finds_a_trace_no_probe_is():
    # Each formula wants its own letter at step 0, neither it nor d at step 1, d at step 2: no
    # two-piece trace solves any of them; from {a} {} {d}... one letter at a time climbs to
    # {a,b,c} {} {d}..., which solves all three.
    from ltl_datagen.automaton import compile_formula

    dfas = [compile_formula(f"{x} & X(!{x} & !d & X d)") for x in "abc"]
    stack = stack_dfas([(d.propositions, d.table, d.accepting) for d in dfas], SYMBOL)
    start = np.array([[0b00001, 0, 0b01000, 0b01000, 0b01000, 0b01000]])
    bound = blind_bound(stack, SYMBOL, 6, extra=start)
    assert bound.probe_share == 0.0
    assert bound.solved == 3 and bound.share == 1.0
    trace = np.array([bound.trace])
    assert all(d.accepting[d.run(d.local_valuations(trace, SYMBOL))][0] for d in dfas)


def test_the_cap_admits_exactly_up_to_its_limit():
    cap = ProbeCap(0.1, 300, SYMBOL, 15)  # 30 formulas per probe
    assert cap.limit == 30
    row = np.zeros((1, cap.probes.size), dtype=bool)
    row[0, [5, 9]] = True
    for _ in range(30):
        assert cap.admit(row)
    assert not cap.admit(row)
    other = np.zeros_like(row)
    other[0, 6] = True
    assert cap.admit(other)  # a formula that avoids the full probes still goes in
    assert set(cap.saturated().tolist()) == {5, 9}
    pair = np.concatenate([other, row])
    assert not cap.admit(pair) and cap.hits[6] == 1  # a refused pair changes nothing


def test_small_splits_keep_a_floor_of_formulas_per_probe():
    assert ProbeCap(0.1, 50, SYMBOL, 15).limit == MIN_CAP_FORMULAS


def _meta(path):
    return json.loads(pq.read_schema(path).metadata[META_KEY])


@pytest.fixture(scope="module")
def capped(tmp_path_factory):
    """A corpus small enough for the fast suite whose cap binds: 7 formulas per probe in train,
    3 in test-11-15 (the floor of 10 per probe is lowered for it)."""
    mp = pytest.MonkeyPatch()
    mp.setattr("ltl_datagen.blind.MIN_CAP_FORMULAS", 2)
    out = tmp_path_factory.mktemp("capped") / "capped.parquet"
    cfg = GenerationConfig(
        n_train=24, n_test=10, seed=2, batch_size=2048, test_sizes=((11, 15),), blind_cap=0.3
    )
    make_corpus(cfg, out, jobs=1)
    yield out, cfg
    mp.undo()


def test_a_capped_corpus_has_no_probe_above_the_cap_in_any_split(capped):
    out, _ = capped
    corpus = read_corpus(out)
    probes = make_probes(SYMBOL, corpus.horizon)
    for split, limit in (("train", 7), ("test-in", 3), ("test-11-15", 3)):
        records = list(corpus.records(split))
        hits = probe_solved(_stack(records), probes).sum(axis=0)
        assert hits.max() <= limit, split
    counters = _meta(out)["stats"]["splits"]["train"]["counters"]
    refused = counters.get("rejected: accepts a full blind probe", 0) + counters.get(
        "dropped: a blind probe trace would exceed the cap", 0
    )
    assert refused > 0  # the cap was binding, so the check above means something


def test_the_bound_is_stored_in_the_metadata_and_stats_prints_it(capped):
    out, _ = capped
    meta = _meta(out)
    blind = meta["stats"]["blind"]
    assert blind["cap"] == 0.3 and meta["params"]["blind_cap"] == 0.3
    corpus = read_corpus(out)
    for split in corpus.splits:
        records = list(corpus.records(split))
        stored = blind[split]
        assert stored["solved"] == sum(_accepts(r, np.array([stored["trace"]]))[0] for r in records)
    result = CliRunner().invoke(main, ["stats", str(out)])
    assert result.exit_code == 0, result.output
    assert "two-piece" in result.output


def test_a_capped_corpus_is_the_same_whatever_the_number_of_jobs(capped, tmp_path):
    out, cfg = capped
    make_corpus(cfg, tmp_path / "two.parquet", jobs=2)
    a = pq.read_table(out).drop(["id"])
    b = pq.read_table(tmp_path / "two.parquet").drop(["id"])
    assert a.equals(b)


def test_blind_cap_option_values():
    runner = CliRunner()
    for bad in ("0", "1.5", "x", "nan", "-0.1"):
        result = runner.invoke(main, ["make", "--blind-cap", bad, "-o", "x.parquet"])
        assert result.exit_code == 2 and "--blind-cap" in result.output, bad
    with pytest.raises(LtlDatagenError, match="blind cap"):
        GenerationConfig(blind_cap=0.0)


def test_the_default_cap_is_the_domains(tmp_path, monkeypatch):
    """`make` without --blind-cap caps Symbol at 10% and leaves Craft uncapped (metadata)."""
    seen = {}

    def fake_make(config, output, **kwargs):
        seen[config.domain] = config.blind_cap
        raise LtlDatagenError("stop here")

    monkeypatch.setattr("ltl_datagen.generate.make_corpus", fake_make)
    for domain in ("symbol", "craft"):
        result = CliRunner().invoke(
            main, ["make", "--domain", domain, "-o", str(tmp_path / f"{domain}.parquet")]
        )
        assert result.exit_code == 1 and "stop here" in result.output
    assert seen == {"symbol": 0.1, "craft": None}
    CliRunner().invoke(main, ["make", "--blind-cap", "none", "-o", str(tmp_path / "n.parquet")])
    assert seen["symbol"] is None
