"""Training throughput of the compositional agent: batched tree vs per-node reference.

Prints ONE JSON line. For each domain it measures full A2C updates (env steps, forward, backward
through the 15-step rollout, RMSprop) of the structured model ("ours") with the batched tree
network (one GRU call per tree level and kind; also reported: one batched matmul per level over
all kinds), and the same model (same weights and modules) evaluated per formula and per node (the
straightforward implementation), and reports env steps/s of both and their ratio.

    python benchmarks/bench_agent.py [--symbol CORPUS] [--craft CORPUS] [--num-envs 256]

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


def bench_domain(corpus_path: Path, num_envs: int, updates: int, ref_envs: int) -> dict:
    corpus = read_corpus(corpus_path)
    config = A2CConfig(num_envs=num_envs).validate()
    env = make_env(corpus, "train", num_envs, seed=0)
    spec = EnvSpec.from_env(env)
    config = config.resolved(spec.domain)
    torch.manual_seed(0)
    agent = build_agent(spec, config)
    agent.tree.fused = True
    per_level = throughput(agent, env, config, updates)
    agent.tree.fused = False
    batched = throughput(agent, env, config, updates)
    ref = ReferenceAgent(spec, config)
    ref.load_state_dict(agent.state_dict())
    ref_env = make_env(corpus, "train", ref_envs, seed=0)
    reference = throughput(ref, ref_env, config, updates=1, warmup=0)
    elements = np.asarray(corpus.column("elements"))[corpus.split_indices("train")]
    return {
        "corpus": str(corpus_path), "train_formulas": len(elements),
        "mean_elements": round(float(elements.mean()), 2), "num_envs": num_envs,
        "layers": config.layers, "batched_steps_per_s": round(batched),
        "batched_per_level_steps_per_s": round(per_level),
        "reference_envs": ref_envs, "reference_steps_per_s": round(reference, 1),
        "speedup": round(batched / reference, 1),
    }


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
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--updates", type=int, default=5)
    ap.add_argument("--reference-envs", type=int, default=16)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--domains", default="symbol,craft")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.set_flush_denormal(True)
    out = {"benchmark": "ltl-agent training throughput", "threads": args.threads,
           "cpus": os.cpu_count(), "torch": torch.__version__, "python": platform.python_version()}
    with tempfile.TemporaryDirectory() as tmp:
        for domain in args.domains.split(","):
            path = getattr(args, domain) or make_corpus(domain, Path(tmp))
            out[domain] = bench_domain(path, args.num_envs, args.updates, args.reference_envs)
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
