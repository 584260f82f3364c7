"""The Craft solvability check ltl-datagen calls while making a Craft corpus.

Registered as the ``craft`` entry point of the ``ltl_datagen.solvability`` group, so ltl-datagen
finds it without importing ltl-envs (DESIGN.md section 3). A formula enters a Craft corpus only if,
with closer-until applied, the exact planner solves it within the horizon on at least one of
``n_maps`` random maps.
"""

from __future__ import annotations

import numpy as np

from ltl_datagen.domains import CRAFT
from ltl_datagen.formula import Formula, parse

from . import rng
from .craft import planner
from .craft import world as W
from .craft.closer import closer_until
from .craft.env import compile_craft


def craft_solvable(formula: Formula | str, *, horizon: int, n_maps: int, seed: int) -> bool:
    """Whether the raw ``formula`` (closer-until applied here) is solvable on one of ``n_maps``
    random maps (a pure function of ``seed``) within ``horizon`` steps."""
    f = parse(formula, CRAFT) if isinstance(formula, str) else formula
    dfa = compile_craft(closer_until(f))
    if dfa.dead[0]:
        return False
    u = rng.draws(np.full(n_maps, seed, dtype=np.uint64), np.arange(n_maps, dtype=np.uint64),
                  rng.STREAM_MAP_CANDIDATE, 26)
    objects, robot, direction = W.sample_maps(u)
    for j in range(n_maps):
        world_map = W.CraftMap(objects[j], int(robot[j]), int(direction[j]))
        if planner.solve(world_map, dfa, horizon) is not None:
            return True
    return False
