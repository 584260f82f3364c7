"""Evaluation: the deterministic policy on every formula of a split, one episode each.

Success is the env's: accepting at the horizon T (DESIGN.md section 2). The 95% interval is
Wilson's score interval over the split's formulas (each formula one Bernoulli trial), which stays
inside [0, 1] and behaves at rates near 0 or 1, where the normal approximation does not.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import torch

from ltl_datagen.corpus import Corpus

from .config import A2CConfig
from .envs import check_corpus, make_env
from .errors import LtlAgentError
from .models import Agent, EnvSpec


@dataclass
class SplitResult:
    split: str
    seed: int
    formulas: int
    successes: int
    success: float
    ci_low: float
    ci_high: float
    mean_steps: float
    """Mean step at which successful episodes first reached an accepting DFA state."""
    optimality_gap: float | None = None
    """Craft: mean (first accepting step - exact planner's shortest solution) over successes."""
    episodes: Episodes | None = field(default=None, repr=False, compare=False)
    """Per formula, in split order (``ltl-agent eval --per-formula``); not in :meth:`to_dict`."""

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "episodes"}


@dataclass(frozen=True)
class Episodes:
    """One evaluation episode per formula: corpus row ``ids``, ``success``, ``steps`` to the
    first accepting state (-1 if never), Craft's ``shortest`` plan (-1: none or Symbol),
    ``violation`` (the episode ended in a dead DFA state) and ``length`` (the step it ended at).
    Why the last two: a failure is either a fatal move (when, says ``length``) or a time-out
    short of acceptance, and the two call for different remedies."""

    ids: np.ndarray
    success: np.ndarray
    steps: np.ndarray
    shortest: np.ndarray
    violation: np.ndarray
    length: np.ndarray


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


@torch.no_grad()
def evaluate_split(
    agent: Agent,
    corpus: Corpus,
    split: str,
    seed: int = 0,
    num_envs: int = 256,
    max_formulas: int = 0,
    envs: dict | None = None,
    training_maps: bool = False,
    watch: Callable[[Any, np.ndarray], None] | None = None,
) -> SplitResult:
    """Run one deterministic episode on each formula of ``split`` (the first ``max_formulas``).

    ``training_maps`` (Craft, a diagnostic, not the protocol): draw each formula's map from the
    pool training drew from (the run's ``map_bank``, every other map setting the env's default,
    as in training) instead of a novel map, to measure how much of the agent's success is
    memorised maps. It draws from each pool uniformly, also for a run trained with
    ``plan_bias``.

    ``envs``: a dict kept by the caller across evaluations (training's periodic ones) in which
    the environments are kept and reused. A seeded reset replays them exactly, and what they
    hold is what costs: compiled DFAs, Craft's world graphs and each formula's solvable map, a
    planner search per formula and tried map, minutes per evaluation of a Craft corpus.

    ``watch`` (diagnostics: ``scripts/craft_loops.py``): called before every step with the env
    and each env slot's episode (its formula's position in the split; ``>= max_formulas`` for a
    slot past the last counted episode), so a script can read the env's state along the very
    episodes this evaluation counts without a second copy of this loop.
    """
    # an agent from elsewhere (scripts/sb3_baseline.py wraps SB3) has no config: the static view
    model = getattr(getattr(agent, "config", None), "model", "ours")
    maps = evaluation_maps(agent, seed)
    if training_maps:
        if agent.spec.domain != "craft":
            raise LtlAgentError("training maps are a Craft evaluation (Symbol has no maps)")
        maps = {"map_bank": getattr(getattr(agent, "config", None), "map_bank",
                                    A2CConfig.map_bank)}
    envs = {} if envs is None else envs

    def env_of(n: int):
        key = (split, seed, n, training_maps)
        if key not in envs:
            envs[key] = make_env(corpus, split, n, model=model, spec=agent.spec, seed=seed,
                                 selection="sequential", **maps)
        return envs[key]

    # One env, sized before it is built: what an env builds (a progressed view builds every
    # DFA and state tree of the split) is minutes for a Craft test split.
    ids = np.asarray(corpus.column("id"))[corpus.split_indices(split)]
    target = len(ids) if not max_formulas else min(len(ids), max_formulas)
    n = max(1, min(num_envs, target))
    env = env_of(n)
    agent.spec.check_compatible(EnvSpec.from_env(env))
    if env.num_formulas != len(ids):
        raise LtlAgentError(f"evaluation of {split!r}: the env serves {env.num_formulas} formulas, "
                            f"the corpus split holds {len(ids)}")
    obs, _ = env.reset(seed=seed)
    was_training = agent.training
    agent.eval()
    episode = np.arange(n)  # which sequential reset (= formula position) each env is running
    next_episode = n
    first_accept = np.full(n, -1, dtype=np.int64)
    success = np.zeros(target, dtype=bool)
    steps = np.full(target, -1, dtype=np.int64)
    shortest = np.full(target, -1, dtype=np.int64)
    violation = np.zeros(target, dtype=bool)
    length = np.zeros(target, dtype=np.int64)
    done_count = 0
    state = None
    start = np.ones(n, dtype=bool)
    t = np.zeros(n, dtype=np.int64)
    while done_count < target:
        if watch is not None:
            watch(env, episode.copy())
        action, state = greedy_action(agent, obs, state, start)
        obs, reward, term, trunc, info = env.step(action)
        t += 1
        first_accept = np.where((first_accept < 0) & (reward >= 0.99), t, first_accept)
        done = np.asarray(term) | np.asarray(trunc)
        for i in np.flatnonzero(done):
            k = int(episode[i])
            if k < target:
                if int(info["formula_id"][i]) != int(ids[k]):  # the env's sequential contract
                    raise LtlAgentError(
                        f"evaluation of {split!r}: episode {k} ran formula id "
                        f"{int(info['formula_id'][i])}, expected {int(ids[k])} (sequential "
                        "selection did not hand formulas out in split order)"
                    )
                success[k] = bool(info["success"][i])
                steps[k] = first_accept[i]
                violation[k] = bool(info["violation"][i])
                length[k] = t[i]
                if "shortest" in info:
                    shortest[k] = int(info["shortest"][i])
                done_count += 1
            episode[i] = next_episode
            next_episode += 1
        first_accept[done] = -1
        t[done] = 0
        start = done
    agent.train(was_training)
    k = int(success.sum())
    lo, hi = wilson_interval(k, target)
    mean_steps = float(steps[success].mean()) if k else float("nan")
    episodes = Episodes(ids[:target].copy(), success, steps, shortest, violation, length)
    return SplitResult(split, seed, target, k, k / target, lo, hi, mean_steps,
                       optimality_gap(success, steps, shortest), episodes)


def evaluation_maps(agent: Agent, seed: int) -> dict[str, Any]:
    """The env's map settings of an evaluation with ``seed`` (none for Symbol). Craft: maps
    never used in training (a candidate stream disjoint from training's), a new set per
    evaluation seed; one episode per formula needs one solvable map, not a pool of 16 (each
    costs the planner a search)."""
    if agent.spec.domain != "craft":
        return {}
    return {"novel_maps": True, "map_seed": seed, "map_pool": 1}


def optimality_gap(success: np.ndarray, steps: np.ndarray, shortest: np.ndarray) -> float | None:
    """Mean steps to acceptance minus the planner's shortest, over the successful episodes
    with a plan (Craft); None where there are none."""
    ok = success & (shortest >= 0)
    return float((steps[ok] - shortest[ok]).mean()) if ok.any() else None


def default_splits(corpus: Corpus) -> list[str]:
    """The splits an evaluation covers when none is named: every test split, or train if the
    corpus has none."""
    return [s for s in corpus.splits if s != "train"] or ["train"]


def check_evaluation(
    agent: Agent, corpus: Corpus, seeds: tuple[int, ...], num_envs: int, max_formulas: int,
    views: int, training_maps: bool,
) -> None:
    """:class:`LtlAgentError` (or the corpus's domain error) for an evaluation that cannot run,
    before any episode does; :func:`evaluate` calls it, and ``ltl-agent eval`` before it decides
    where the results may go."""
    if num_envs < 1 or max_formulas < 0 or any(s < 0 for s in seeds) or not seeds:
        raise LtlAgentError(
            f"evaluation needs num_envs >= 1, max_formulas >= 0 and at least one seed, all seeds "
            f">= 0 (got num_envs={num_envs}, max_formulas={max_formulas}, seeds={list(seeds)})"
        )
    check_corpus(corpus, agent.spec.domain)
    if training_maps and agent.spec.domain != "craft":
        raise LtlAgentError("training maps are a Craft evaluation (Symbol has no maps)")
    if views != 1:
        from .views import check_views

        if training_maps:
            raise LtlAgentError("training maps are a diagnostic of the single-view policy; "
                                "give views = 1 with them")
        check_views(agent, views)


def evaluate(
    agent: Agent,
    corpus: Corpus,
    splits: list[str] | None = None,
    seeds: tuple[int, ...] = (0,),
    num_envs: int = 256,
    max_formulas: int = 0,
    envs: dict | None = None,
    views: int = 1,
    training_maps: bool = False,
) -> list[SplitResult]:
    """:func:`evaluate_split` for each split (default: every test split) and seed (``envs``:
    see there); ``views > 1``: :func:`ltl_agent.views.evaluate_views` instead (a run trained with
    renaming or commuted operands); ``training_maps``: see :func:`evaluate_split`."""
    check_evaluation(agent, corpus, seeds, num_envs, max_formulas, views, training_maps)
    splits = splits or default_splits(corpus)
    if views != 1:
        from .views import evaluate_views

        return [evaluate_views(agent, corpus, s, views, seed, num_envs, max_formulas)
                for seed in seeds for s in splits]
    return [
        evaluate_split(agent, corpus, s, seed, num_envs, max_formulas, envs, training_maps)
        for seed in seeds
        for s in splits
    ]


def greedy_action(agent: Agent, obs: Any, state: Any, start: np.ndarray) -> tuple[np.ndarray, Any]:
    """The deterministic policy's actions (the distribution's mode) as the env takes them, and
    the agent's next recurrent state: what every evaluation and demonstration steps with."""
    logits, _, state = agent(obs, state, start)
    return _to_env(agent.distribution(logits).mode(), agent.spec), state


def _to_env(action: torch.Tensor, spec: EnvSpec) -> np.ndarray:
    a = action.numpy()
    return a.astype(np.int8) if spec.action == "bernoulli" else a.astype(np.int64)
