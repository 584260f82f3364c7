"""Zero-shot execution of one typed formula: ``ltl-agent run RUN FORMULA``.

The formula goes into a one-formula corpus (``ltl_datagen.corpus.write_formula_list``: parsed,
compiled, its accepted traces counted exactly) and reaches the agent the way every training and
evaluation formula does, through the environment: written in ``! & | X F G U``
(``ltl_envs.formulas.run_form``), for Craft rewritten by closer-until and placed on a map where
it is solvable. Then one episode of the run's deterministic policy, as in evaluation, recording
what a person needs to follow it: each step's valuation, DFA state and reward.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ltl_datagen.corpus import FormulaRecord, read_corpus, tree_from_arrays, write_formula_list
from ltl_datagen.domains import DOMAINS, Domain, get_domain
from ltl_datagen.formula import Formula, parse

from .checkpoint import load_checkpoint
from .envs import make_env
from .errors import DomainMismatchError, LtlAgentError
from .evaluate import greedy_action
from .models import Agent, EnvSpec
from .views import ViewEnsemble, check_views

_SPLIT = "run"


@dataclass(frozen=True)
class Step:
    """One step of the episode; ``index`` counts from 1."""

    index: int
    valuation: tuple[str, ...]
    """The propositions true at this step (Symbol: the agent's action; Craft: the world's nine
    and the ``closer_p`` twins the formula reads)."""
    dfa_state: int
    reward: float
    action: str | None = None
    """Craft: the move (``up`` ... ``use``)."""
    robot: tuple[int, int] | None = None
    """Craft: the robot's (row, column) after the step."""
    holding: tuple[str, ...] = ()
    remaining: str | None = None
    """progression models: the formula progressed through this step (what the network reads
    next); ``true`` once the formula is satisfied for good, ``false`` after a violation."""


@dataclass(frozen=True)
class Execution:
    """A typed formula, what the agent was given for it, and the episode it produced."""

    domain: str
    formula: Formula
    served: Formula
    """The tree the network read and the DFA ran: core operators (Craft: then closer-until)."""
    horizon: int
    accept_ratio: float
    steps: tuple[Step, ...]
    accepted: bool
    violation: bool
    start_map: tuple[str, ...] = ()
    """Craft: the map as text rows at the start (``ltl_envs.craft.render.text``)."""
    shortest: int | None = None
    """Craft: the exact planner's shortest solution on this map (-1: no tried map solves it)."""


def execute(
    run: str | Path, text: str, *, seed: int = 0, horizon: int | None = None,
    map_seed: int | None = None, views: int = 1,
) -> Execution:
    """One episode of ``run``'s deterministic policy on the formula ``text`` (Spot syntax).

    ``horizon`` defaults to the run's; ``map_seed`` picks Craft's random maps (default 0), drawn
    like an evaluation's: never a map training used (``novel_maps``). ``views > 1``:
    the agent acts on that many views of the formula at once (:mod:`ltl_agent.views`). User
    errors (unreadable checkpoint, malformed formula, unknown proposition, another domain's
    formula, no accepted trace at the horizon, a map seed for Symbol, views the run cannot have)
    raise this package's, ltl-datagen's or ltl-envs' errors.
    """
    ckpt = load_checkpoint(run)
    domain = get_domain(ckpt.spec.domain)
    horizon = ckpt.spec.horizon if horizon is None else horizon
    if map_seed is not None and domain.name != "craft":
        raise LtlAgentError(f"a map seed is for Craft runs; {run} is a {domain.name} run")
    _check_formula(text, domain, run)
    ckpt.config.configure_torch()
    agent = ckpt.agent()
    check_views(agent, views)
    extra: dict[str, Any] = (
        {"map_seed": map_seed or 0, "novel_maps": True} if domain.name == "craft" else {}
    )
    with tempfile.TemporaryDirectory(prefix="ltl-agent-run-") as tmp:
        path = Path(tmp) / "formula.parquet"
        write_formula_list(path, {_SPLIT: [text]}, domain, horizon)
        corpus = read_corpus(path)
        record = corpus.record(0)
        if record.accepted_count == 0:
            raise LtlAgentError(
                f"formula {text!r} accepts no trace of {horizon} steps, so no agent can satisfy "
                "it; give a satisfiable formula or another --horizon"
            )
        env = make_env(corpus, _SPLIT, 1, model=agent.config.model, spec=agent.spec, seed=seed,
                       autoreset=False, **extra)
        agent.spec.check_compatible(EnvSpec.from_env(env))
        ensemble = (ViewEnsemble(agent, corpus, _SPLIT, views, 1, seed, env_kwargs=extra)
                    if views > 1 else None)
        return _episode(agent, env, record, domain, seed, ensemble)


def _check_formula(text: str, domain: Domain, run: str | Path) -> None:
    """Refuse, in the user's terms, what the env would refuse in a corpus's: a formula of another
    domain (a message about the run, not a list of unknown names), unknown propositions, and a
    formula with no form in the networks' operators (``true``)."""
    props = parse(text).propositions()
    for other in DOMAINS.values():
        if other is not domain and props and props <= set(other.propositions) and not (
            props <= set(domain.propositions)
        ):
            raise DomainMismatchError(
                f"{run} is a {domain.name} run, but {text!r} is a {other.name} formula; give a "
                f"formula over {', '.join(domain.propositions)} or a {other.name} run"
            )
    parse(text, domain).to_core()


@torch.no_grad()
def _episode(
    agent: Agent, env: Any, record: FormulaRecord, domain: Domain, seed: int,
    ensemble: ViewEnsemble | None = None,
) -> Execution:
    obs, info = env.reset(seed=seed)
    if ensemble is not None:
        ensemble.reset(np.array([record.id]), seed=seed + 1, episode_seed=seed)
    craft = domain.name == "craft"
    served = env.run_formula(0)
    alphabet = env.bank.alphabet
    shown = [j for j, p in enumerate(alphabet)
             if p in domain.propositions or p in served.propositions()]
    start_map: tuple[str, ...] = ()
    shortest = None
    if craft:
        from ltl_envs.craft import render
        from ltl_envs.craft import world as W

        start_map, shortest = tuple(render.text(env.scene(0))), int(info["shortest"][0])
    agent.eval()
    state, start, steps = None, np.ones(1, dtype=bool), []
    for t in range(1, env.horizon + 1):
        if ensemble is None:
            action, state = greedy_action(agent, obs, state, start)
        else:
            action = ensemble.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        if ensemble is not None:
            ensemble.advance()
        v = int(info["valuation"][0])
        where: dict[str, Any] = {}
        if craft:
            held = [W.OBJECTS[W.FIXED + k] for k in np.flatnonzero(env.status[0] == 1)]
            where = {"action": W.ACTIONS[int(action[0])], "holding": tuple(held),
                     "robot": tuple(int(x) for x in divmod(int(env.pos[0]), W.SIZE))}
        if env.formula_view == "progressed":
            where["remaining"] = str(_shown_tree(obs, env.vocabulary))
        steps.append(Step(t, tuple(alphabet[j] for j in shown if v >> j & 1),
                          int(info["dfa_state"][0]), float(reward[0]), **where))
        start = np.zeros(1, dtype=bool)
        if terminated[0] or truncated[0]:
            break
    return Execution(
        domain.name, record.formula, served, env.horizon, record.accept_ratio, tuple(steps),
        bool(info["success"][0]), bool(info["violation"][0]), start_map, shortest,
    )


def _shown_tree(obs: dict[str, np.ndarray], vocabulary: dict[str, int]) -> Formula:
    """The formula environment 0's observation arrays hold."""
    names = {v: k for k, v in vocabulary.items()}
    n = int(np.asarray(obs["formula_mask"][0]).sum())
    children = np.asarray(obs["formula_children"][0, :n])
    kinds = [names[int(k)] for k in obs["formula_kinds"][0, :n]]
    return tree_from_arrays(kinds, children[:, 0], children[:, 1])


def report(ex: Execution) -> list[str]:
    """The episode as lines for a terminal: the formula, its ratio, (Craft: the map), one line
    per step (``step [action robot holding] dfa reward {valuation}``), the verdict."""
    craft = ex.domain == "craft"
    lines = [f"formula: {ex.formula}"]
    if ex.served != ex.formula:
        lines.append(f"network reads: {ex.served}")
    meaning = ("accepted traces / all traces over the formula's domain" if craft
               else "a uniformly random agent's success rate")
    lines.append(f"acceptance ratio: {ex.accept_ratio:.6g} at T={ex.horizon} ({meaning})")
    if craft:
        best = ("no tried map solves it" if ex.shortest is not None and ex.shortest < 0
                else f"the planner's shortest solution: {ex.shortest} steps")
        lines += [f"map ({best}):", *(f"  {row}" for row in ex.start_map)]
        lines.append(f"{'step':>4}  {'action':<6} {'robot':<6} {'holding':<14} {'dfa':>3}  "
                     f"{'reward':>6}  valuation")
    else:
        lines.append(f"{'step':>4}  {'dfa':>3}  {'reward':>6}  valuation")
    for s in ex.steps:
        where = ""
        if craft:
            robot = f"({s.robot[0]},{s.robot[1]})" if s.robot else "-"
            where = f"{s.action or '-':<6} {robot:<6} {','.join(s.holding) or '-':<14} "
        remaining = f"  remaining: {s.remaining}" if s.remaining is not None else ""
        lines.append(f"{s.index:>4}  {where}{s.dfa_state:>3}  {s.reward:>+6.2f}  "
                     f"{{{', '.join(s.valuation)}}}{remaining}")
    if ex.accepted:
        verdict = "yes"
    elif ex.violation:
        verdict = f"no (step {len(ex.steps)} made the formula unsatisfiable)"
    else:
        verdict = f"no (the DFA is not accepting after step {len(ex.steps)})"
    lines.append(f"accepted: {verdict}")
    return lines
