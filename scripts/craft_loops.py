"""How often does a Craft agent come back to a state it has already been in? (a loop probe)

    python scripts/craft_loops.py RUN corpora/craft.parquet --split test-16-20 --seed 0

Runs the evaluation ``ltl-agent eval`` runs (the deterministic policy, one episode per formula on
its novel evaluation map) and, along each episode, records the planner's search state before
every step: the world (robot cell, direction, the 4 resources' status) and the DFA state. A
shortest plan never repeats a search state, so every repeat is wasted time, and a repeat is the
only way a greedy recurrent agent can burn a horizon. Why: most failures on long errands are
time-outs (``scripts/craft_by_plan_length.py``); this says whether they wander or circle.

Prints a markdown table per outcome (success / violation / time-out, and time-outs whose plan
is 7 or more steps): episodes, how many repeat a state, the mean number of repeated steps (steps
minus distinct states), and how many end in a cycle (the state before the last step was seen
earlier in the episode). An episode that reaches acceptance is read up to that step: what follows
is holding acceptance to the horizon, where staying put or circling is the job.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

from ltl_agent.checkpoint import load_checkpoint
from ltl_agent.errors import LtlAgentError
from ltl_agent.evaluate import evaluate_split
from ltl_datagen import read_corpus
from ltl_datagen.errors import LtlDatagenError
from ltl_envs.craft.world import WorldBatch

#: Plans at least this long count as long errands (scripts/craft_by_plan_length.py's last bucket).
LONG = 7


def loop_table(run: str, corpus_path: str, split: str, seed: int, max_formulas: int = 0) -> str:
    try:
        ckpt = load_checkpoint(run)
        ckpt.config.configure_torch()
        agent = ckpt.agent()
        if agent.spec.domain != "craft":
            raise SystemExit(f"{run}: a {agent.spec.domain} run; loops are a Craft probe")
        corpus = read_corpus(corpus_path)
    except (LtlAgentError, LtlDatagenError) as e:
        raise SystemExit(f"error: {e}") from None
    visited: dict[int, list[tuple[int, int]]] = defaultdict(list)

    def watch(env, episode: np.ndarray) -> None:
        world = WorldBatch(env.objects, env.pos, env.dir, env.status).world_id()
        for i, (w, q) in enumerate(zip(world.tolist(), env.q.tolist(), strict=True)):
            visited[int(episode[i])].append((w, q))

    try:
        result = evaluate_split(agent, corpus, split, seed, max_formulas=max_formulas,
                                watch=watch)
    except LtlAgentError as e:
        raise SystemExit(str(e)) from None
    ep = result.episodes
    assert ep is not None
    rows: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0, 0])  # n, repeating, wasted, cycle
    for k in range(len(ep.ids)):
        states = visited[k]
        if len(states) != int(ep.length[k]):
            raise SystemExit(f"episode {k}: {len(states)} states recorded for "
                             f"{int(ep.length[k])} steps (the watch hook missed steps)")
        outcome = ("success" if ep.success[k] else "violation" if ep.violation[k]
                   else "time-out")
        if ep.steps[k] > 0:  # what follows acceptance is keeping it, not getting there
            states = states[: int(ep.steps[k])]
        wasted = len(states) - len(set(states))
        cycle = int(states[-1] in states[:-1])
        keys = [outcome]
        if outcome == "time-out" and ep.shortest[k] >= LONG:
            keys.append(f"time-out, plan {LONG}+ steps")
        for key in keys:
            row = rows[key]
            row[0] += 1
            row[1] += int(wasted > 0)
            row[2] += wasted
            row[3] += cycle
    lines = [f"{run}, {split}, evaluation seed {seed}: success {result.success:.3f} "
             f"over {result.formulas}", "",
             "| outcome | episodes | repeat a state | mean repeated steps | end in a cycle |",
             "|---|---|---|---|---|"]
    order = ["success", "violation", "time-out", f"time-out, plan {LONG}+ steps"]
    for key in order:
        n, repeating, wasted, cycle = rows.get(key, [0, 0, 0, 0])
        if n:
            lines.append(f"| {key} | {n} | {repeating} | {wasted / n:.2f} | {cycle} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("corpus")
    ap.add_argument("--split", default="test-16-20")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-formulas", type=int, default=0, help="the split's first N (0: all)")
    args = ap.parse_args(argv)
    print(loop_table(args.run, args.corpus, args.split, args.seed, args.max_formulas), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
