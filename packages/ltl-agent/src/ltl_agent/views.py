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


class ViewEnsemble:
    """The deterministic policy of ``agent`` acting on ``views`` views of the formulas that a
    caller's plain Symbol env of ``chunk`` envs runs (the plain env is view 0; this object keeps
    the other ``views - 1`` in an env of its own, in lockstep, and the recurrent state of all).

    Per episode: :meth:`reset` with the corpus row ids the plain env serves, then per step
    :meth:`act` with the plain env's observation (the action for the plain env) and, after the
    caller stepped the plain env with it, :meth:`advance`.
    """

    def __init__(self, agent: Agent, corpus: Corpus, split: str, views: int, chunk: int,
                 seed: int = 0, options: dict[str, bool] | None = None) -> None:
        import ltl_envs

        check_views(agent, views)
        self.agent, self.views, self.chunk, self.seed = agent, views, chunk, seed
        options = view_options(agent) if options is None else options
        self._queue = _Queue()
        self._env = None
        if views > 1:
            self._env = ltl_envs.SymbolVectorEnv(
                corpus, split, chunk * (views - 1), selection=self._queue, seed=seed,
                clock="clock" in agent.spec.obs, **options,
            )
        self._obs: dict[str, np.ndarray] | None = None
        self._emitted: np.ndarray | None = None
        self._state = None
        self._start = np.ones(chunk * views, dtype=bool)

    def reset(self, ids: np.ndarray, seed: int) -> None:
        """Start new episodes of the formulas ``ids`` (one per plain env)."""
        if self._env is not None:
            self._queue.load(np.tile(np.asarray(ids), self.views - 1))
            self._obs = self._env.reset(seed=seed)[0]
        self._state, self._start = None, np.ones(self.chunk * self.views, dtype=bool)

    @torch.no_grad()
    def act(self, plain_obs: dict[str, np.ndarray]) -> np.ndarray:
        """The action (chunk, propositions) int8 for the plain env, the mode of the logits
        averaged over the views in the formula's own propositions."""
        obs = [plain_obs] if self._env is None else [plain_obs, self._obs]
        perm = np.concatenate([np.tile(np.arange(plain_obs["valuation"].shape[1]),
                                       (self.chunk, 1)),
                               *([self._env.perm] if self._env is not None else [])])
        batch = {k: np.concatenate([o[k] for o in obs]) for k in plain_obs}
        logits, _, self._state = self.agent(batch, self._state, self._start)
        self._start = np.zeros(self.chunk * self.views, dtype=bool)
        own = torch.take_along_dim(logits, torch.as_tensor(perm), dim=1)
        action = (own.view(self.views, self.chunk, -1).mean(0) > 0).numpy().astype(np.int8)
        emitted = np.empty((self.chunk * self.views, action.shape[1]), dtype=np.int8)
        np.put_along_axis(emitted, perm, np.tile(action, (self.views, 1)), axis=1)
        self._emitted = emitted[self.chunk:]
        return action

    def advance(self) -> None:
        """Step the views with the action :meth:`act` returned (the caller stepped the plain
        env with it): each view emits it under its own names, so its DFA reads the same letter."""
        if self._env is not None:
            self._obs = self._env.step(self._emitted)[0]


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
    ids = np.asarray(corpus.column("id"))[corpus.split_indices(split)]
    target = len(ids) if not max_formulas else min(len(ids), max_formulas)
    chunk = max(1, min(num_envs, target))
    queue = _Queue()
    plain = ltl_envs.SymbolVectorEnv(corpus, split, chunk, selection=queue, seed=seed,
                                     clock="clock" in agent.spec.obs)
    agent.spec.check_compatible(EnvSpec.from_env(plain))
    ensemble = ViewEnsemble(agent, corpus, split, views, chunk, seed, options)
    success = np.zeros(target, dtype=bool)
    steps = np.full(target, -1, dtype=np.int64)
    was_training = agent.training
    agent.eval()
    for lo in range(0, target, chunk):
        part = ids[lo: min(lo + chunk, target)]
        padded = np.resize(part, chunk)  # the last chunk repeats its formulas; extras ignored
        queue.load(padded)
        obs = plain.reset(seed=seed + lo)[0]
        ensemble.reset(padded, seed=seed + lo + target)
        done = np.zeros(chunk, dtype=bool)
        won = np.zeros(chunk, dtype=bool)
        first = np.full(chunk, -1, dtype=np.int64)
        for t in range(1, plain.horizon + 1):
            action = ensemble.act(obs)
            obs, reward, term, _, info = plain.step(action)
            ensemble.advance()
            live = ~done  # the views end together (one action for all); later episodes ignored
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
