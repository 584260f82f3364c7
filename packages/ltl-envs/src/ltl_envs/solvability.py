"""The Craft solvability check ltl-datagen calls while making a Craft corpus.

Registered as the ``craft`` entry point of the ``ltl_datagen.solvability`` group, so ltl-datagen
finds it without importing ltl-envs (DESIGN.md section 3). A formula enters a Craft corpus only if,
with closer-until applied, the exact planner solves it within the horizon on at least one of
``n_maps`` random maps.

The search is :func:`~ltl_envs.craft.planner.solvable`: one forward search over all maps for a
yes/no, which decides exactly what ``planner.solve(map, dfa, horizon) is not None`` on each map
decided (a test checks it on random formulas). Its automaton is a
:class:`~ltl_datagen.lazy_dfa.LazyDFA`, which builds only the DFA states and letters the search
reads: the whole minimal DFA of a test-16-20 closer-until formula took 0.39 s on average (150
corpus formulas, under cProfile), the search 10 ms, and most candidates that reach the check
are unsolvable. A formula that passes still has its whole DFA built, since the environments run
it: a formula whose DFA is over the caps of :mod:`ltl_datagen.automaton` never enters a corpus.

A formula whose search would pass the memory cap :data:`~ltl_envs.craft.planner.MAX_SEARCH_STATES`
raises :class:`~ltl_datagen.errors.AutomatonTooLarge` from here, for the generator to count under
its own reason: it is neither solvable nor known to be unsolvable.
"""

from __future__ import annotations

import numpy as np

from ltl_datagen.automaton import compile_formula
from ltl_datagen.domains import CRAFT
from ltl_datagen.errors import AutomatonTooLarge
from ltl_datagen.formula import Formula, parse
from ltl_datagen.lazy_dfa import LazyDFA

from . import rng
from .craft import planner
from .craft import world as W
from .craft.closer import closer_until
from .craft.env import compile_craft, craft_propositions


def candidate_maps(n_maps: int, seed: int) -> list[W.CraftMap]:
    """The ``n_maps`` random maps a formula is checked on (a pure function of ``seed``)."""
    u = rng.draws(np.full(n_maps, seed, dtype=np.uint64), np.arange(n_maps, dtype=np.uint64),
                  rng.STREAM_MAP_CANDIDATE, 26)
    objects, robot, direction = W.sample_maps(u)
    return [W.CraftMap(objects[j], int(robot[j]), int(direction[j])) for j in range(n_maps)]


def craft_solvable(formula: Formula | str, *, horizon: int, n_maps: int, seed: int) -> bool:
    """Whether the raw ``formula`` (any Spot operators; core form and closer-until applied here)
    is solvable on one of ``n_maps`` random maps (a pure function of ``seed``) within ``horizon``
    steps.

    Raises :class:`~ltl_datagen.errors.AutomatonTooLarge` when the search is over its memory
    cap, or when a solvable formula's whole DFA is over the automaton caps (see the module
    docstring).
    """
    f = parse(formula, CRAFT) if isinstance(formula, str) else formula
    # closer-until needs operands of one polarity (-> <-> xor R W M X[!] have none as typed);
    # a formula already in core operators is returned as is
    core = f.to_core()
    transformed = closer_until(core)
    maps = candidate_maps(n_maps, seed)
    # closer-until only weakens a formula (a positive p becomes closer_p U p, which p implies), so
    # a plan for the formula as written is one for its transform: the written formula's small DFA
    # (the one the hardness filter built) answers yes for many solvable formulas without the
    # search over the transform; no, or a search over its cap, leaves the answer to the transform
    try:
        solved = planner.solvable(maps, compile_formula(core, craft_propositions(core)), horizon)
    except AutomatonTooLarge:
        solved = False
    if not solved:
        lazy = LazyDFA(transformed, craft_propositions(transformed))
        solved = planner.solvable(maps, lazy, horizon, formula=str(f))
    if solved:
        # the environments run the transform's whole DFA: a formula enters a corpus only if that
        # builds within the caps (AutomatonTooLarge, counted as over the cap, otherwise)
        compile_craft(transformed)
    return solved
