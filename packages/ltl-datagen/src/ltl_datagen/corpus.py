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
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .automaton import DFA
from .domains import Domain, get_domain
from .errors import CorpusError, LtlDatagenError
from .files import atomic_write
from .formula import ARITY, Formula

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
        """Row positions of a split, with a clear error for an unknown split."""
        splits = np.asarray(self.table.column("split").to_pylist(), dtype=object)
        idx = np.flatnonzero(splits == split)
        if idx.size == 0:
            raise CorpusError(
                f"corpus {self.path or ''} has no split {split!r}; it has: {', '.join(self.splits)}"
            )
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


def record_from_row(row: dict[str, Any]) -> FormulaRecord:
    props = tuple(row["dfa_props"])
    table = np.asarray(row["dfa_table"], dtype=np.int32).reshape(row["dfa_states"], 1 << len(props))
    dfa = DFA(props, table, np.asarray(row["dfa_accepting"], dtype=bool))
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
        raise CorpusError(f"{path} is not a readable Parquet file ({_first_line(exc)})") from None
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
        get_domain(meta["domain"])
    except LtlDatagenError as exc:
        raise CorpusError(f"{path}: {exc}") from None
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
        raise CorpusError(f"{path} is corrupt: {_first_line(exc)}") from None
    for name in SCHEMA.names:
        if table.column(name).null_count:
            raise CorpusError(f"{path}: column {name!r} has missing values")
    return Corpus(table, meta, path)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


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
    write_corpus(path, records, domain, horizon, params={"source": "formula list"}, stats={})
