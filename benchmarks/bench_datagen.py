"""Benchmark: `ltl-datagen make` at the issue's scale, printed as one JSON line.

Usage: python benchmarks/bench_datagen.py [--n 10000] [--n-test 1000] [--jobs -1] [--domain symbol]
       [--blind-cap auto|none|SHARE] [--keep corpus.parquet]

The options are ``ltl-datagen make``'s defaults (blind cap per domain, the Craft solvability check
of ltl-envs when installed), so the figures are those of the command a user types.

Measures wall time, formulas per second, candidates and Spot calls per accepted formula, where the
CPU time goes (summed over workers), and the peak resident memory of the whole process tree
(sampled every 0.2 s with psutil).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shutil
import tempfile
import threading
import time
from pathlib import Path

import psutil

from ltl_datagen.config import DEFAULT_BLIND_CAP, GenerationConfig
from ltl_datagen.generate import find_solvability, make_corpus


def _tree_rss() -> int:
    me = psutil.Process()
    total = me.memory_info().rss
    for child in me.children(recursive=True):
        with contextlib.suppress(psutil.Error):
            total += child.memory_info().rss
    return total


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--n-test", type=int, default=1_000)
    ap.add_argument("--jobs", type=int, default=-1)
    ap.add_argument("--domain", default="symbol")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--blind-cap", default="auto")
    ap.add_argument("--keep", type=Path, default=None, help="Also keep the corpus at this path.")
    args = ap.parse_args()

    peak = [0]
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], _tree_rss())
            time.sleep(0.2)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    # "auto" is the domain's default, which is None (no cap) for Craft
    if args.blind_cap == "auto":
        cap = DEFAULT_BLIND_CAP[args.domain]
    else:
        cap = None if args.blind_cap == "none" else float(args.blind_cap)
    cfg = GenerationConfig(
        domain=args.domain, n_train=args.n, n_test=args.n_test, seed=args.seed,
        blind_cap=cap,
        solvability=find_solvability(args.domain) if args.domain == "craft" else None,
    )
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        out = Path(tmp) / "bench.parquet"
        stats = make_corpus(cfg, out, jobs=args.jobs)
        wall = time.perf_counter() - start
        if args.keep is not None:
            shutil.copyfile(out, args.keep)
    done.set()
    sampler.join()
    splits = stats["splits"]
    formulas = sum(s["formulas"] for s in splits.values())
    cpu: dict[str, float] = {}
    candidates = spot = 0
    for s in splits.values():
        candidates += s["counters"].get("candidates", 0)
        spot += s["counters"].get("spot_calls", 0)
        for k, v in s["cpu_s"].items():
            cpu[k] = round(cpu.get(k, 0.0) + v, 2)
    print(json.dumps({
        "benchmark": "ltl-datagen make",
        "domain": args.domain, "n_train": args.n, "n_test": args.n_test, "jobs": stats["jobs"],
        "blind_cap": cfg.blind_cap,
        "wall_s": round(wall, 1),
        "generated_formulas": formulas,
        "formulas_per_s": round(formulas / wall, 1),
        "formulas_per_cpu_minute": round(60 * formulas / max(cpu.get("total_s", 1e-9), 1e-9), 1),
        "candidates_per_formula": round(candidates / formulas, 1),
        "spot_calls_per_formula": round(spot / formulas, 2),
        "cpu_s_by_phase": cpu,
        "peak_rss_mb": round(peak[0] / 2**20, 1),
        "per_split": {k: {"formulas": v["formulas"], "wall_s": v["wall_s"],
                          "spot_calls_per_formula": v["spot_calls_per_formula"]}
                      for k, v in splits.items()},
        "blind_bound": {k: v["share"] for k, v in stats["blind"].items() if k != "cap"},
    }))


if __name__ == "__main__":
    main()
