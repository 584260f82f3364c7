"""Time to open and validate a large corpus with ``read_corpus`` (schema plus every row's values).

Prints ONE JSON line. The corpus is a small generated-looking one repeated to ``--rows`` rows with
fresh ids, so every check (ids, DFA tables, counts, tree arrays) runs over all of them; the
figure is the best of ``--repeats`` reads, against the target of 5 s for 120,000 rows (a per-row
Python loop over the checks would take minutes).

    python benchmarks/bench_corpus.py [--rows 120000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ltl_datagen.corpus import read_corpus, write_formula_list
from ltl_datagen.domains import SYMBOL

FORMULAS = {"train": ["G(a -> X b) & F c", "(a U b) & G !d", "F(a & X(b & X c))"]}
TARGET_S = 5.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=120_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        small, big = Path(tmp) / "small.parquet", Path(tmp) / "big.parquet"
        write_formula_list(small, FORMULAS, SYMBOL)
        table = pq.read_table(small)
        reps = -(-args.rows // table.num_rows)
        table = pa.concat_tables([table] * reps).slice(0, args.rows)
        table = table.set_column(0, "id", pa.array(range(table.num_rows), pa.int64()))
        pq.write_table(table, big)  # keeps the ltl_datagen metadata of the small corpus
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            n = len(read_corpus(big))
            times.append(time.perf_counter() - start)
    best = min(times)
    print(json.dumps({
        "benchmark": "read_corpus validation", "rows": n, "best_s": round(best, 3),
        "all_s": [round(t, 3) for t in times], "rows_per_s": round(n / best),
        "target_s": TARGET_S, "target_met": n >= 120_000 and best <= TARGET_S,
    }))


if __name__ == "__main__":
    main()
