"""Solvable maps per formula, found once and reused (the amortised map resampling).

Map resampling "until the formula is solvable within the horizon" would cost one exact search per
episode. Instead, a :class:`MapBank` holds ``bank_size`` random candidate maps (map ``j`` is a pure
function of ``(map_seed, j)``) with their world graphs, shared by all formulas; a formula's pool is
the first ``pool_size`` maps, in a formula-specific order through the bank, on which the exact
planner solves it (at most ``max_tries`` tried). Each episode then draws one map of its formula's
pool uniformly. ``novel=True`` draws the candidates from a stream disjoint from the training one,
for evaluation on maps the agent never trained on (DESIGN.md, section 5). A formula no tried map
solves is recorded in :attr:`MapBank.unsolvable` (id -> tries) and still served, on a map it cannot
solve, so an evaluation counts it as a failure instead of dropping it from the denominator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ltl_datagen.automaton import DFA

from .. import rng
from . import planner
from . import world as W


@dataclass(frozen=True)
class Pool:
    """Maps of one formula: ``maps`` bank indices (P,), ``shortest`` (P,) (-1: unsolvable),
    ``plans`` (P, horizon) int8 optimal actions (-1 rows when unsolvable)."""

    maps: np.ndarray
    shortest: np.ndarray
    plans: np.ndarray
    tries: int

    @property
    def solvable(self) -> bool:
        return bool(self.shortest[0] >= 0)


class MapBank:
    """Candidate maps with cached world graphs, and per-formula pools of solvable maps."""

    def __init__(
        self, horizon: int, *, bank_size: int = 256, pool_size: int = 16, max_tries: int = 64,
        map_seed: int = 0, novel: bool = False,
    ) -> None:
        self.horizon = horizon
        self.bank_size = bank_size
        self.pool_size = min(pool_size, bank_size)
        self.max_tries = min(max_tries, bank_size)
        self.map_seed = map_seed
        self.novel = novel
        stream = rng.STREAM_NOVEL_MAP_CANDIDATE if novel else rng.STREAM_MAP_CANDIDATE
        u = rng.draws(np.full(bank_size, map_seed, dtype=np.uint64),
                      np.arange(bank_size, dtype=np.uint64), stream, 26)
        self.objects, self.robot, self.direction = W.sample_maps(u)
        self._graphs: dict[int, planner.WorldGraph] = {}
        self.pools: dict[int, Pool] = {}
        self.unsolvable: dict[int, int] = {}
        self.searches = 0

    def map(self, j: int) -> W.CraftMap:
        return W.CraftMap(self.objects[j], int(self.robot[j]), int(self.direction[j]))

    def graph(self, j: int) -> planner.WorldGraph:
        g = self._graphs.get(j)
        if g is None:
            g = self._graphs[j] = planner.world_graph(self.map(j), self.horizon)
        return g

    def pool(self, key: int, dfa: DFA) -> Pool:
        """The pool of formula ``key`` (its corpus row id), built on first use."""
        hit = self.pools.get(key)
        if hit is not None:
            return hit
        offset = int(rng.below(rng.draws(np.array([self.map_seed], np.uint64),
                                         np.array([key], np.uint64), rng.STREAM_MAP, 1),
                               self.bank_size)[0, 0])
        maps, shortest, plans = [], [], []
        tries = 0
        while tries < self.max_tries and len(maps) < self.pool_size:
            j = (offset + tries) % self.bank_size
            tries += 1
            self.searches += 1
            sol = planner.solve_graph(self.graph(j), dfa, self.horizon)
            if sol is not None:
                maps.append(j)
                shortest.append(sol.shortest)
                plans.append(sol.actions)
        if not maps:
            self.unsolvable[key] = tries
            maps, shortest = [offset], [-1]
            plans = [[-1] * self.horizon]
        pool = Pool(np.array(maps), np.array(shortest), np.array(plans, dtype=np.int8), tries)
        self.pools[key] = pool
        return pool
