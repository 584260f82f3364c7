"""Corpus files: round trip, and every kind of bad file is a clear one-line CorpusError."""

import json
import re

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ltl_datagen.corpus import META_KEY, read_corpus, write_corpus, write_formula_list
from ltl_datagen.domains import CRAFT, SYMBOL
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


def _damaged(corpus_file, tmp_path, row=0, meta=None, **cells):
    """A copy of the corpus with some cells of one row (and metadata keys) replaced."""
    table = pq.read_table(corpus_file)
    old = json.loads(table.schema.metadata[META_KEY])
    rows = table.to_pylist()
    rows[row].update(cells)
    p = tmp_path / "damaged.parquet"
    _rewrite(p, pa.Table.from_pylist(rows, schema=table.schema), {**old, **(meta or {})})
    return p


@pytest.mark.parametrize(
    ("meta", "message"),
    [
        ({"horizon": "abc"}, "horizon 'abc' is not a positive integer"),
        ({"horizon": 0}, "horizon 0 is not a positive integer"),
        ({"horizon": True}, "horizon True is not a positive integer"),
        ({"propositions": ["a", "b"]}, "propositions ['a', 'b'] are not those of the symbol"),
        (
            {"domain": "craft", "propositions": list(CRAFT.propositions)},
            "column 'dfa_props', row 0 (id 0)",
        ),
    ],
)
def test_bad_metadata_values(corpus_file, tmp_path, meta, message):
    with pytest.raises(CorpusError, match=re.escape(message)) as e:
        read_corpus(_damaged(corpus_file, tmp_path, meta=meta))
    _one_line(e)


# row 1 is "a U b": ops [U, a, b], DFA over (a, b) with 3 states
@pytest.mark.parametrize(
    ("cells", "message"),
    [
        ({"id": 0}, "column 'id', row 1 (id 0): this id is also used by an earlier row"),
        ({"dfa_table": [0, 1, 2]}, "'dfa_table', row 1 (id 1): 3 entries, expected dfa_states x"),
        ({"dfa_props": ["a", "b", "c"]}, "'dfa_table', row 1 (id 1): 12 entries, expected"),
        ({"dfa_props": ["b", "a"]}, "'dfa_props', row 1 (id 1): ['b', 'a'] are not distinct"),
        ({"dfa_props": ["a", "zz"]}, "'dfa_props', row 1"),
        ({"dfa_table": [0, 1, 2, 3] * 3}, "'dfa_table', row 1 (id 1): an entry is not a state"),
        ({"dfa_accepting": [True]}, "'dfa_accepting', row 1 (id 1): 1 flags for 3 states"),
        ({"dfa_states": 0, "dfa_table": [], "dfa_accepting": []}, "0 states"),
        ({"accepted_count": "xyz"}, "'accepted_count', row 1 (id 1): 'xyz' is not a decimal"),
        ({"accepted_count": "-5"}, "'-5' is not a decimal integer"),
        ({"accept_ratio": float("nan")}, "'accept_ratio', row 1 (id 1): nan is not in [0, 1]"),
        ({"tree_left": [0, -1, -1]}, "'tree_left', row 1 (id 1): a left child is not the next"),
        ({"tree_right": [1, -1, -1]}, "'tree_right', row 1 (id 1): a right child is not a later"),
        ({"tree_right": [2, 2, -1]}, "'tree_right', row 1 (id 1): a right child"),
        ({"tree_ops": ["U", "a", "zz"]}, "'tree_ops', row 1 (id 1): a label of ['U', 'a', 'zz']"),
        ({"tree_ops": ["U", "a", "F"]}, "'tree_left', row 1"),
        ({"tree_left": [1, -1]}, "'tree_left', row 1 (id 1): 2 entries for 3 tree_ops"),
        ({"elements": 4}, "'elements', row 1 (id 1): 4, but the tree has 3 nodes"),
        ({"depth": 3}, "'depth', row 1 (id 1): 3, but the tree is 1 deep"),
        ({"tree_left": [1, None, -1]}, "column 'tree_left' has missing values"),
    ],
)
def test_bad_row_values_name_the_file_column_and_row(corpus_file, tmp_path, cells, message):
    with pytest.raises(CorpusError, match=re.escape(message)) as e:
        read_corpus(_damaged(corpus_file, tmp_path, row=1, **cells))
    assert str(e.value).startswith(str(tmp_path / "damaged.parquet"))
    _one_line(e)


def test_a_node_with_two_parents_is_refused(tmp_path):
    path = tmp_path / "c.parquet"
    write_formula_list(path, {"train": ["!a & F b"]}, SYMBOL)  # [&, !, a, F, b]
    read_corpus(path)
    with pytest.raises(CorpusError, match=r"'tree_right', row 0 .* no parent or two"):
        read_corpus(_damaged(path, tmp_path, tree_ops=["&", "!", "a", "a", "b"],
                             tree_left=[1, 2, -1, -1, -1], tree_right=[2, -1, -1, -1, -1]))


def test_validation_accepts_a_large_multi_row_group_corpus(corpus_file, tmp_path):
    # Its speed (the checks are vectorised) is benchmarks/bench_corpus.py's, not a timed test.
    table = pq.read_table(corpus_file)
    big = pa.concat_tables([table] * 40_000)
    big = big.set_column(0, "id", pa.array(range(big.num_rows), pa.int64()))
    path = tmp_path / "big.parquet"
    _rewrite(path, big, json.loads(table.schema.metadata[META_KEY]))
    assert len(read_corpus(path)) == 120_000
