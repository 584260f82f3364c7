"""Training throughput of the compositional agent, and how far it is from this machine's limit.

Prints ONE JSON line. For each domain and each batch size in ``--num-envs`` and thread count in
``--threads`` it measures full A2C updates (env steps, forward, backward through the 15-step
rollout, RMSprop) of the structured model ("ours") with both tree implementations in the same
process, alternating: ``fused`` and ``kind`` (one GRU call per (level, kind) group; the default
``auto`` runs a step fused below ``ltl_agent.tree.AUTO_KIND_NODES`` live nodes and by kind from
there), and reports per cell:

* ``flops_per_env_step``: the matrix-product FLOPs of one env step, forward and backward, counted
  by ``torch.utils.flop_counter`` on a real update of the ``kind`` implementation, whose products
  are exactly the network's (one per sub-network layer and group; the fused one also multiplies
  some zero blocks, which are not counted);
* ``gemm_gflops``: the rate this machine reaches on exactly those products (every matrix product
  of that update, replayed alone on fresh tensors of the same shapes and strides, at the cell's
  thread count), and ``limit_steps_per_s`` = what the update would reach if it did nothing but
  those products at that rate;
* ``fraction_of_limit`` (fused / limit) and ``ratio_to_kind`` (fused / kind): the two figures that
  count (``kind_fraction_of_limit``: kind / limit, what ``auto`` reaches on large steps).

Every formula's automaton (and, Craft, its pool of solvable maps) is built before timing
(``env.precompute()``, its time reported as ``env_precompute_s``), as a long training run has them
after its first thousands of episodes: without it a Craft cell of a few updates timed mostly the
loading of automata and map pools (about half of the update time at 256 envs).

The per-node reference (the same weights evaluated per formula and node, one thread) is measured
once per domain, and the issue's targets (Symbol 60,000, Craft 15,000 env steps/s at a batch of at
most 4,096 envs) are checked.

    python benchmarks/bench_agent.py [--symbol CORPUS] [--craft CORPUS]
        [--num-envs 256,1024,2048,4096] [--threads 1,2] [--default-malloc]

Like training, it makes glibc keep freed memory for reuse (``retain_freed_memory``);
``--default-malloc`` measures without that.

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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_map_only
from torch.utils.flop_counter import FlopCounterMode, flop_registry

from ltl_agent.config import A2CConfig, retain_freed_memory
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


def one_update(agent, env, config, opt, u: int) -> None:
    loss, _ = rollout_and_loss(agent, env, config, reset_seed=1000 + u * env.num_envs)
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)
    opt.step()


def throughput(agent, env, config, updates: int, warmup: int = 1) -> float:
    opt = torch.optim.RMSprop(agent.parameters(), lr=config.lr, alpha=0.99, eps=1e-5)
    steps, elapsed = 0, 0.0
    for u in range(warmup + updates):
        t0 = time.perf_counter()
        one_update(agent, env, config, opt, u)
        if u >= warmup:
            elapsed += time.perf_counter() - t0
            steps += env.num_envs * config.rollout_steps
    return steps / elapsed


@dataclass(frozen=True)
class TensorMeta:
    shape: tuple[int, ...]
    stride: tuple[int, ...]


class ProductRecorder(TorchDispatchMode):
    """Records every matrix product / convolution (the ops FLOPs are counted for) of a run."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if func.overloadpacket in flop_registry:
            meta = tree_map_only(
                torch.Tensor, lambda t: TensorMeta(tuple(t.shape), tuple(t.stride())),
                (args, kwargs),
            )
            self.calls.append((func, meta))
        return func(*args, **kwargs)


def replay_seconds(calls: list) -> float:
    """Time the recorded products alone, on fresh tensors of the same shapes and strides."""

    def fresh(m: TensorMeta) -> torch.Tensor:
        return torch.empty_strided(m.shape, m.stride).normal_()

    prepared = [(func, *tree_map_only(TensorMeta, fresh, meta)) for func, meta in calls]
    best = float("inf")
    with torch.no_grad():
        for _ in range(3):
            t0 = time.perf_counter()
            for func, args, kwargs in prepared:
                func(*args, **kwargs)
            best = min(best, time.perf_counter() - t0)
    return best


def gemm_limit(agent, env, config) -> dict:
    """FLOPs of one update's products (kind implementation) and the time they alone take here."""
    opt = torch.optim.RMSprop(agent.parameters(), lr=config.lr, alpha=0.99, eps=1e-5)
    batching = agent.tree.batching
    agent.tree.batching = "kind"
    counter, recorder = FlopCounterMode(display=False), ProductRecorder()
    with counter, recorder:
        one_update(agent, env, config, opt, 10_000)
    agent.tree.batching = batching
    steps = env.num_envs * config.rollout_steps
    flops = counter.get_total_flops()
    seconds = replay_seconds(recorder.calls)
    return {
        "flops_per_env_step": round(flops / steps), "gemm_gflops": round(flops / seconds / 1e9, 1),
        "limit_steps_per_s": round(steps / seconds), "products_per_update": len(recorder.calls),
    }


TARGETS = {"symbol": 60_000, "craft": 15_000}


def bench_domain(
    domain: str, corpus_path: Path, sizes: list[int], threads: list[int], updates: int,
    ref_envs: int, repeats: int,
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
        t0 = time.perf_counter()
        env.precompute()  # time steady-state updates, not each formula's first automaton/pool
        out.setdefault("env_precompute_s", round(time.perf_counter() - t0, 2))
        spec = EnvSpec.from_env(env)
        config = config.resolved(spec.domain)
        torch.manual_seed(0)
        agent = build_agent(spec, config)
        out["layers"] = config.layers
        for n_threads in threads:
            torch.set_num_threads(n_threads)
            cell = {"num_envs": num_envs, "threads": n_threads, **gemm_limit(agent, env, config)}
            best = {"fused": 0.0, "kind": 0.0}
            for _ in range(repeats):  # alternate, so drift of a shared machine hits both alike
                for batching in best:
                    agent.tree.batching = batching
                    best[batching] = max(best[batching], throughput(agent, env, config, updates))
            agent.tree.batching = "auto"
            limit = cell["limit_steps_per_s"]
            cell.update(
                steps_per_s=round(best["fused"]), kind_steps_per_s=round(best["kind"]),
                ratio_to_kind=round(best["fused"] / best["kind"], 2),
                fraction_of_limit=round(best["fused"] / limit, 3),
                kind_fraction_of_limit=round(best["kind"] / limit, 3),
            )
            runs.append(cell)
    torch.set_num_threads(1)
    ref_config = A2CConfig(num_envs=ref_envs).validate().resolved(domain)
    ref_env = make_env(corpus, "train", ref_envs, seed=0)
    ref_env.precompute()
    ref = ReferenceAgent(EnvSpec.from_env(ref_env), ref_config)
    ref.load_state_dict(agent.state_dict())
    reference = throughput(ref, ref_env, ref_config, updates=1, warmup=0)
    for r in runs:
        r["speedup"] = round(r["steps_per_s"] / reference, 1)
    best = max(runs, key=lambda r: r["steps_per_s"])
    out.update(
        runs=runs, reference_envs=ref_envs, reference_threads=1,
        reference_steps_per_s=round(reference, 1), best=best, target=TARGETS[domain],
        target_met=best["steps_per_s"] >= TARGETS[domain] and best["num_envs"] <= 4096,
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
    ap.add_argument("--updates", type=int, default=4, help="timed updates per measurement")
    ap.add_argument("--repeats", type=int, default=2, help="alternating measurements per cell")
    ap.add_argument("--reference-envs", type=int, default=16)
    ap.add_argument("--threads", default="1,2", help="comma-separated torch thread counts")
    ap.add_argument("--domains", default="symbol,craft")
    ap.add_argument("--default-malloc", action="store_true",
                    help="leave glibc's malloc as it is (training retains freed memory)")
    args = ap.parse_args()
    sizes = [int(x) for x in args.num_envs.split(",")]
    threads = [int(x) for x in args.threads.split(",")]
    torch.set_flush_denormal(True)  # as training does (A2CConfig.configure_torch)
    retained = False if args.default_malloc else retain_freed_memory()
    out = {"benchmark": "ltl-agent training throughput", "cpus": os.cpu_count(),
           "torch": torch.__version__, "python": platform.python_version(),
           "malloc_retains_freed_memory": retained}
    with tempfile.TemporaryDirectory() as tmp:
        for domain in args.domains.split(","):
            path = getattr(args, domain) or make_corpus(domain, Path(tmp))
            out[domain] = bench_domain(
                domain, path, sizes, threads, args.updates, args.reference_envs, args.repeats
            )
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
