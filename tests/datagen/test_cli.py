"""The command line: outputs, and bad input as one-line errors with a non-zero exit."""

import json

import numpy as np
import pytest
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
        trace = np.array([s["blind"]["trace"]])
        recs = list(c.records(s["split"]))
        solved = sum(
            bool(r.dfa.accepting[r.dfa.run(r.dfa.local_valuations(trace, c.domain))][0])
            for r in recs
        )
        assert len(s["blind"]["trace"]) == 15 and s["blind"]["share"] == solved / len(recs)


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


def _error_line(r, code=1):
    """The one-line ``Error: ...`` of a failed command (no traceback)."""
    assert r.exit_code == code, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    return r.output.strip().splitlines()[-1]


def test_resume_never_overwrites_a_finished_corpus(tmp_path, small_corpus):
    target = tmp_path / "keep.parquet"
    target.write_bytes(small_corpus.read_bytes())
    r = run("make", "--n", "4", "--n-test", "2", "--seed", "7", "-o", str(target), "--resume")
    line = _error_line(r)
    assert "nothing to resume" in line and "keep.parquet.parts" in line and "--force" in line
    (tmp_path / "keep.parquet.parts").mkdir()
    r = run("make", "--n", "4", "-o", str(target), "--resume")
    assert "exists; pass --force" in _error_line(r)
    assert target.read_bytes() == small_corpus.read_bytes()


def test_make_refuses_ignored_options_and_odd_outputs(tmp_path):
    out = str(tmp_path / "x.parquet")
    cases = [
        (["--seed", "-3"], 2, "'--seed'"),
        (["-j", "-5"], 1, "jobs must be"),
        (["--scheduler", "tcp://h:1"], 1, "--scheduler applies to --backend dask only"),
        (["--craft-maps", "3"], 1, "--craft-maps applies to --domain craft only"),
        (["--backend", "dask", "-j", "2", "--scheduler", "tcp://h:1"], 1, "-j/--jobs applies"),
        (["--backend", "dask"], 1, "needs --scheduler"),
        (["--backend", "dask", "--scheduler", "nonsense"], 1, "cannot reach dask scheduler"),
        (["--test-sizes", "11-15,11-15"], 1, "11-15 is given twice"),
        (["--test-sizes", "1-10", "--test-sizes", "3-4"], 1, "1-10 and 3-4 overlap"),
        (["--train-sizes", "1-100"], 1, "above 30 elements"),
        (["--horizon", "1", "--max-accept-ratio", "0.5"], 1, "every trace is a constant"),
        (["--max-accept-ratio", "0"], 1, "smallest non-zero acceptance ratio"),
        (["--reject-two-piece", "--horizon", "2"], 1, "every trace is a two-piece"),
    ]
    for args, code, message in cases:
        if "dask" in args[1:2] and "nonsense" in args:
            pytest.importorskip("distributed")
        r = run("make", "--n", "4", "--n-test", "2", *args, "-o", out)
        assert message in _error_line(r, code), args
        assert not (tmp_path / "x.parquet.parts").exists(), args
    r = run("make", "--n", "4", "-o", str(tmp_path / "x.csv"))
    assert "does not end in .parquet" in _error_line(r)
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    r = run("make", "--n", "4", "-o", str(afile / "x.parquet"))
    assert "cannot create the shard folder" in _error_line(r)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]  # no .parts left behind


def test_an_impossible_split_fails_fast_and_leaves_nothing(tmp_path, monkeypatch):
    from ltl_datagen import generate

    monkeypatch.setattr(generate, "MAX_CANDIDATES_WITHOUT_FORMULA", 100_000)  # keeps the test fast
    out = tmp_path / "imp.parquet"
    r = run("make", "--n", "4", "--n-test", "0", "--train-sizes", "1-1", "-o", str(out))
    line = _error_line(r)
    assert "split train (1-1 elements): no formula passed the filters" in line
    assert "constant sequence accepted" in line
    assert list(tmp_path.iterdir()) == []


def test_make_warns_about_an_odd_n_and_a_short_test_in(tmp_path):
    out = tmp_path / "w.parquet"
    r = CliRunner().invoke(
        main, ["make", "--n", "3", "--n-test", "5", "--test-sizes", "", "-o", str(out)]
    )
    assert r.exit_code == 0, r.output
    assert "--n 3 is odd" in r.stderr
    assert "split test-in has 3 formulas, not 5" in r.stderr


def test_stats_refuses_a_negative_seed_and_handles_an_empty_corpus(tmp_path, small_corpus):
    assert "'--seed'" in _error_line(run("stats", str(small_corpus), "--seed", "-1"), 2)
    empty = tmp_path / "empty.parquet"
    r = run("make", "--n", "0", "--n-test", "0", "-o", str(empty))
    assert r.exit_code == 0, r.output
    r = run("stats", str(empty))
    assert r.exit_code == 0, r.output
    assert "0 rows" in r.output and "no formulas" in r.output
    assert json.loads(run("stats", str(empty), "--json").output)["splits"] == []


def test_show_strong_next_quoted_names_and_limits():
    r = run("show", "X[!] a", "--horizon", "1")  # strong next fails at the last position
    assert r.exit_code == 0, r.output
    assert "canonical:  X[!] a" in r.output and "(5 propositions): 0 of 32" in r.output
    assert "(5 propositions): 32 of 32" in run("show", "X a", "--horizon", "1").output
    r = run("show", '"a b" & c')
    assert r.exit_code == 0, r.output
    assert 'canonical:  "a b" & c' in r.output and "note: not every proposition" in r.output
    assert "operator" in _error_line(run("show", '"F" & a'))
    deep = run("show", "X " * 350 + "a")
    assert "350 levels deep" in _error_line(deep)
    many = " & ".join(f"F p{i}" for i in range(12))
    assert "12 propositions; show handles at most 9" in _error_line(run("show", many))


def test_show_a_corpus_row_at_another_horizon_or_domain(small_corpus):
    r = run("show", "3", "--corpus", str(small_corpus), "--horizon", "5")
    assert r.exit_code == 0, r.output
    assert "counted at horizon 5; the corpus uses 15" in r.output
    assert "accepted traces of length 5" in r.output
    r = run("show", "3", "--corpus", str(small_corpus), "--domain", "craft")
    assert "is a symbol corpus" in _error_line(r)


def test_resume_without_shards_says_it_starts_anew_and_an_early_interrupt_says_so(
    tmp_path, monkeypatch
):
    from ltl_datagen import generate

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(generate, "make_corpus", interrupted)
    out = str(tmp_path / "c.parquet")
    r = CliRunner().invoke(main, ["make", "--n", "2", "-o", out, "--resume"])
    assert r.exit_code == 130
    assert "note: there is no" in r.stderr and "starting a new run" in r.stderr
    assert "interrupted before any task finished; nothing was kept" in r.stderr
