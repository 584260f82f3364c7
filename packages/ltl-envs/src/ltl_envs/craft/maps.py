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

Pools are kept on disk between processes (``pools/`` in :mod:`ltl_datagen.dfa_cache`'s folder;
``LTL_DFA_CACHE=off`` disables both): building them is a planner search per candidate map, and a
``--resume`` or an evaluation of a Craft run used to spend its first minutes rebuilding the pools
of the same formulas. A pool is a function of the formula's DFA, the bank's settings, the
formula's id and the code of the world, the planner and this module; the file's name and its
checked ``identity`` are a hash of all of them, so editing any of that code invalidates every
stored pool instead of serving a stale one.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from ltl_datagen import dfa_cache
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
        """The pool of formula ``key`` (its corpus row id), built on first use (or read from the
        disk cache)."""
        hit = self.pools.get(key)
        if hit is not None:
            return hit
        folder = dfa_cache.cache_dir()
        if folder is None:
            pool = self._search(key, dfa)
        else:
            identity = self._identity(key, dfa)
            path = folder / "pools" / f"{identity[:32]}.npz"
            pool = self._read(path, identity) if path.exists() else None
            if pool is None:
                pool = self._search(key, dfa)
                dfa_cache.store_arrays(path, {
                    "identity": np.array(identity), "maps": pool.maps,
                    "shortest": pool.shortest, "plans": pool.plans,
                    "tries": np.array(pool.tries),
                })
        if not pool.solvable:
            self.unsolvable[key] = pool.tries
        self.pools[key] = pool
        return pool

    def _identity(self, key: int, dfa: DFA) -> str:
        h = hashlib.sha256(_code_version().encode())
        h.update(repr((self.horizon, self.bank_size, self.pool_size, self.max_tries,
                       self.map_seed, self.novel, int(key), dfa.propositions,
                       dfa.table.shape)).encode())
        h.update(np.ascontiguousarray(dfa.table, dtype=np.int32).tobytes())
        h.update(np.ascontiguousarray(dfa.accepting, dtype=bool).tobytes())
        return h.hexdigest()

    def _read(self, path: Path, identity: str) -> Pool | None:
        z = dfa_cache.load_arrays(path, identity)
        if z is None:
            return None
        try:
            maps, shortest, plans = (z[k] for k in ("maps", "shortest", "plans"))
            tries = int(z["tries"])
            ok = (maps.ndim == 1 and 0 < maps.size <= self.pool_size
                  and shortest.shape == maps.shape and plans.shape == (maps.size, self.horizon)
                  and ((maps >= 0) & (maps < self.bank_size)).all() and 0 < tries <= self.max_tries)
        except (KeyError, TypeError, ValueError):
            ok = False
        if not ok:
            warnings.warn(f"cache file {path}: not a map pool of this bank; recomputing it",
                          stacklevel=3)
            return None
        return Pool(maps.astype(np.int64), shortest.astype(np.int64), plans.astype(np.int8),
                    tries)

    def _search(self, key: int, dfa: DFA) -> Pool:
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
            maps, shortest = [offset], [-1]
            plans = [[-1] * self.horizon]
        return Pool(np.array(maps, dtype=np.int64), np.array(shortest, dtype=np.int64),
                    np.array(plans, dtype=np.int8), tries)


@cache
def _code_version() -> str:
    """A hash of the code a pool is computed by (world rules, map sampling, planner, this
    module), so that a stored pool is never served by code that would compute another."""
    h = hashlib.sha256()
    for module in (W, planner, rng):
        h.update(Path(module.__file__).read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()
