"""Corpus files: round trip, and every kind of bad file is a clear one-line CorpusError."""

import json

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ltl_datagen.corpus import META_KEY, read_corpus, write_corpus, write_formula_list
from ltl_datagen.domains import SYMBOL
from ltl_datagen.errors import CorpusError

FORMULAS = {"train": ["G(a -> X b) & F c", "a U b"], "test-1-10": ["G !a & F b"]}


@pytest.fixture
def corpus_file(tmp_path):
    path = tmp_path / "c.parquet"
    write_formula_list(path, FORMULAS, SYMBOL)
    return path


def _rewrite(path, table, meta):
    table = table.replace_schema_metadata(
        None if meta is None else {META_KEY: json.dumps(meta).encode()}
    )
    pq.write_table(table, path)


def test_round_trip_keeps_formulas_dfas_and_exact_counts(corpus_file):
    c = read_corpus(corpus_file)
    assert c.splits == ["train", "test-1-10"] and len(c) == 3
    rec = next(c.records("train"))
    assert str(rec.formula) == "F c & G (a -> X b)"
    assert rec.accepted_count == 673122501245962027008
    assert rec.dfa.n_states == 5 and rec.dfa.propositions == ("a", "b", "c")
    assert c.find(2).split == "test-1-10"


def _one_line(err):
    msg = str(err.value)
    assert "\n" not in msg
    return msg


def test_missing_directory_and_garbage_files(tmp_path):
    with pytest.raises(CorpusError, match="does not exist") as e:
        read_corpus(tmp_path / "nope.parquet")
    _one_line(e)
    with pytest.raises(CorpusError, match="directory"):
        read_corpus(tmp_path)
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"this is not parquet at all" * 10)
    with pytest.raises(CorpusError, match="not a readable Parquet file") as e:
        read_corpus(junk)
    _one_line(e)


def test_truncated_file_is_reported(corpus_file, tmp_path):
    data = corpus_file.read_bytes()
    cut = tmp_path / "cut.parquet"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(CorpusError, match="Parquet"):
        read_corpus(cut)


def test_foreign_parquet_and_wrong_schema_version(corpus_file, tmp_path):
    foreign = tmp_path / "foreign.parquet"
    pq.write_table(pa.table({"x": [1, 2]}), foreign)
    with pytest.raises(CorpusError, match="not an ltl-datagen corpus") as e:
        read_corpus(foreign)
    _one_line(e)
    table = pq.read_table(corpus_file)
    meta = json.loads(table.schema.metadata[META_KEY])
    old = tmp_path / "old.parquet"
    _rewrite(old, table, {**meta, "schema_version": 99})
    with pytest.raises(CorpusError, match=r"schema version 99.*reads version 1"):
        read_corpus(old)


def test_missing_or_mistyped_columns_and_nulls(corpus_file, tmp_path):
    table = pq.read_table(corpus_file)
    meta = json.loads(table.schema.metadata[META_KEY])
    p = tmp_path / "bad.parquet"
    _rewrite(p, table.drop_columns(["dfa_table"]), meta)
    with pytest.raises(CorpusError, match="column 'dfa_table' is missing"):
        read_corpus(p)
    i = table.schema.get_field_index("elements")
    _rewrite(p, table.set_column(i, "elements", table.column("elements").cast(pa.float64())), meta)
    with pytest.raises(CorpusError, match="'elements' has type double"):
        read_corpus(p)
    i = table.schema.get_field_index("formula")
    _rewrite(p, table.set_column(i, "formula", pa.array([None, "a", "b"], pa.string())), meta)
    with pytest.raises(CorpusError, match="missing values"):
        read_corpus(p)


def test_unknown_split_is_a_clear_error(corpus_file):
    with pytest.raises(CorpusError, match=r"no split 'valid'.*train, test-1-10"):
        read_corpus(corpus_file).split_indices("valid")


def test_failed_write_leaves_the_existing_file_untouched(corpus_file):
    before = corpus_file.read_bytes()
    with pytest.raises((pa.ArrowInvalid, pa.ArrowTypeError, TypeError, KeyError)):
        write_corpus(corpus_file, [{"id": "not an int"}], SYMBOL, 15, {}, {})
    assert corpus_file.read_bytes() == before
    assert sorted(p.name for p in corpus_file.parent.iterdir()) == ["c.parquet"]
