"""How many views should a view-ensemble evaluation use? (a probe over K, Symbol or Craft)

    python scripts/view_ensemble.py RUN corpora/symbol.parquet --split test-1-10 --views 1 4 8 16

For each K, :func:`ltl_agent.views.evaluate_views` (what ``ltl-agent eval --views K`` runs) on
every formula of the split; ``--no-rename`` / ``--no-commute`` leave out a kind of picture, and
``--rename`` / ``--commute`` add one the run never trained on (to measure what that costs).
``K = 1`` is the paper's protocol. Prints one JSON line per K.
"""

from __future__ import annotations

import argparse
import json

from ltl_agent.checkpoint import load_checkpoint
from ltl_agent.views import evaluate_views, view_options
from ltl_datagen import read_corpus


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("corpus")
    ap.add_argument("--split", default="test-1-10")
    ap.add_argument("--views", type=int, nargs="+", default=[1, 4, 8, 16])
    ap.add_argument("--seed", type=int, default=0)
    for kind in ("rename", "commute"):
        ap.add_argument(f"--{kind}", dest=kind, action="store_true", default=None)
        ap.add_argument(f"--no-{kind}", dest=kind, action="store_false")
    args = ap.parse_args()
    ckpt = load_checkpoint(args.run)
    ckpt.config.configure_torch()
    agent = ckpt.agent()
    corpus = read_corpus(args.corpus)
    options = view_options(agent)
    for kind, key in (("rename", "rename_propositions"), ("commute", "commute_operands")):
        if getattr(args, kind) is not None:
            options[key] = getattr(args, kind)
    for k in args.views:
        r = evaluate_views(agent, corpus, args.split, k, args.seed, options=options)
        print(json.dumps({"run": args.run, "split": args.split, "views": k, **options,
                          "formulas": r.formulas, "success": round(r.success, 4)}), flush=True)


if __name__ == "__main__":
    main()
