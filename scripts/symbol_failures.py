"""Where a Symbol run's test formulas are lost: success by formula construct, split by split.

    ltl-agent eval RUN corpora/symbol.parquet --split test-in --split test-1-10 \\
        --per-formula episodes.csv
    python scripts/symbol_failures.py corpora/symbol.parquet episodes.csv [--train-sample 2000]

For each evaluated split (and, for scale, a sample of the train split, which has no episodes)
it prints, per construct, how many formulas have it and the run's success on them:

* ``last-only``: a subformula that can hold only at the last position of a trace (``G !c & X c``:
  X is weak, so it holds at the end and nowhere else), found with Spot as ``phi & X[!] 1`` being
  unsatisfiable; executing such a formula means acting at the right step;
* ``near-end``: one that can hold only in the last three positions, but not only in the last
  (``G !e & X X e``; ``phi & X[!] X[!] X[!] 1`` unsatisfiable);
* ``unsat`` / ``valid``: a subformula that no trace / every trace satisfies;
* ``U``, ``|``, ``&``, ``X``, ``F``, ``G``: the operator occurs.

Why a script and not a statistic of ``ltl-datagen stats``: the classification costs a few Spot
calls per subformula (about a minute for 3,000 formulas), too slow for every ``stats``.
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
from collections import Counter

import spot

from ltl_datagen import read_corpus
from ltl_datagen.formula import Formula

OPERATORS = ("U", "|", "&", "X", "F", "G")


@functools.cache
def subformula_kind(text: str) -> str:
    """``unsat``, ``valid``, ``last-only``, ``near-end`` or ``ok`` for one subformula (LTLf,
    Spot)."""

    def empty(t: str) -> bool:
        return spot.translate(spot.from_ltlf(spot.formula(t)), "small").is_empty()

    if empty(text):
        return "unsat"
    if empty(f"!({text})"):
        return "valid"
    if empty(f"({text}) & X[!] 1"):
        return "last-only"
    if empty(f"({text}) & X[!] X[!] X[!] 1"):
        return "near-end"
    return "ok"


def constructs(f: Formula) -> set[str]:
    kinds = {subformula_kind(str(n)) for n in f.walk() if not n.is_ap} - {"ok"}
    return kinds | {n.op for n in f.walk() if n.op in OPERATORS}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("corpus")
    ap.add_argument("episodes", help="ltl-agent eval --per-formula CSV")
    ap.add_argument("--train-sample", type=int, default=2000,
                    help="train formulas classified for scale (0: none)")
    args = ap.parse_args()
    corpus = read_corpus(args.corpus)
    success: dict[str, dict[int, list[bool]]] = {}
    with open(args.episodes, newline="") as fh:
        for row in csv.DictReader(fh):
            ok = row["success"] in ("1", "True", "true")
            success.setdefault(row["split"], {}).setdefault(int(row["formula_id"]), []).append(ok)
    splits = list(success)
    if args.train_sample and "train" not in success:
        splits.append("train")
    report = {}
    for split in splits:
        records = list(corpus.records(split))
        if split not in success:
            records = records[: args.train_sample]
        n, wins = Counter(), Counter()
        for r in records:
            runs = success.get(split, {}).get(r.id)
            if split in success and runs is None:
                continue
            for c in constructs(r.formula) | {"all"}:
                n[c] += 1
                if runs:
                    wins[c] += sum(runs) / len(runs)
        report[split] = {
            c: {"formulas": n[c], **({"success": round(wins[c] / n[c], 3)}
                                     if split in success else {})}
            for c in sorted(n, key=lambda c: (c != "all", -n[c]))
        }
        cells = ", ".join(
            f"{c} {v['formulas']}" + (f" ({v['success']:.3f})" if "success" in v else "")
            for c, v in report[split].items()
        )
        print(f"{split}: {cells}")
    print(json.dumps(report))


if __name__ == "__main__":
    main()
