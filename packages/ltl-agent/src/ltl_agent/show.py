"""The paper's Fig. 1 for real: a trained agent's Craft episode beside the exact planner's.

``ltl-agent show RUN CORPUS --formula ID --out episode.gif`` runs one episode of the run's
deterministic policy on corpus formula ``ID`` and one episode of the planner's optimal plan on the
same map, and writes them side by side, frame by frame (the shorter episode holds its last frame).
The map is the novel one evaluation with ``--seed`` gives the formula
(:func:`ltl_agent.evaluate.evaluation_maps`), so the GIF shows the episode ``ltl-agent eval
--seeds SEED`` counted, and it is zero-shot on both counts when the formula is from a test split:
a formula and a map the agent never trained on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image, ImageDraw, ImageFont

from ltl_datagen.corpus import read_corpus
from ltl_envs.craft.episode import record

from .checkpoint import load_checkpoint
from .envs import check_corpus, make_env
from .errors import LtlAgentError
from .evaluate import evaluation_maps, greedy_action
from .models import EnvSpec

#: Height of the caption strip above each episode, and the gap between the two.
CAPTION = 22
GAP = 8


@dataclass(frozen=True)
class Outcome:
    """How one episode ended: :class:`~ltl_envs.craft.episode.Episode`'s ``result`` and
    ``steps`` (to first acceptance on a success, as evaluation counts them)."""

    result: str
    steps: int

    def __str__(self) -> str:
        return f"{self.result} in {self.steps} step{'' if self.steps == 1 else 's'}"


@dataclass(frozen=True)
class Shown:
    formula_id: int
    split: str
    formula: str
    agent: Outcome
    planner: Outcome | None
    """None when no tried map solves the formula (the planner has no plan)."""
    shortest: int
    frames: tuple[np.ndarray, ...]
    """RGB (H, W, 3) uint8: agent left, planner right."""


@torch.no_grad()
def side_by_side(
    run: str | Path, corpus_path: str | Path, formula_id: int, *, split: str | None = None,
    seed: int = 0,
) -> Shown:
    """Both episodes of formula ``formula_id`` on the novel map evaluation ``seed`` gives it, as
    frames."""
    ckpt = load_checkpoint(run)
    if ckpt.spec.domain != "craft":
        raise LtlAgentError(
            f"show draws Craft episodes; {run} is a {ckpt.spec.domain} run (for a Symbol run, "
            "`ltl-agent run RUN FORMULA` prints the episode)"
        )
    corpus = read_corpus(corpus_path)
    check_corpus(corpus, ckpt.spec.domain)
    split = split if split is not None else corpus.find(formula_id).split
    ckpt.config.configure_torch()
    agent = ckpt.agent()
    agent.eval()
    env = make_env(
        corpus, split, 1, model=ckpt.config.model, spec=ckpt.spec,
        selection=lambda _rng, ids: formula_id,
        seed=seed, render_mode="rgb_array", autoreset=False, **evaluation_maps(agent, seed),
    )
    agent.spec.check_compatible(EnvSpec.from_env(env))
    obs, info = env.reset(seed=seed)
    formula = str(env.formula(0))
    shortest = int(info["shortest"][0])
    memory: dict[str, Any] = {"state": None, "start": np.ones(1, dtype=bool)}

    def agent_act(_t: int, obs: dict[str, Any]) -> np.ndarray:
        action, memory["state"] = greedy_action(agent, obs, memory["state"], memory["start"])
        memory["start"] = np.zeros(1, dtype=bool)
        return action

    acted = record(env, obs, agent_act)
    agent_outcome = Outcome(acted.result, acted.steps)

    # the same env, reset with the same seed, replays the episode's start: same formula, same map
    obs, _ = env.reset(seed=seed)
    plan = env.optimal_actions()[0]
    planned, planner_outcome = [env.render_env(0)], None
    if plan[0] >= 0:
        replayed = record(env, obs, lambda t, _obs: int(plan[t]))
        planned, planner_outcome = replayed.frames, Outcome(replayed.result, replayed.steps)
    left = f"agent ({ckpt.config.model}): {agent_outcome}"
    right = (f"planner: {planner_outcome} (optimal)" if planner_outcome is not None
             else "planner: no plan on this map")
    return Shown(formula_id, split, formula, agent_outcome, planner_outcome, shortest,
                 tuple(_compose(acted.frames, planned, left, right)))


def _compose(left: list[np.ndarray], right: list[np.ndarray], left_caption: str,
             right_caption: str) -> list[np.ndarray]:
    """Pair the two episodes' frames (each padded with its last frame), captioned."""
    n = max(len(left), len(right))
    font = ImageFont.load_default()
    out = []
    for i in range(n):
        a, b = left[min(i, len(left) - 1)], right[min(i, len(right) - 1)]
        h, w = max(a.shape[0], b.shape[0]), a.shape[1] + GAP + b.shape[1]
        img = Image.new("RGB", (w, h + CAPTION), (255, 255, 255))
        img.paste(Image.fromarray(a), (0, CAPTION))
        img.paste(Image.fromarray(b), (a.shape[1] + GAP, CAPTION))
        d = ImageDraw.Draw(img)
        d.text((6, 5), left_caption, fill=(0, 0, 0), font=font)
        d.text((a.shape[1] + GAP + 6, 5), right_caption, fill=(0, 0, 0), font=font)
        out.append(np.asarray(img, dtype=np.uint8))
    return out
