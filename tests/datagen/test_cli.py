"""The command line: outputs, and bad input as one-line errors with a non-zero exit."""

import json

import numpy as np
from click.testing import CliRunner

from ltl_datagen.cli import main


def run(*args):
    return CliRunner().invoke(main, list(args))


def test_show_prints_tree_canonical_form_dfa_and_count():
    r = run("show", "G(a -> X b) & F c")
    assert r.exit_code == 0, r.output
    assert "canonical:  F c & G (a -> X b)" in r.output
    assert "DFA: 5 states over (a, b, c)" in r.output
    assert "673122501245962027008 of 37778931862957161709568" in r.output
    assert "└── " in r.output


def test_show_a_corpus_row(small_corpus):
    r = run("show", "3", "--corpus", str(small_corpus))
    assert r.exit_code == 0, r.output
    assert "row 3 of" in r.output and "split train" in r.output


def test_malformed_formula_unknown_proposition_and_bad_row():
    r = run("show", "G(a -> ) & F c")
    assert r.exit_code == 1
    assert r.output.strip() == (
        "Error: malformed formula 'G(a -> ) & F c' at column 8: "
        "syntax error, unexpected closing parenthesis"
    )
    r = run("show", "F zz", "--domain", "symbol")
    assert r.exit_code == 1 and "'zz'" in r.output and "symbol domain" in r.output
    r = run("show", "x", "--corpus", "nowhere.parquet")
    assert r.exit_code == 1 and "row id" in r.output


def test_stats_table_and_json(small_corpus):
    r = run("stats", str(small_corpus))
    assert r.exit_code == 0, r.output
    for word in (
        "train",
        "test-in",
        "test-16-20",
        "tree nodes",
        "DFA states",
        "best formula-blind agent",
        "acceptance ratio",
    ):
        assert word in r.output
    r = run("stats", str(small_corpus), "--json")
    data = json.loads(r.output)
    from ltl_datagen.corpus import read_corpus

    c = read_corpus(small_corpus)
    for s in data["splits"]:
        # the reported share is exactly what the reported trace achieves
        trace = np.array([s["blind_trace"]])
        recs = list(c.records(s["split"]))
        solved = sum(
            bool(r.dfa.accepting[r.dfa.run(r.dfa.local_valuations(trace, c.domain))][0])
            for r in recs
        )
        assert len(s["blind_trace"]) == 15 and s["blind_share"] == solved / len(recs)


def test_stats_on_a_corrupt_file(tmp_path):
    bad = tmp_path / "bad.parquet"
    bad.write_text("hello")
    r = run("stats", str(bad))
    assert r.exit_code == 1 and "not a readable Parquet file" in r.output
    assert len(r.output.strip().splitlines()) == 1


def test_make_does_not_overwrite_and_rejects_bad_options(tmp_path, small_corpus):
    target = tmp_path / "keep.parquet"
    target.write_bytes(small_corpus.read_bytes())
    r = run("make", "--n", "2", "-o", str(target))
    assert r.exit_code == 1 and "--force" in r.output
    assert target.read_bytes() == small_corpus.read_bytes()
    r = run("make", "--n", "2", "--train-sizes", "5-2", "-o", str(tmp_path / "x.parquet"))
    assert r.exit_code == 1 and "size range 5-2" in r.output
    assert not (tmp_path / "x.parquet").exists()
    r = run("make", "--train-sizes", "ten", "-o", str(tmp_path / "x.parquet"))
    assert r.exit_code == 2 and "size range like 1-10" in r.output
    r = run("make", "--n", "2", "-j", "0", "-o", str(tmp_path / "x.parquet"))
    assert r.exit_code == 1 and "jobs must be" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "x.parquet").exists()


def test_make_writes_a_corpus(tmp_path):
    out = tmp_path / "tiny.parquet"
    r = run("make", "--n", "4", "--n-test", "2", "--batch-size", "2048", "-o", str(out))
    assert r.exit_code == 0, r.output
    assert out.exists() and "wrote" in r.output
