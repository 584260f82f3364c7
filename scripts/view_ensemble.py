"""Does acting on several views of a formula at once help zero-shot execution? (a Symbol probe)

    python scripts/view_ensemble.py RUN corpora/symbol.parquet --split test-1-10 --views 1 4 8

Each test formula is shown to the trained agent ``K`` times at every step: once as written and
``K - 1`` times as an equivalent picture (propositions renamed, with ``--rename``, and ``&``/``|``
operands in a random order, with ``--commute``; the views a run trained with). The agent's
logits are mapped back to the formula's own propositions, averaged over the views, and one
action (the mode of the average) is played in every view, so all views live the same episode.
``K = 1`` is ``ltl-agent eval``'s protocol and must give its figure. Prints one JSON line per K.

A probe, not an evaluation protocol: it costs K forward passes per step.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from ltl_agent.checkpoint import load_checkpoint
from ltl_datagen import read_corpus
from ltl_envs import SymbolVectorEnv


def split_order(ids: np.ndarray, copies: int):
    """A selection callback handing out the split's formulas in order, ``copies`` times over."""
    calls = {"n": 0}

    def pick(_rng, _candidates) -> int:
        k = calls["n"]
        calls["n"] += 1
        return int(ids[k % len(ids)])

    return pick


@torch.no_grad()
def success_with_views(agent, corpus, split: str, views: int, rename: bool, commute: bool,
                       seed: int) -> tuple[float, int]:
    ids = np.asarray(corpus.column("id"))[corpus.split_indices(split)]
    n = len(ids)
    common: dict = {}
    envs = [SymbolVectorEnv(corpus, split, n, selection=split_order(ids, 1), seed=seed,
                            **common)]
    if views > 1:
        envs.append(SymbolVectorEnv(corpus, split, n * (views - 1),
                                    selection=split_order(ids, views - 1), seed=seed + 1,
                                    rename_propositions=rename, commute_operands=commute,
                                    **common))
    obs = [e.reset(seed=seed + 7 * j)[0] for j, e in enumerate(envs)]
    perm = np.concatenate([e.perm for e in envs])  # (n * views, k): name of proposition j
    state = None
    start = np.ones(n * views, dtype=bool)
    done = np.zeros(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    for _ in range(envs[0].horizon):
        batch = {k: np.concatenate([o[k] for o in obs]) for k in obs[0]}
        logits, _, state = agent(batch, state, start)
        start = np.zeros(n * views, dtype=bool)
        own = torch.take_along_dim(logits, torch.as_tensor(perm), dim=1)  # back to own names
        action = (own.view(views, n, -1).mean(0) > 0).numpy().astype(np.int8)  # (n, k)
        emitted = np.empty((n * views, action.shape[1]), dtype=np.int8)
        np.put_along_axis(emitted, perm, np.tile(action, (views, 1)), axis=1)
        new_obs, at = [], 0
        for e in envs:
            rows = slice(at, at + e.num_envs)
            o, _, term, _, info = e.step(emitted[rows])
            new_obs.append(o)
            if at == 0:  # the views end together (one action for all); later episodes ignored
                newly = term & ~done
                success[newly] = info["success"][newly]
                done |= term
            at += e.num_envs
        obs = new_obs
        if done.all():
            break
    return float(success.mean()), n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("corpus")
    ap.add_argument("--split", default="test-1-10")
    ap.add_argument("--views", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-rename", dest="rename", action="store_false")
    ap.add_argument("--no-commute", dest="commute", action="store_false")
    args = ap.parse_args()
    ckpt = load_checkpoint(args.run)
    ckpt.config.configure_torch()
    agent = ckpt.agent()
    agent.eval()
    corpus = read_corpus(args.corpus)
    for k in args.views:
        s, n = success_with_views(agent, corpus, args.split, k, args.rename, args.commute,
                                  args.seed)
        print(json.dumps({"run": args.run, "split": args.split, "views": k,
                          "rename": args.rename, "commute": args.commute, "formulas": n,
                          "success": round(s, 4)}), flush=True)


if __name__ == "__main__":
    main()
