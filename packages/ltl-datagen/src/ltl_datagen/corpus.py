"""The corpus file: one Parquet table per corpus, one row per formula, schema versioned.

This module is the one place the schema lives. Columns (all non-null):

==================  ===================  ==================================================
column              type                 meaning
==================  ===================  ==================================================
id                  int64                row id, unique in the file
split               string               ``train``, ``test-in``, ``test-1-10``, ...
formula             string               canonical formula (Spot syntax, Spot's printing)
skeleton            string               formula with propositions blanked (see Formula)
pair_id             int64                train: index of the diversity pair; else -1
mutant              bool                 train: True for the mutated member B of a pair
source_id           int64                test-in: id of the train row it was drawn from; else -1
elements            int16                operators + propositions of the canonical tree
propositions        int16                distinct propositions
depth               int16                tree height, a single proposition has depth 0
tree_ops            list<string>         pre-order node labels (operator or proposition)
tree_left           list<int16>          pre-order index of the left child, -1 if none
tree_right          list<int16>          pre-order index of the right child, -1 if none
dfa_props           list<string>         local valuation bit i = dfa_props[i] (domain order)
dfa_states          int16                states of the minimal complete DFA (state 0 initial)
dfa_table           list<int32>          row-major transition table, states x 2**len(props)
dfa_accepting       list<bool>           accepting flag per state
accepted_count      string               exact number of accepted traces of length horizon
accept_ratio        float64              accepted_count / (2**k)**horizon
==================  ===================  ==================================================

File metadata key ``ltl_datagen`` holds JSON: ``schema_version``, ``domain``, ``propositions``,
``horizon``, ``params`` (every generation option) and ``stats``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from .automaton import DFA
from .domains import Domain, get_domain
from .errors import CorpusError, LtlDatagenError, first_line
from .files import atomic_write
from .formula import ARITY, MAX_DEPTH, OPERATORS, Formula

SCHEMA_VERSION = 1
META_KEY = b"ltl_datagen"
SPLITS_IN_ORDER = ("train", "test-in", "test-1-10", "test-11-15", "test-16-20")

SCHEMA = pa.schema(
    [
        ("id", pa.int64()),
        ("split", pa.string()),
        ("formula", pa.string()),
        ("skeleton", pa.string()),
        ("pair_id", pa.int64()),
        ("mutant", pa.bool_()),
        ("source_id", pa.int64()),
        ("elements", pa.int16()),
        ("propositions", pa.int16()),
        ("depth", pa.int16()),
        ("tree_ops", pa.list_(pa.string())),
        ("tree_left", pa.list_(pa.int16())),
        ("tree_right", pa.list_(pa.int16())),
        ("dfa_props", pa.list_(pa.string())),
        ("dfa_states", pa.int16()),
        ("dfa_table", pa.list_(pa.int32())),
        ("dfa_accepting", pa.list_(pa.bool_())),
        ("accepted_count", pa.string()),
        ("accept_ratio", pa.float64()),
    ]
)


@dataclass(frozen=True)
class FormulaRecord:
    """Everything a corpus row says about one formula, as Python values."""

    id: int
    split: str
    formula: Formula
    dfa: DFA
    accepted_count: int
    accept_ratio: float
    pair_id: int = -1
    mutant: bool = False
    source_id: int = -1

    @property
    def canonical(self) -> str:
        return self.formula.canonical

    def to_row(self) -> dict[str, Any]:
        f = self.formula
        nodes, left, right = f.preorder()
        return {
            "id": self.id,
            "split": self.split,
            "formula": f.canonical,
            "skeleton": f.skeleton(),
            "pair_id": self.pair_id,
            "mutant": self.mutant,
            "source_id": self.source_id,
            "elements": len(nodes),
            "propositions": len(f.propositions()),
            "depth": f.depth,
            "tree_ops": [n.name if n.is_ap else n.op for n in nodes],
            "tree_left": left.tolist(),
            "tree_right": right.tolist(),
            "dfa_props": list(self.dfa.propositions),
            "dfa_states": self.dfa.n_states,
            "dfa_table": self.dfa.table.reshape(-1).tolist(),
            "dfa_accepting": self.dfa.accepting.tolist(),
            "accepted_count": str(self.accepted_count),
            "accept_ratio": self.accept_ratio,
        }


def tree_from_arrays(ops: Sequence[str], left: Sequence[int], right: Sequence[int]) -> Formula:
    """Rebuild a Formula from the pre-order arrays of a corpus row."""

    def build(i: int) -> Formula:
        op = ops[i]
        if op not in ARITY:
            return Formula("ap", (), op)
        kids = tuple(build(int(c)) for c in (left[i], right[i])[: ARITY[op]])
        return Formula(op, kids)

    return build(0)


def write_corpus(
    path: str | Path,
    records: Sequence[FormulaRecord | dict[str, Any]],
    domain: Domain,
    horizon: int,
    params: dict[str, Any],
    stats: dict[str, Any],
) -> None:
    """Write a corpus atomically: a temporary file in the target folder, then a rename.

    ``records`` are :class:`FormulaRecord` objects or rows already in the schema's form.
    """
    path = Path(path)
    meta = {
        "schema_version": SCHEMA_VERSION,
        "domain": domain.name,
        "propositions": list(domain.propositions),
        "horizon": horizon,
        "params": params,
        "stats": stats,
    }
    rows = [r.to_row() if isinstance(r, FormulaRecord) else r for r in records]
    table = pa.Table.from_pylist(rows, schema=SCHEMA)
    table = table.replace_schema_metadata({META_KEY: json.dumps(meta, sort_keys=True).encode()})
    atomic_write_parquet(table, path)


def atomic_write_parquet(table: pa.Table, path: Path) -> None:
    atomic_write(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"))


class Corpus:
    """A validated corpus file in memory (columns as Arrow, rows on demand)."""

    def __init__(self, table: pa.Table, meta: dict[str, Any], path: Path | None = None) -> None:
        self.table = table
        self.meta = meta
        self.path = path
        self.domain = get_domain(meta["domain"])
        self.horizon = int(meta["horizon"])

    def __len__(self) -> int:
        return self.table.num_rows

    @property
    def splits(self) -> list[str]:
        present = set(self.table.column("split").to_pylist())
        return [s for s in SPLITS_IN_ORDER if s in present] + sorted(present - set(SPLITS_IN_ORDER))

    def split_indices(self, split: str) -> np.ndarray:
        """Row positions of a split, with a clear error for an unknown split or an empty corpus."""
        splits = np.asarray(self.table.column("split").to_pylist(), dtype=object)
        idx = np.flatnonzero(splits == split)
        if idx.size == 0:
            name = self.path or "<in memory>"
            if not splits.size:
                raise CorpusError(
                    f"corpus {name} is empty (no formulas in any split); make one with "
                    "`ltl-datagen make --n N` and N > 0"
                )
            raise CorpusError(f"corpus {name} has no split {split!r}; it has: "
                              f"{', '.join(self.splits)}")
        return idx

    def column(self, name: str) -> list[Any]:
        return self.table.column(name).to_pylist()

    def record(self, position: int) -> FormulaRecord:
        row = self.table.slice(position, 1).to_pylist()[0]
        return record_from_row(row)

    def records(self, split: str | None = None) -> Iterator[FormulaRecord]:
        positions = range(len(self)) if split is None else self.split_indices(split)
        rows = self.table.to_pylist() if split is None else self.table.take(positions).to_pylist()
        for row in rows:
            yield record_from_row(row)

    def find(self, row_id: int) -> FormulaRecord:
        ids = np.asarray(self.table.column("id"))
        hit = np.flatnonzero(ids == row_id)
        if hit.size == 0:
            raise CorpusError(f"corpus {self.path or ''} has no row with id {row_id}")
        return self.record(int(hit[0]))


def dfa_from_row(row: dict[str, Any]) -> DFA:
    """The DFA a corpus row (or a generator item) stores in its ``dfa_*`` columns."""
    props = tuple(row["dfa_props"])
    table = np.asarray(row["dfa_table"], dtype=np.int32).reshape(row["dfa_states"], 1 << len(props))
    return DFA(props, table, np.asarray(row["dfa_accepting"], dtype=bool))


def record_from_row(row: dict[str, Any]) -> FormulaRecord:
    dfa = dfa_from_row(row)
    formula = tree_from_arrays(row["tree_ops"], row["tree_left"], row["tree_right"])
    return FormulaRecord(
        id=row["id"],
        split=row["split"],
        formula=formula,
        dfa=dfa,
        accepted_count=int(row["accepted_count"]),
        accept_ratio=row["accept_ratio"],
        pair_id=row["pair_id"],
        mutant=row["mutant"],
        source_id=row["source_id"],
    )


def read_corpus(path: str | Path) -> Corpus:
    """Open and validate a corpus; every problem is a one-line :class:`CorpusError`."""
    path = Path(path)
    if not path.exists():
        raise CorpusError(f"corpus file {path} does not exist")
    if path.is_dir():
        raise CorpusError(f"corpus path {path} is a directory, expected a .parquet file")
    try:
        pf = pq.ParquetFile(path)
        schema = pf.schema_arrow
    except (pa.ArrowException, OSError) as exc:
        raise CorpusError(f"{path} is not a readable Parquet file ({first_line(exc)})") from None
    raw = (schema.metadata or {}).get(META_KEY)
    if raw is None:
        raise CorpusError(
            f"{path} is a Parquet file but not an ltl-datagen corpus (no {META_KEY.decode()!r} "
            "metadata); make one with `ltl-datagen make`"
        )
    try:
        meta = json.loads(raw)
    except json.JSONDecodeError:
        raise CorpusError(f"{path}: corpus metadata is not valid JSON") from None
    version = meta.get("schema_version") if isinstance(meta, dict) else None
    if version != SCHEMA_VERSION:
        raise CorpusError(
            f"{path} has corpus schema version {version!r}; this ltl-datagen reads version "
            f"{SCHEMA_VERSION}: regenerate it with `ltl-datagen make`"
        )
    for key in ("domain", "horizon", "params"):
        if key not in meta:
            raise CorpusError(f"{path}: corpus metadata lacks {key!r}")
    try:
        domain = get_domain(meta["domain"])
    except LtlDatagenError as exc:
        raise CorpusError(f"{path}: {exc}") from None
    horizon = meta["horizon"]
    if not isinstance(horizon, int) or isinstance(horizon, bool) or horizon < 1:
        raise CorpusError(f"{path}: corpus metadata horizon {horizon!r} is not a positive integer")
    if meta.get("propositions", list(domain.propositions)) != list(domain.propositions):
        raise CorpusError(
            f"{path}: corpus metadata propositions {meta['propositions']!r} are not those of the "
            f"{domain.name} domain ({', '.join(domain.propositions)})"
        )
    for f in SCHEMA:
        if f.name not in schema.names:
            raise CorpusError(f"{path}: column {f.name!r} is missing")
        if not schema.field(f.name).type.equals(f.type):
            raise CorpusError(
                f"{path}: column {f.name!r} has type {schema.field(f.name).type}, expected {f.type}"
            )
    try:
        table = pf.read(columns=SCHEMA.names)
    except (pa.ArrowException, OSError) as exc:
        raise CorpusError(f"{path} is corrupt: {first_line(exc)}") from None
    for name in SCHEMA.names:
        column = table.column(name)
        if column.null_count or (
            pa.types.is_list(column.type) and _values(column).null_count
        ):
            raise CorpusError(f"{path}: column {name!r} has missing values")
    _check_rows(table, domain, path)
    return Corpus(table, meta, path)


def _values(column: pa.ChunkedArray) -> pa.Array:
    """The flattened values of a list column (one array, whatever the chunking)."""
    return column.combine_chunks().flatten()


def _lengths(column: pa.ChunkedArray) -> np.ndarray:
    return pc.list_value_length(column.combine_chunks()).to_numpy().astype(np.int64)


def _parents(column: pa.ChunkedArray) -> np.ndarray:
    """Row of each flattened value of a list column."""
    return pc.list_parent_indices(column.combine_chunks()).to_numpy().astype(np.int64)


def _index_in(values: pa.Array, names: Sequence[str]) -> np.ndarray:
    """Position of each value in ``names``, -1 where it is not there."""
    found = pc.index_in(values, value_set=pa.array(list(names), pa.string()))
    return pc.fill_null(found, -1).to_numpy().astype(np.int64)


def _any_of(rows: np.ndarray, bad_values: np.ndarray, n: int) -> np.ndarray:
    """Per row, whether one of its flattened values (row of each in ``rows``) is bad."""
    out = np.zeros(n, dtype=bool)
    out[rows[bad_values]] = True
    return out


def _check_rows(table: pa.Table, domain: Domain, path: Path) -> None:
    """Check the values readers rely on, so that a damaged file is a CorpusError, not a crash.

    In numpy over whole columns (corpora can have 10^5 rows): unique ids; DFA tables of the right
    size with states in range, over the domain's propositions; exact counts that are decimal
    integers; trees whose pre-order child indices make one tree (every node but the root has
    exactly one parent, placed before it) with the labels' arities, no deeper than
    :data:`~ltl_datagen.formula.MAX_DEPTH`. A violation is a one-line :class:`CorpusError`
    naming the file, the column and the row.
    """
    n = table.num_rows
    if n == 0:
        return
    ids = table.column("id").to_numpy()

    def fail(column: str, bad: np.ndarray, what: Callable[[int], str]) -> None:
        if bad.any():
            row = int(np.argmax(bad))
            raise CorpusError(f"{path}: column {column!r}, row {row} (id {ids[row]}): {what(row)}")

    order = np.argsort(ids, kind="stable")
    dup = np.zeros(n, dtype=bool)
    dup[order[1:]] = ids[order[1:]] == ids[order[:-1]]
    fail("id", dup, lambda r: "this id is also used by an earlier row")

    # --- DFA
    states = table.column("dfa_states").to_numpy().astype(np.int64)
    fail("dfa_states", states < 1, lambda r: f"{states[r]} states; a DFA has at least one")
    props = table.column("dfa_props")
    index, owner = _index_in(_values(props), domain.propositions), _parents(props)
    unordered = np.zeros(len(index), dtype=bool)
    unordered[1:] = (owner[1:] == owner[:-1]) & (index[1:] <= index[:-1])
    fail(
        "dfa_props",
        _any_of(owner, (index < 0) | unordered, n),
        lambda r: f"{props[r].as_py()} are not distinct {domain.name} propositions in domain order",
    )
    width = np.left_shift(1, _lengths(props))
    table_len = _lengths(table.column("dfa_table"))
    fail(
        "dfa_table",
        table_len != states * width,
        lambda r: f"{table_len[r]} entries, expected dfa_states x 2^len(dfa_props) = "
        f"{states[r]} x {width[r]}",
    )
    succ = _values(table.column("dfa_table")).to_numpy().astype(np.int64)
    owner = _parents(table.column("dfa_table"))
    fail(
        "dfa_table",
        _any_of(owner, (succ < 0) | (succ >= states[owner]), n),
        lambda r: f"an entry is not a state in 0..{states[r] - 1}",
    )
    flags = _lengths(table.column("dfa_accepting"))
    fail("dfa_accepting", flags != states, lambda r: f"{flags[r]} flags for {states[r]} states")

    # --- counts
    count = table.column("accepted_count")
    digits = pc.match_substring_regex(count, r"^[0-9]+$").to_numpy(zero_copy_only=False)
    fail("accepted_count", ~digits, lambda r: f"{count[r].as_py()!r} is not a decimal integer")
    ratio = table.column("accept_ratio").to_numpy()
    fail("accept_ratio", ~((ratio >= 0) & (ratio <= 1)), lambda r: f"{ratio[r]} is not in [0, 1]")

    _check_trees(table, domain, fail)


def _check_trees(table: pa.Table, domain: Domain, fail: Callable[..., None]) -> None:
    """The tree part of :func:`_check_rows` (same ``fail``)."""
    n = table.num_rows
    size = _lengths(table.column("tree_ops"))
    for name in ("tree_left", "tree_right"):
        other = _lengths(table.column(name))
        fail(name, other != size, lambda r, o=other: f"{o[r]} entries for {size[r]} tree_ops")
    fail("tree_ops", size < 1, lambda r: "the tree is empty")
    elements = table.column("elements").to_numpy().astype(np.int64)
    fail("elements", elements != size, lambda r: f"{elements[r]}, but the tree has {size[r]} nodes")
    ops = table.column("tree_ops")
    labels, row = _values(ops), _parents(ops)
    op_index = _index_in(labels, OPERATORS)
    prop_index = _index_in(labels, domain.propositions)
    fail(
        "tree_ops",
        _any_of(row, (op_index < 0) & (prop_index < 0), n),
        lambda r: f"a label of {ops[r].as_py()} is neither an operator nor a {domain.name} "
        "proposition",
    )
    arity = np.where(op_index >= 0, np.array([ARITY[o] for o in OPERATORS])[op_index], 0)
    start = np.concatenate([[0], np.cumsum(size)[:-1]])
    pos = np.arange(len(labels)) - start[row]  # pre-order position of each node in its tree
    left = _values(table.column("tree_left")).to_numpy().astype(np.int64)
    right = _values(table.column("tree_right")).to_numpy().astype(np.int64)
    fail(
        "tree_left",
        _any_of(row, np.where(arity >= 1, left != pos + 1, left != -1), n),
        lambda r: "a left child is not the next node in pre-order (or -1 for a node without "
        "children)",
    )
    later = (right > pos + 1) & (right < size[row])
    fail(
        "tree_right",
        _any_of(row, np.where(arity == 2, ~later, right != -1), n),
        lambda r: "a right child is not a later node of the tree (or -1 for a node without a "
        "second operand)",
    )
    # One tree: n - 1 child links, to distinct nodes (children come after parents: no cycle).
    has_left, has_right = arity >= 1, arity == 2
    child = np.concatenate(
        [start[row][has_left] + left[has_left], start[row][has_right] + right[has_right]]
    )
    parent = np.concatenate([np.flatnonzero(has_left), np.flatnonzero(has_right)])
    links = np.bincount(row[parent], minlength=n)
    shared = np.bincount(child, minlength=len(labels)) > 1
    fail(
        "tree_right",
        _any_of(row, shared, n) | (links != size - 1),
        lambda r: "the child links do not make one tree (a node has no parent or two)",
    )
    # Depth of every node by pointer jumping (log2(depth) rounds), then each tree's height.
    up = np.arange(len(labels))
    up[child] = parent
    dist = (up != np.arange(len(labels))).astype(np.int64)
    while not np.array_equal(up[up], up):
        dist, up = dist + dist[up], up[up]
    height = np.maximum.reduceat(dist, start)
    depth = table.column("depth").to_numpy().astype(np.int64)
    fail(
        "depth",
        height > MAX_DEPTH,
        lambda r: f"the tree is {height[r]} levels deep; at most {MAX_DEPTH} are supported",
    )
    fail("depth", depth != height, lambda r: f"{depth[r]}, but the tree is {height[r]} deep")



def make_record(
    formula: Formula | str, split: str, domain: Domain, horizon: int, row_id: int, **extra: Any
) -> FormulaRecord:
    """Compile and count one formula into a corpus record (no hardness filtering)."""
    from .automaton import compile_formula, domain_propositions
    from .counting import acceptance_ratio, accepted_count
    from .formula import parse

    f = parse(formula, domain) if isinstance(formula, str) else formula.canonicalize()
    dfa = compile_formula(f, domain_propositions(f, domain))
    count = accepted_count(dfa, horizon, domain.k)
    return FormulaRecord(
        id=row_id,
        split=split,
        formula=f,
        dfa=dfa,
        accepted_count=count,
        accept_ratio=acceptance_ratio(count, horizon, domain.k),
        **extra,
    )


def write_formula_list(
    path: str | Path, splits: dict[str, Sequence[str]], domain: Domain, horizon: int = 15
) -> None:
    """Write a corpus of hand-picked formulas (tests, examples): no filtering, no pairs."""
    records = []
    for split, formulas in splits.items():
        for text in formulas:
            records.append(make_record(text, split, domain, horizon, len(records)))
    try:
        write_corpus(path, records, domain, horizon, params={"source": "formula list"}, stats={})
    except OSError as exc:
        raise LtlDatagenError(f"cannot write {path}: {exc.strerror or exc}") from None


#: Splits whose formulas a training mix may never contain (by formula or operator skeleton).
_HELD_OUT = ("test-1-10", "test-11-15", "test-16-20")


def with_extra_training(main: Corpus, extra: Corpus) -> tuple[Corpus, dict[str, int]]:
    """``main`` with the train split of ``extra`` added to its train split, in memory.

    What it is for: training on formulas the hardness filter rejects (formulas a constant sequence
    satisfies, high acceptance ratios) while every test split stays ``main``'s. An extra formula
    is dropped if it is already in ``main``'s train split, or if its formula or its operator
    skeleton is in one of ``main``'s out-of-distribution test splits (the disjointness the
    generator guarantees). Extra rows get ids after ``main``'s and keep their diversity pairs only
    as numbers past ``main``'s. Returns the corpus and counts (``added``, ``dropped_in_train``,
    ``dropped_held_out``). Raises :class:`CorpusError` if the domains or horizons differ.
    """
    if extra.domain.name != main.domain.name or extra.horizon != main.horizon:
        raise CorpusError(
            f"training mix {extra.path}: a {extra.domain.name} corpus at horizon {extra.horizon}, "
            f"but {main.path} is {main.domain.name} at horizon {main.horizon}"
        )
    held_formulas, held_skeletons = set(), set()
    splits = np.asarray(main.column("split"), dtype=object)
    formulas = np.asarray(main.column("formula"), dtype=object)
    skeletons = np.asarray(main.column("skeleton"), dtype=object)
    held = np.isin(splits, _HELD_OUT)
    held_formulas.update(formulas[held].tolist())
    held_skeletons.update(skeletons[held].tolist())
    in_train = set(formulas[splits == "train"].tolist())
    rows = extra.table.take(extra.split_indices("train"))
    keep, counts = [], {"added": 0, "dropped_in_train": 0, "dropped_held_out": 0}
    for i, (f, sk) in enumerate(zip(rows.column("formula").to_pylist(),
                                    rows.column("skeleton").to_pylist(), strict=True)):
        if f in in_train:
            counts["dropped_in_train"] += 1
        elif f in held_formulas or sk in held_skeletons:
            counts["dropped_held_out"] += 1
        else:
            keep.append(i)
            in_train.add(f)
    rows = rows.take(keep)
    counts["added"] = rows.num_rows
    offset = int(np.max(np.asarray(main.table.column("id")), initial=-1)) + 1
    pair_offset = int(np.max(np.asarray(main.table.column("pair_id")), initial=-1)) + 1
    ids = pa.array(np.asarray(rows.column("id")) + offset, pa.int64())
    pairs = np.asarray(rows.column("pair_id"))
    pairs = pa.array(np.where(pairs >= 0, pairs + pair_offset, -1), pa.int64())
    rows = rows.set_column(rows.schema.get_field_index("id"), "id", ids)
    rows = rows.set_column(rows.schema.get_field_index("pair_id"), "pair_id", pairs)
    table = pa.concat_tables([main.table, rows.cast(main.table.schema)])
    meta = {**main.meta, "training_mix": {"path": str(extra.path), **counts}}
    return Corpus(table, meta, main.path), counts
