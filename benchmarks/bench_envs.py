"""Throughput of the batched Symbol and Craft envs vs a per-environment Python loop.

Prints ONE JSON line. Each figure is env steps per second on one core (the batched env and a loop
over single envs of the same formulas, measured in the same run, with their ratio). Craft is
measured cold (map pools and exact planning for every formula built during the timed run, i.e.
amortised; in a fresh DFA and pool cache) and warm (pools already built); ``pool_build_cached_s``
is what a second process (a ``--resume``) spends on the same pools, read from the disk cache.

    python benchmarks/bench_envs.py [--envs 1024] [--seconds 3]
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from ltl_datagen.corpus import write_formula_list
from ltl_datagen.domains import CRAFT, SYMBOL
from ltl_envs import CraftEnv, CraftVectorEnv, SymbolEnv, SymbolVectorEnv

SYMBOL_FORMULAS = [
    f"F ({p} & X {q})" for p, q in itertools.permutations("abcde", 2)
] + [f"({p} U {q}) & G !{r}" for p, q, r in itertools.permutations("abcde", 3)][:30]


def craft_formulas() -> list[str]:
    props = CRAFT.propositions
    out = []
    for p, q in itertools.permutations(props, 2):
        out += [f"F ({p} & F {q})", f"G !{p} & F {q}"]
    return out[:120]


def rate_vector(env, make_actions, seconds: float) -> float:
    env.reset(seed=0)
    batches = [make_actions() for _ in range(64)]
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in batches[:16]:
            env.step(a)
        steps += 16 * env.num_envs
    return steps / (time.perf_counter() - t0)


def rate_loop(envs, sample, seconds: float) -> float:
    for i, e in enumerate(envs):
        e.reset(seed=i)
    rng = np.random.default_rng(0)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for e in envs:
            _, _, term, trunc, _ = e.step(sample(rng))
            if term or trunc:
                e.reset()
        steps += len(envs)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--craft-cold-steps", type=int, default=3_000_000)
    args = ap.parse_args()
    n, sec = args.envs, args.seconds
    out: dict[str, object] = {"num_envs": n}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["LTL_DFA_CACHE"] = os.path.join(tmp, "cache")  # cold means cold
        sym = os.path.join(tmp, "symbol.parquet")
        write_formula_list(sym, {"train": SYMBOL_FORMULAS}, SYMBOL)
        craft = os.path.join(tmp, "craft.parquet")
        write_formula_list(craft, {"train": craft_formulas()}, CRAFT)
        rng = np.random.default_rng(0)

        venv = SymbolVectorEnv(sym, "train", n, seed=0)
        vec = rate_vector(venv, lambda: rng.integers(0, 2, (n, 5), dtype=np.int8), sec)
        loop_envs = [SymbolEnv(sym, "train") for _ in range(min(n, 64))]
        loop = rate_loop(loop_envs, lambda r: r.integers(0, 2, 5, dtype=np.int8), sec / 2)
        out["symbol"] = {"formulas": len(SYMBOL_FORMULAS), "vector_steps_per_s": round(vec),
                         "python_loop_steps_per_s": round(loop), "ratio": round(vec / loop, 1)}

        # Cold: a fresh env runs --craft-cold-steps steps; construction, every formula's map pool
        # (exact planning over candidate maps, built on first draw) and all resets are inside.
        acts = [rng.integers(0, 5, n) for _ in range(16)]
        cold_t0 = time.perf_counter()
        cenv = CraftVectorEnv(craft, "train", n, seed=0)
        cenv.reset(seed=0)
        planning_s = time.perf_counter() - cold_t0
        steps = 0
        while steps < args.craft_cold_steps:
            for a in acts:
                cenv.step(a)
            steps += 16 * n
        cold_s = time.perf_counter() - cold_t0
        cold = steps / cold_s
        searches = cenv.maps.searches
        t0 = time.perf_counter()
        again = CraftVectorEnv(craft, "train", n, seed=0)
        again._ensure_pools(np.arange(again.num_formulas))  # what the first resets would build
        cached_s = time.perf_counter() - t0
        assert again.maps.searches == 0, "the pools were searched again"
        warm = rate_vector(cenv, lambda: rng.integers(0, 5, n), sec)
        loop_envs = [CraftEnv(craft, "train") for _ in range(min(n, 64))]
        for e in loop_envs:  # share the already built pools (same map_seed): a fair warm loop
            e.vector.maps = cenv.maps
        closs = rate_loop(loop_envs, lambda r: int(r.integers(0, 5)), sec / 2)
        out["craft"] = {
            "formulas": cenv.num_formulas, "unsolvable_formulas": len(cenv.unsolvable),
            "pool_build_s": round(planning_s, 2),
            "pool_build_cached_s": round(cached_s, 3), "cold_steps": steps,
            "cold_steps_per_s_incl_planning": round(cold), "cold_seconds": round(cold_s, 2),
            "planner_searches": searches, "world_graphs": len(cenv.maps._graphs),
            "vector_steps_per_s": round(warm), "python_loop_steps_per_s": round(closs),
            "ratio": round(warm / closs, 1),
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
