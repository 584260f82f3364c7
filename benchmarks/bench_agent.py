"""Training throughput of the compositional agent: batched tree vs per-node reference.

Prints ONE JSON line. For each domain it measures full A2C updates (env steps, forward, backward
through the 15-step rollout, RMSprop) of the structured model ("ours") with the batched tree
network (one GRU call per tree level and kind) for every batch size in ``--num-envs`` and thread
count in ``--threads``, and the same model (same weights and modules) evaluated per formula and
per node (the straightforward implementation, one thread), and reports env steps/s of each, the
ratio to the reference, and whether the issue's targets (Symbol 20,000, Craft 5,000 env steps/s
at a batch of at least 256 envs) are met. Also reported once, at the first batch size: the
``tree_batching="level"`` variant (one batched matmul per level over all kinds).

    python benchmarks/bench_agent.py [--symbol CORPUS] [--craft CORPUS]
        [--num-envs 256,1024,2048,4096] [--threads 1,2]

Without corpora it generates small ones with ltl-datagen into a temporary directory.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from ltl_agent.config import A2CConfig
from ltl_agent.envs import make_env
from ltl_agent.models import EnvSpec, TreeAgent, build_agent
from ltl_agent.train import rollout_and_loss
from ltl_agent.tree import ReferenceTree
from ltl_datagen import read_corpus


class ReferenceAgent(TreeAgent):
    """The same modules as a TreeAgent, run one node of one formula at a time."""

    def core(self, obs, feats, state, start):
        return ReferenceTree(self.tree).step(
            feats, obs["formula_kinds"], obs["formula_children"], obs["formula_mask"], state, start
        )


def throughput(agent, env, config, updates: int, warmup: int = 1) -> float:
    opt = torch.optim.RMSprop(agent.parameters(), lr=config.lr, alpha=0.99, eps=1e-5)
    steps, elapsed = 0, 0.0
    for u in range(warmup + updates):
        t0 = time.perf_counter()
        loss, _ = rollout_and_loss(agent, env, config, reset_seed=1000 + u * env.num_envs)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)
        opt.step()
        if u >= warmup:
            elapsed += time.perf_counter() - t0
            steps += env.num_envs * config.rollout_steps
    return steps / elapsed


TARGETS = {"symbol": 20_000, "craft": 5_000}


def bench_domain(
    domain: str, corpus_path: Path, sizes: list[int], threads: list[int], updates: int,
    ref_envs: int,
) -> dict:
    corpus = read_corpus(corpus_path)
    elements = np.asarray(corpus.column("elements"))[corpus.split_indices("train")]
    out: dict = {
        "corpus": str(corpus_path), "train_formulas": len(elements),
        "mean_elements": round(float(elements.mean()), 2),
    }
    runs = []
    agent = None
    for num_envs in sizes:
        config = A2CConfig(num_envs=num_envs).validate()
        env = make_env(corpus, "train", num_envs, seed=0)
        spec = EnvSpec.from_env(env)
        config = config.resolved(spec.domain)
        torch.manual_seed(0)
        agent = build_agent(spec, config)
        out["layers"] = config.layers
        for n_threads in threads:
            torch.set_num_threads(n_threads)
            if num_envs == sizes[0] and n_threads == threads[0]:
                agent.tree.fused = True
                out["level_variant"] = {
                    "num_envs": num_envs, "threads": n_threads,
                    "steps_per_s": round(throughput(agent, env, config, updates)),
                }
                agent.tree.fused = False
            sps = throughput(agent, env, config, updates)
            runs.append({"num_envs": num_envs, "threads": n_threads, "steps_per_s": round(sps)})
    torch.set_num_threads(1)
    ref_config = A2CConfig(num_envs=ref_envs).validate().resolved(domain)
    ref_env = make_env(corpus, "train", ref_envs, seed=0)
    ref = ReferenceAgent(EnvSpec.from_env(ref_env), ref_config)
    ref.load_state_dict(agent.state_dict())
    reference = throughput(ref, ref_env, ref_config, updates=1, warmup=0)
    for r in runs:
        r["speedup"] = round(r["steps_per_s"] / reference, 1)
    best = max(runs, key=lambda r: r["steps_per_s"])
    out.update(
        runs=runs, reference_envs=ref_envs, reference_threads=1,
        reference_steps_per_s=round(reference, 1), best=best, target=TARGETS[domain],
        target_met=best["steps_per_s"] >= TARGETS[domain] and best["num_envs"] >= 256,
    )
    return out


def make_corpus(domain: str, out: Path) -> Path:
    path = out / f"{domain}.parquet"
    subprocess.run(
        ["ltl-datagen", "make", "--domain", domain, "--n", "200", "--n-test", "0", "-o",
         str(path), "--seed", "0"],
        check=True, capture_output=True,
    )
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--symbol", type=Path)
    ap.add_argument("--craft", type=Path)
    ap.add_argument("--num-envs", default="256,1024,2048,4096", help="comma-separated sizes")
    ap.add_argument("--updates", type=int, default=8)
    ap.add_argument("--reference-envs", type=int, default=16)
    ap.add_argument("--threads", default="1,2", help="comma-separated torch thread counts")
    ap.add_argument("--domains", default="symbol,craft")
    args = ap.parse_args()
    sizes = [int(x) for x in args.num_envs.split(",")]
    threads = [int(x) for x in args.threads.split(",")]
    torch.set_flush_denormal(True)
    out = {"benchmark": "ltl-agent training throughput", "cpus": os.cpu_count(),
           "torch": torch.__version__, "python": platform.python_version()}
    with tempfile.TemporaryDirectory() as tmp:
        for domain in args.domains.split(","):
            path = getattr(args, domain) or make_corpus(domain, Path(tmp))
            out[domain] = bench_domain(
                domain, path, sizes, threads, args.updates, args.reference_envs
            )
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
