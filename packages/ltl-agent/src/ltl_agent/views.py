"""Acting on several equivalent views of a formula at once (test-time augmentation, Symbol).

A run trained on renamed propositions (``rename``) and commuted operands (``commute``) has learnt
to execute every picture of a formula that those augmentations draw. Evaluated with ``views =
K``, each formula is shown to it K times at every step: once as written and K - 1 times as such
a picture (propositions renamed by a seeded permutation, ``&``/``|`` operands in a seeded order;
only the augmentations the run trained with). Each view's action logits are mapped back to the
formula's own propositions and averaged, and the mode of the average is played in every view.
The views therefore live one and the same episode: the env renames each view's emitted bits
back, so every DFA reads the same valuation, and every view ends on the same step.

Not the paper's protocol (that is ``views = 1``, :func:`ltl_agent.evaluate.evaluate_split`,
which this module reproduces exactly): it costs K forward passes per step, and tables label it.
Symbol only: Craft's views would also have to share each episode's map.
"""

from __future__ import annotations

import numpy as np
import torch

from ltl_datagen.corpus import Corpus

from .errors import LtlAgentError
from .evaluate import Episodes, SplitResult, wilson_interval
from .models import Agent, EnvSpec


def view_options(agent: Agent) -> dict[str, bool]:
    """The env options that draw a view, from the augmentations ``agent`` trained with."""
    config = agent.config
    return {"rename_propositions": bool(config.rename), "commute_operands": bool(config.commute)}


def check_views(agent: Agent, views: int) -> None:
    """A clear error for a view ensemble this agent cannot have."""
    if views < 1:
        raise LtlAgentError(f"views must be at least 1, got {views}")
    if views == 1:
        return
    if agent.spec.domain != "symbol":
        raise LtlAgentError(
            f"views > 1 is a Symbol evaluation (a Craft view would also need the episode's map); "
            f"this run is a {agent.spec.domain} run"
        )
    if getattr(agent.config, "model", "") == "progression":
        raise LtlAgentError("views > 1 needs the formula as given; progression reads it progressed")
    if not any(view_options(agent).values()):
        raise LtlAgentError(
            "views > 1 draws the pictures the run trained on (--set rename=true or "
            "commute=true); this run trained with neither"
        )


class _Queue:
    """A selection callback for ``FormulaVectorEnv``: hands out the corpus row ids it was
    loaded with, in order, then the first one again (episodes after the first are ignored)."""

    def __init__(self) -> None:
        self.ids: np.ndarray = np.zeros(0, dtype=np.int64)
        self.k = 0

    def load(self, ids: np.ndarray) -> None:
        self.ids, self.k = np.asarray(ids, dtype=np.int64), 0

    def __call__(self, _rng, _candidates) -> int:
        k, self.k = self.k, self.k + 1
        return int(self.ids[k] if k < len(self.ids) else self.ids[0])


@torch.no_grad()
def evaluate_views(
    agent: Agent, corpus: Corpus, split: str, views: int, seed: int = 0, num_envs: int = 256,
    max_formulas: int = 0, options: dict[str, bool] | None = None,
) -> SplitResult:
    """One deterministic episode per formula of ``split``, acting on ``views`` views of it (see
    the module docstring); ``num_envs`` formulas at a time, each with its ``views`` envs.
    ``options``: which pictures to draw (``rename_propositions``, ``commute_operands``), by
    default those the run trained on (a probe may ask for others)."""
    import ltl_envs

    check_views(agent, views)
    options = view_options(agent) if options is None else options
    ids = np.asarray(corpus.column("id"))[corpus.split_indices(split)]
    target = len(ids) if not max_formulas else min(len(ids), max_formulas)
    chunk = max(1, min(num_envs, target))
    plain_queue, view_queue = _Queue(), _Queue()
    clock = "clock" in agent.spec.obs
    plain = ltl_envs.SymbolVectorEnv(corpus, split, chunk, selection=plain_queue, seed=seed,
                                     clock=clock)
    agent.spec.check_compatible(EnvSpec.from_env(plain))
    envs = [plain]
    if views > 1:
        envs.append(ltl_envs.SymbolVectorEnv(
            corpus, split, chunk * (views - 1), selection=view_queue, seed=seed,
            clock=clock, **options,
        ))
    success = np.zeros(target, dtype=bool)
    steps = np.full(target, -1, dtype=np.int64)
    was_training = agent.training
    agent.eval()
    for lo in range(0, target, chunk):
        part = ids[lo: min(lo + chunk, target)]
        padded = np.resize(part, chunk)  # the last chunk repeats its formulas; extras ignored
        plain_queue.load(padded)
        view_queue.load(np.tile(padded, views - 1))
        obs = [e.reset(seed=seed + lo + j * target)[0] for j, e in enumerate(envs)]
        perm = np.concatenate([e.perm for e in envs])  # (chunk * views, k): names of the props
        state, start = None, np.ones(chunk * views, dtype=bool)
        done = np.zeros(chunk, dtype=bool)
        won = np.zeros(chunk, dtype=bool)
        first = np.full(chunk, -1, dtype=np.int64)
        for t in range(1, plain.horizon + 1):
            batch = {k: np.concatenate([o[k] for o in obs]) for k in obs[0]}
            logits, _, state = agent(batch, state, start)
            start = np.zeros(chunk * views, dtype=bool)
            own = torch.take_along_dim(logits, torch.as_tensor(perm), dim=1)
            action = (own.view(views, chunk, -1).mean(0) > 0).numpy().astype(np.int8)
            emitted = np.empty((chunk * views, action.shape[1]), dtype=np.int8)
            np.put_along_axis(emitted, perm, np.tile(action, (views, 1)), axis=1)
            rows = (slice(0, chunk), slice(chunk, chunk * views))
            stepped = [e.step(emitted[r]) for e, r in zip(envs, rows)]
            obs = [s[0] for s in stepped]
            reward, term, info = stepped[0][1], stepped[0][2], stepped[0][4]
            live = ~done
            first = np.where(live & (first < 0) & (reward >= 0.99), t, first)
            ended = live & term
            won[ended] = info["success"][ended]
            done |= term
            if done.all():
                break
        n = len(part)
        success[lo: lo + n] = won[:n]
        steps[lo: lo + n] = first[:n]
    agent.train(was_training)
    k = int(success.sum())
    low, high = wilson_interval(k, target)
    mean_steps = float(steps[success].mean()) if k else float("nan")
    episodes = Episodes(ids[:target].copy(), success, steps, np.full(target, -1, np.int64))
    return SplitResult(split, seed, target, k, k / target, low, high, mean_steps, None, episodes)
