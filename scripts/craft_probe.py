"""Short Craft training probes behind the Craft rows of packages/ltl-agent/README.md's tried table.

Why: a full Craft run costs hours; whether an agent learns at all shows within a few hundred
updates. Each probe trains one configuration for ``--updates`` updates (256 envs, the run's
A2C settings, no curriculum) and reports the train success of the stochastic policy over its
last 10 updates, with the uniform random policy's success on the same episodes for scale.

    python scripts/craft_probe.py --formulas existence --updates 100
    python scripts/craft_probe.py --formulas corpora/craft.parquet --updates 100

``--formulas existence`` trains on the 9 formulas ``F p`` over Craft's propositions (the
"existence" family of ``ltl_datagen.families``), anything else is a corpus whose train split is
used. Variants: ``head`` (the default: the ``lookahead`` observation and the actor head that
scores it) and ``no-head`` (``lookahead_head=false``: the observation reaches the encoder only),
for ``--model`` (``ours`` and ``no-structure`` by default); ``--set KEY=VALUE`` changes another
setting of every probe (``--set entropy_coef=0.01``). One JSON line per probe.
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
from pathlib import Path

import click
import numpy as np

from ltl_agent.cli import parse_set
from ltl_agent.config import A2CConfig
from ltl_agent.train import train
from ltl_datagen.corpus import read_corpus, write_formula_list
from ltl_datagen.domains import CRAFT
from ltl_datagen.families import family_formulas
from ltl_envs import CraftVectorEnv

VARIANTS = {"head": {}, "no-head": {"lookahead_head": False}}


def random_success(corpus: Path, episodes: int = 2000, seed: int = 0) -> float:
    """Train success of the uniform random policy (the scale a probe is read against)."""
    env = CraftVectorEnv(str(corpus), "train", 256, seed=seed)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    done_n = wins = 0
    while done_n < episodes:
        _, _, term, trunc, info = env.step(rng.integers(0, 5, 256))
        ended = term | trunc
        done_n += int(ended.sum())
        wins += int(np.asarray(info["success"])[ended].sum())
    return wins / done_n


def probe(corpus: Path, model: str, variant: str, updates: int, seed: int, work: Path,
          overrides: dict[str, object]) -> dict:
    settings = dict(model=model, seed=seed, curriculum=False, eval_interval=0, threads=1,
                    log_interval=1, total_env_steps=updates * 256 * 15)
    config = A2CConfig(**{**settings, **VARIANTS[variant], **overrides}).validate()
    out = work / f"{model}-{variant}-{seed}"
    train(corpus, out, config, progress=False, log=lambda *_: None)
    with (out / "train.csv").open() as f:
        rows = list(csv.DictReader(f))
    last = [float(r["train_success"]) for r in rows[-10:]]
    return {"model": model, "variant": variant, "seed": seed, "updates": int(rows[-1]["update"]),
            "train_success_last10": round(float(np.mean(last)), 4),
            "entropy": float(rows[-1]["entropy"])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--formulas", default="existence")
    ap.add_argument("--updates", type=int, default=100)
    ap.add_argument("--model", nargs="+", default=["ours", "no-structure"])
    ap.add_argument("--variant", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--seed", type=int, nargs="+", default=[1])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="another A2CConfig field for every probe, e.g. entropy_coef=0.01 "
                         "(read as `ltl-agent train --set` reads it)")
    args = ap.parse_args()
    try:
        overrides = parse_set(tuple(args.set))
    except click.BadParameter as exc:
        ap.error(exc.format_message())
    with tempfile.TemporaryDirectory(prefix="craft-probe-") as tmp:
        work = Path(tmp)
        if args.formulas == "existence":
            corpus = work / "existence.parquet"
            write_formula_list(corpus, {"train": family_formulas("existence", CRAFT, 20, 0)},
                               CRAFT, 15)
        else:
            corpus = Path(args.formulas)
            read_corpus(corpus)  # a clear error before any training
        scale = random_success(corpus)
        for model in args.model:
            for variant in args.variant:
                for seed in args.seed:
                    row = probe(corpus, model, variant, args.updates, seed, work, overrides)
                    row.update(formulas=args.formulas, random_policy=round(scale, 4), **overrides)
                    print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
