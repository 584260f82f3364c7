"""Craft success by the length of the exact planner's shortest plan, per split.

    ltl-agent eval RUN corpora/craft.parquet --seeds 0 --per-formula episodes.csv
    python scripts/craft_by_plan_length.py episodes.csv

Prints a markdown table: for each split, the agent's success on the episodes whose map the
planner solves in 1-2, 3-4, 5-6 and 7 or more steps (successes / episodes). Why: a split's success
mixes short errands with long ones; this says which ones the agent has learnt.

Where the file has the ``violation`` and ``length`` columns (written by ``ltl-agent eval`` since
2026-12-24), a second table says how the failures of each bucket end: a violation within the
first 3 steps, a later violation, or a time-out (the horizon reached without acceptance). Why:
an early fatal move and a plan too slow to finish are different faults.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

BUCKETS = ((1, 2), (3, 4), (5, 6), (7, None))


def bucket(shortest: int) -> str | None:
    for lo, hi in BUCKETS:
        if shortest >= lo and (hi is None or shortest <= hi):
            return f"{lo}-{hi}" if hi is not None else f"{lo}+"
    return None  # -1: no plan on this map (the episode cannot succeed)


#: A violation at or before this step counts as early in the failures table.
EARLY = 3


def table(path: Path) -> str:
    counts: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0])
    # failures per (split, bucket): early violations, later violations, time-outs
    ends: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0, 0])
    splits: dict[str, None] = {}
    with_ends = False
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            with_ends = {"violation", "length"} <= set(reader.fieldnames or ())
            for row in reader:
                splits[row["split"]] = None
                b = bucket(int(row["shortest"]))
                if b is None:
                    continue
                won = int(row["success"])
                counts[row["split"], b][0] += won
                counts[row["split"], b][1] += 1
                if with_ends and not won:
                    if int(row["violation"]):
                        ends[row["split"], b][0 if int(row["length"]) <= EARLY else 1] += 1
                    else:
                        ends[row["split"], b][2] += 1
    except (KeyError, ValueError) as e:
        raise SystemExit(
            f"{path}: not an `ltl-agent eval --per-formula` file of a Craft run ({e})"
        ) from None
    names = [bucket(lo) for lo, _ in BUCKETS]
    head = "| split | " + " | ".join(f"plan {n} steps" for n in names) + " |"
    rule = "|---|" + "---|" * len(names)
    lines = [head, rule]
    for split in splits:
        cells = []
        for n in names:
            k, total = counts[split, n]
            cells.append(f"{k / total:.2f} ({k}/{total})" if total else "")
        lines.append(f"| {split} | " + " | ".join(cells) + " |")
    if with_ends:
        lines += ["", f"Failures: violations in steps 1-{EARLY} / later violations / time-outs",
                  "", head, rule]
        for split in splits:
            cells = [" / ".join(map(str, ends[split, n])) if counts[split, n][1] else ""
                     for n in names]
            lines.append(f"| {split} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("episodes", type=Path, help="ltl-agent eval --per-formula output")
    args = parser.parse_args(argv)
    if not args.episodes.is_file():
        raise SystemExit(f"{args.episodes} does not exist")
    sys.stdout.write(table(args.episodes))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
