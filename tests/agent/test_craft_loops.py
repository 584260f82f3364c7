"""evaluate_split's ``watch`` hook and scripts/craft_loops.py, the loop probe built on it."""

from __future__ import annotations

import importlib.util
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from ltl_agent.checkpoint import load_checkpoint
from ltl_agent.evaluate import evaluate_split
from ltl_datagen import read_corpus

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "craft_loops.py"


def _script():
    spec = importlib.util.spec_from_file_location("craft_loops", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_watch_sees_every_step_of_every_counted_episode(craft_run, craft_corpus):
    agent = load_checkpoint(craft_run).agent()
    corpus = read_corpus(craft_corpus)
    calls: Counter = Counter()
    starts: dict[int, int] = {}

    def watch(env, episode):
        for i, k in enumerate(episode.tolist()):
            if k not in starts:
                starts[k] = int(env.t[i])
            calls[k] += 1

    plain = evaluate_split(agent, corpus, "test-in", 0, num_envs=4)
    watched = evaluate_split(agent, corpus, "test-in", 0, num_envs=4, watch=watch)
    ep = watched.episodes
    # watching changes nothing the evaluation counts
    assert np.array_equal(ep.success, plain.episodes.success)
    assert np.array_equal(ep.length, plain.episodes.length)
    # one call per step taken, and the first call of each episode is at its step 0
    assert [calls[k] for k in range(len(ep.ids))] == ep.length.tolist()
    assert all(starts[k] == 0 for k in range(len(ep.ids)))


def test_loop_table_accounts_for_every_episode(craft_run, craft_corpus, capsys):
    module = _script()
    assert module.main([str(craft_run), str(craft_corpus), "--split", "test-in"]) == 0
    out = capsys.readouterr().out.splitlines()
    plain = evaluate_split(load_checkpoint(craft_run).agent(), read_corpus(craft_corpus),
                           "test-in", 0)
    ep = plain.episodes
    rows = {line.split(" | ")[0].lstrip("| "): line for line in out if line.startswith("| ")
            and not line.startswith("| outcome") and not line.startswith("|---")}
    total = sum(int(rows[k].split(" | ")[1]) for k in ("success", "violation", "time-out")
                if k in rows)
    assert total == len(ep.ids)
    timeouts = int((~ep.success & ~ep.violation).sum())
    assert int(rows["time-out"].split(" | ")[1]) == timeouts if timeouts else "time-out" not in rows
    for line in rows.values():
        n, repeating, _, cycles = (int(float(x)) for x in line.strip("| ").split(" | ")[1:])
        assert 0 <= cycles <= repeating <= n


def test_a_symbol_run_a_missing_run_and_a_corrupt_corpus_are_one_line_errors(
        symbol_run, symbol_corpus, craft_run, tmp_path):
    with pytest.raises(SystemExit, match="a symbol run; loops are a Craft probe"):
        _script().main([str(symbol_run), str(symbol_corpus)])
    with pytest.raises(SystemExit, match=r"^error: no checkpoint at"):
        _script().main([str(tmp_path / "none"), str(symbol_corpus)])
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"not parquet")
    with pytest.raises(SystemExit, match=r"^error: .*bad\.parquet"):
        _script().main([str(craft_run), str(bad)])
