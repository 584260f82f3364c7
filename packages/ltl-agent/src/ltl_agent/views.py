"""Acting on several equivalent views of a formula at once (test-time augmentation).

A run trained on renamed propositions (``rename``) and commuted operands (``commute``) has learnt
to execute every picture of a formula that those augmentations draw. Evaluated with ``views =
K``, each formula is shown to it K times at every step: once as written and K - 1 times as such
a picture (propositions renamed by a seeded permutation, ``&``/``|`` operands in a seeded order;
only the augmentations the run trained with). The views' action scores are averaged in the
formula's own terms and the mode of the average is played in every view:

* Symbol: each view's Bernoulli logits are mapped back to the formula's own propositions; the
  env renames each view's emitted bits back, so every DFA reads the same valuation.
* Craft: a view is the same episode under other names, on the same map with its objects renamed
  (the views' envs get the plain env's episode seeds and augmentation seeds of their own, see
  ``ltl_envs.vector``), so a move means the same in every view; the views' log-probabilities of
  the 5 moves are averaged.

The views therefore live one and the same episode and end on the same step.

Not the paper's protocol (that is ``views = 1``, :func:`ltl_agent.evaluate.evaluate_split`,
which this module reproduces exactly): it costs K forward passes per step, and tables label it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ltl_datagen.corpus import Corpus

from .envs import make_env
from .errors import LtlAgentError
from .evaluate import Episodes, SplitResult, evaluation_maps, optimality_gap, wilson_interval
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


class ViewEnsemble:
    """The deterministic policy of ``agent`` acting on ``views`` views of the formulas that a
    caller's plain env of ``chunk`` envs runs (the plain env is view 0; this object keeps the
    other ``views - 1`` in an env of its own, in lockstep, and the recurrent state of all).
    ``env_kwargs``: the plain env's world settings (Craft: its map options), which the views'
    env shares.

    Per episode: :meth:`reset` with the corpus row ids the plain env serves and the episode
    seeds it was reset with, then per step :meth:`act` with the plain env's observation (the
    action for the plain env) and, after the caller stepped the plain env with it,
    :meth:`advance`.
    """

    def __init__(self, agent: Agent, corpus: Corpus, split: str, views: int, chunk: int,
                 seed: int = 0, options: dict[str, bool] | None = None,
                 env_kwargs: dict[str, Any] | None = None) -> None:
        check_views(agent, views)
        self.agent, self.views, self.chunk, self.seed = agent, views, chunk, seed
        self._bernoulli = agent.spec.action == "bernoulli"
        options = view_options(agent) if options is None else options
        self._queue = _Queue()
        self._env = None
        if views > 1:
            self._env = make_env(
                corpus, split, chunk * (views - 1), model=agent.config.model, spec=agent.spec,
                selection=self._queue, seed=seed, **options, **(env_kwargs or {}),
            )
        self._obs: dict[str, np.ndarray] | None = None
        self._emitted: np.ndarray | None = None
        self._state = None
        self._start = np.ones(chunk * views, dtype=bool)

    def reset(self, ids: np.ndarray, seed: int, episode_seed: int) -> None:
        """Start new episodes of the formulas ``ids`` (one per plain env), which the plain env
        runs with the episode seeds ``episode_seed + i``; ``seed`` seeds the views' pictures."""
        if self._env is not None:
            n = self.chunk * (self.views - 1)
            self._queue.load(np.tile(np.asarray(ids), self.views - 1))
            worlds = np.tile(episode_seed + np.arange(self.chunk, dtype=np.int64), self.views - 1)
            self._obs = self._env.reset(
                seed=[int(w) for w in worlds],
                options={"augment_seeds": [seed + j for j in range(n)]},
            )[0]
        self._state, self._start = None, np.ones(self.chunk * self.views, dtype=bool)

    @torch.no_grad()
    def act(self, plain_obs: dict[str, np.ndarray]) -> np.ndarray:
        """The action for the plain env: Symbol (chunk, propositions) int8, the mode of the
        logits averaged over the views in the formula's own propositions; Craft (chunk,) int64,
        the move of highest mean log-probability over the views."""
        obs = [plain_obs] if self._env is None else [plain_obs, self._obs]
        batch = {k: np.concatenate([o[k] for o in obs]) for k in plain_obs}
        logits, _, self._state = self.agent(batch, self._state, self._start)
        self._start = np.zeros(self.chunk * self.views, dtype=bool)
        if not self._bernoulli:
            mean = F.log_softmax(logits, -1).view(self.views, self.chunk, -1).mean(0)
            move = mean.argmax(-1).numpy().astype(np.int64)
            self._emitted = np.tile(move, self.views - 1)
            return move
        perm = np.concatenate([np.tile(np.arange(plain_obs["valuation"].shape[1]),
                                       (self.chunk, 1)),
                               *([self._env.perm] if self._env is not None else [])])
        own = torch.take_along_dim(logits, torch.as_tensor(perm), dim=1)
        action = (own.view(self.views, self.chunk, -1).mean(0) > 0).numpy().astype(np.int8)
        emitted = np.empty((self.chunk * self.views, action.shape[1]), dtype=np.int8)
        np.put_along_axis(emitted, perm, np.tile(action, (self.views, 1)), axis=1)
        self._emitted = emitted[self.chunk:]
        return action

    def advance(self) -> None:
        """Step the views with the action :meth:`act` returned (the caller stepped the plain
        env with it): Symbol's views emit it under their own names, so each DFA reads the same
        letter; Craft's make the same move on the same (renamed) map."""
        if self._env is not None:
            self._obs = self._env.step(self._emitted)[0]


@torch.no_grad()
def evaluate_views(
    agent: Agent, corpus: Corpus, split: str, views: int, seed: int = 0, num_envs: int = 256,
    max_formulas: int = 0, options: dict[str, bool] | None = None,
) -> SplitResult:
    """One deterministic episode per formula of ``split``, acting on ``views`` views of it (see
    the module docstring); ``num_envs`` formulas at a time, each with its ``views`` envs; Craft
    on the novel maps of :func:`ltl_agent.evaluate.evaluate_split` (the same map per formula
    and seed). ``options``: which pictures to draw (``rename_propositions``,
    ``commute_operands``), by default those the run trained on (a probe may ask for others)."""
    check_views(agent, views)
    ids = np.asarray(corpus.column("id"))[corpus.split_indices(split)]
    target = len(ids) if not max_formulas else min(len(ids), max_formulas)
    chunk = max(1, min(num_envs, target))
    queue = _Queue()
    maps = evaluation_maps(agent, seed)
    plain = make_env(corpus, split, chunk, model=agent.config.model, spec=agent.spec,
                     selection=queue, seed=seed, **maps)
    agent.spec.check_compatible(EnvSpec.from_env(plain))
    ensemble = ViewEnsemble(agent, corpus, split, views, chunk, seed, options, maps)
    success = np.zeros(target, dtype=bool)
    steps = np.full(target, -1, dtype=np.int64)
    shortest = np.full(target, -1, dtype=np.int64)
    violation = np.zeros(target, dtype=bool)
    length = np.zeros(target, dtype=np.int64)
    was_training = agent.training
    agent.eval()
    for lo in range(0, target, chunk):
        part = ids[lo: min(lo + chunk, target)]
        padded = np.resize(part, chunk)  # the last chunk repeats its formulas; extras ignored
        queue.load(padded)
        obs, info = plain.reset(seed=seed + lo)
        ensemble.reset(padded, seed=seed + lo + target, episode_seed=seed + lo)
        done = np.zeros(chunk, dtype=bool)
        won = np.zeros(chunk, dtype=bool)
        fatal = np.zeros(chunk, dtype=bool)
        ended_at = np.zeros(chunk, dtype=np.int64)
        first = np.full(chunk, -1, dtype=np.int64)
        plan = np.asarray(info.get("shortest", np.full(chunk, -1)), dtype=np.int64)
        for t in range(1, plain.horizon + 1):
            action = ensemble.act(obs)
            obs, reward, term, _, info = plain.step(action)
            ensemble.advance()
            live = ~done  # the views end together (one action for all); later episodes ignored
            first = np.where(live & (first < 0) & (reward >= 0.99), t, first)
            ended = live & term
            won[ended] = info["success"][ended]
            fatal[ended] = info["violation"][ended]
            ended_at[ended] = t
            done |= term
            if done.all():
                break
        n = len(part)
        success[lo: lo + n] = won[:n]
        steps[lo: lo + n] = first[:n]
        shortest[lo: lo + n] = plan[:n]
        violation[lo: lo + n] = fatal[:n]
        length[lo: lo + n] = ended_at[:n]
    agent.train(was_training)
    k = int(success.sum())
    low, high = wilson_interval(k, target)
    mean_steps = float(steps[success].mean()) if k else float("nan")
    episodes = Episodes(ids[:target].copy(), success, steps, shortest, violation, length)
    return SplitResult(split, seed, target, k, k / target, low, high, mean_steps,
                       optimality_gap(success, steps, shortest), episodes)
