"""Exact planner: breadth-first search over (world state x DFA state).

Two stages, so that the expensive part is shared by every formula:

1. :func:`world_graph` (per map, formula-independent): every world state reachable from the start
   within the horizon, its successor under each action and the 18-bit valuation of that step.
2. :func:`solve_graph` (per map and DFA): forward, layer ``t`` holds every (world, DFA state)
   reachable in ``t`` steps without entering a dead DFA state (deduplicated, one parent each);
   backward, ``A_t`` is the set of layer-``t`` states from which the trace can stay in accepting
   states through the horizon.

**shortest** is the smallest ``t`` with ``A_t`` non-empty: the earliest step at which the formula
can be satisfied *and kept satisfied* until step T. It is what the reward pays for (+1 per accepting
step) and the yardstick for an agent's optimality gap. A map is solvable iff ``A_T`` is non-empty.
Both stages are exact (no sampling), so "unsolvable" means no action sequence of ``horizon`` steps
is accepted on that map.

:func:`solvable` answers only the yes/no (the corpus generator's Craft check) for several maps at
once, with the same forward layers but no world graph built ahead, no parent pointers and no plan.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ltl_datagen.automaton import DFA
from ltl_datagen.errors import AutomatonTooLarge
from ltl_datagen.lazy_dfa import DEAD, LazyDFA

from . import world as W


@dataclass(frozen=True)
class WorldGraph:
    """Reachable world states of one map: ``next`` (S, 5) int32 (-1 beyond the horizon) and
    ``valuation`` (S, 5) int32 over :data:`~ltl_envs.craft.world.ALPHABET`; state 0 = start."""

    next: np.ndarray
    valuation: np.ndarray


@dataclass(frozen=True)
class Solution:
    """An optimal plan: ``actions`` (horizon,) and the step from which it stays accepting."""

    actions: list[int]
    shortest: int


def world_graph(world_map: W.CraftMap, horizon: int) -> WorldGraph:
    """Breadth-first enumeration of the world states reachable within ``horizon`` steps."""
    index = np.full(W.N_WORLD_IDS, -1, dtype=np.int64)
    objects = world_map.objects[None]
    front = W.WorldBatch(
        objects, np.array([world_map.robot]), np.array([world_map.direction]),
        np.zeros((1, W.N_RESOURCES), dtype=np.int64),
    )
    index[front.world_id()] = 0
    count = 1
    nexts: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    for _ in range(horizon):
        n = front.pos.size
        if n == 0:
            break
        after_w, bits = W.successors(front)
        val = W.pack_bits(bits).reshape(-1)
        ids = after_w.world_id()
        new = index[ids] < 0
        # Number the new ids in first-seen order.
        new_ids = ids[new]
        uniq, first = np.unique(new_ids, return_index=True)
        uniq = uniq[np.argsort(first)]
        index[uniq] = np.arange(count, count + uniq.size)
        count += uniq.size
        nexts.append(index[ids].reshape(n, 5))
        vals.append(val.reshape(n, 5))
        sel = np.isin(ids, uniq)
        _, keep = np.unique(ids[sel], return_index=True)
        keep = np.flatnonzero(sel)[np.sort(keep)]
        # keep is ordered as uniq (first-seen), matching the numbering above.
        front = W.WorldBatch(np.broadcast_to(objects, (keep.size, W.N_OBJECTS)),
                             after_w.pos[keep], after_w.dir[keep], after_w.status[keep])
    nxt = np.full((count, 5), -1, dtype=np.int32)
    valuation = np.zeros((count, 5), dtype=np.int32)
    expanded = sum(x.shape[0] for x in nexts)
    if expanded:
        nxt[:expanded] = np.concatenate(nexts)
        valuation[:expanded] = np.concatenate(vals)
    return WorldGraph(nxt, valuation)


def local_valuations(graph: WorldGraph, dfa: DFA) -> np.ndarray:
    """Each (world, action) step's valuation restricted to the DFA's propositions, (S, 5)."""
    g = dfa.gather_bits(W.ALPHABET)
    v = graph.valuation.astype(np.int64)
    out = np.zeros(v.shape, dtype=np.int64)
    for i, b in enumerate(g.tolist()):
        out |= ((v >> b) & 1) << i
    return out


def solve_graph(graph: WorldGraph, dfa: DFA, horizon: int) -> Solution | None:
    """Optimal plan on one map's world graph, or None if no plan of ``horizon`` steps exists."""
    local = local_valuations(graph, dfa)
    table = dfa.table.astype(np.int64)
    dead, acc = dfa.dead, dfa.accepting
    n_q = dfa.n_states
    stamp = np.empty(graph.next.shape[0] * n_q, dtype=np.int64)
    # Forward layers as (world, q, parent, action, key).
    w = np.zeros(1, dtype=np.int64)
    q = np.zeros(1, dtype=np.int64)
    layers = [(w, q, np.full(1, -1), np.full(1, -1), w * n_q + q)]
    for _ in range(horizon):
        w, q = layers[-1][0], layers[-1][1]
        nw = graph.next[w].astype(np.int64).reshape(-1)
        nq = table[np.repeat(q, 5), local[w].reshape(-1)]
        parent = np.repeat(np.arange(w.size), 5)
        a = np.tile(np.arange(5), w.size)
        alive = ~dead[nq]
        nw, nq, parent, a = nw[alive], nq[alive], parent[alive], a[alive]
        key = nw * n_q + nq
        ar = np.arange(key.size)
        stamp[key] = ar
        first = stamp[key] == ar
        layers.append((nw[first], nq[first], parent[first], a[first], key[first]))
        if not first.any():
            return None
    # Backward: chains[t] = (indices into layer t, successor index into chains[t+1], action).
    a_idx = np.flatnonzero(acc[layers[horizon][1]])
    if a_idx.size == 0:
        return None
    chains = {horizon: (a_idx, a_idx, a_idx)}
    t0 = horizon
    for t in range(horizon - 1, 0, -1):
        w, q = layers[t][0], layers[t][1]
        cand = np.flatnonzero(acc[q])
        if cand.size == 0:
            break
        nxt_keys = layers[t + 1][4][chains[t + 1][0]]
        order = np.argsort(nxt_keys)
        sorted_keys = nxt_keys[order]
        nw = graph.next[w[cand]].astype(np.int64).reshape(-1)
        nq = table[np.repeat(q[cand], 5), local[w[cand]].reshape(-1)]
        key = nw * n_q + nq
        at = np.minimum(np.searchsorted(sorted_keys, key), sorted_keys.size - 1)
        hit = (sorted_keys[at] == key) & (nw >= 0)
        if not hit.any():
            break
        src = np.repeat(cand, 5)[hit]
        a = np.tile(np.arange(5), cand.size)[hit]
        succ = order[at[hit]]
        uniq, first = np.unique(src, return_index=True)
        chains[t] = (uniq, succ[first], a[first])
        t0 = t
    node = int(chains[t0][0][0])
    prefix = []
    for t in range(t0, 0, -1):
        prefix.append(int(layers[t][3][node]))
        node = int(layers[t][2][node])
    actions = prefix[::-1]
    j = 0
    for t in range(t0, horizon):
        actions.append(int(chains[t][2][j]))
        j = int(chains[t][1][j])
    return Solution(actions, t0)


#: Largest layer (map, world state, DFA state) the yes/no search holds; past it the candidate is
#: rejected as :class:`~ltl_datagen.errors.AutomatonTooLarge` (a layer costs about 200 bytes a
#: state in its working arrays: 400 MB at the cap). Layers seen on corpus formulas of up to 20
#: elements: a few thousand states; the bound is 4 maps x ~1,500 reachable world states x the
#: DFA's states.
MAX_SEARCH_STATES = 1 << 21


def _expand(
    objects: np.ndarray, keys: np.ndarray, gather: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Successor keys and local valuations, (K, 5) each, of world keys ``map * N_WORLD_IDS +
    world_id`` (``objects``: each map's object cells; ``gather``: the bit of each DFA proposition
    in :data:`~ltl_envs.craft.world.ALPHABET`): the step and valuations of :func:`world_graph`."""
    which, wid = np.divmod(keys, W.N_WORLD_IDS)
    cell_dir, code = np.divmod(wid, W.N_STATUS)
    pos, direction = np.divmod(cell_dir, 4)
    status = (code[:, None] // W._STATUS_POW[None, :]) % 3
    after, bits = W.successors(W.WorldBatch(objects[which], pos, direction, status))
    val = W.pack_bits(bits).reshape(-1)
    rep = np.repeat(np.arange(keys.size), 5)
    local = np.zeros(val.shape, dtype=np.int64)
    for i, b in enumerate(gather.tolist()):
        local |= ((val >> b) & 1) << i
    nxt = which[rep] * W.N_WORLD_IDS + after.world_id()
    return nxt.reshape(-1, 5), local.reshape(-1, 5)


class _Table:
    """A complete DFA in :class:`~ltl_datagen.lazy_dfa.LazyDFA`'s interface (dead states read
    as ``DEAD``), so that one search serves both."""

    def __init__(self, dfa: DFA) -> None:
        self.dfa = dfa
        self.initial = DEAD if dfa.dead[0] else 0
        self.max_states = dfa.n_states
        self._next = np.where(dfa.dead[dfa.table], DEAD, dfa.table).astype(np.int64)
        n_q = dfa.n_states
        self._sink = dfa.accepting & (dfa.table == np.arange(n_q)[:, None]).all(axis=1)

    def gather_bits(self, alphabet: Sequence[str]) -> np.ndarray:
        return self.dfa.gather_bits(alphabet)

    def step(self, q: np.ndarray, letters: np.ndarray) -> np.ndarray:
        return self._next[q, letters]

    def accepting(self, q: np.ndarray) -> np.ndarray:
        return self.dfa.accepting[q]

    def sink(self, q: np.ndarray) -> np.ndarray:
        return self._sink[q]


def solvable(
    maps: Sequence[W.CraftMap], dfa: DFA | LazyDFA, horizon: int, *,
    formula: str = "the formula",
) -> bool:
    """Whether some map of ``maps`` has a plan of ``horizon`` steps the DFA accepts: exactly
    ``any(solve(m, dfa, horizon) is not None for m in maps)``, decided for a yes/no only.

    Why not :func:`solve` map by map (what the corpus generator did): that builds each map's
    whole world graph, then every layer with parent pointers, then a backward pass for the plan;
    80 ms a formula on 300 formulas of 11-15 elements that reach the Craft check, 17 ms here.
    One forward search runs over (map, world state, DFA state) for all maps at once, layer by
    layer as in :func:`solve_graph`; a world state is stepped only when the search first reaches
    it alive, and the search stops as soon as the answer is known: no live state left (no), or
    an accepting state that every valuation keeps (yes: every state before the horizon has
    successors, and that DFA state stays accepting).

    ``dfa`` may be a :class:`~ltl_datagen.lazy_dfa.LazyDFA`, which builds only the DFA states
    and letters the search reads (what the corpus generator passes: the whole DFA of a Craft
    closer-until formula costs 40x this search); the answer is the same. Raises
    :class:`~ltl_datagen.errors.AutomatonTooLarge` past :data:`MAX_SEARCH_STATES` (naming
    ``formula``), or when a lazy DFA grows past its state cap.
    """
    auto = _Table(dfa) if isinstance(dfa, DFA) else dfa
    if auto.initial == DEAD:
        return False
    n_maps = len(maps)
    objects = np.stack([m.objects for m in maps])
    gather = auto.gather_bits(W.ALPHABET)
    # (world, DFA state) keys: every DFA state is below max_states
    stride = auto.max_states
    succ = np.zeros((n_maps * W.N_WORLD_IDS, 5), dtype=np.int64)
    local = np.zeros((n_maps * W.N_WORLD_IDS, 5), dtype=np.int64)
    known = np.zeros(n_maps * W.N_WORLD_IDS, dtype=bool)
    start = W.WorldBatch(objects, np.array([m.robot for m in maps]),
                         np.array([m.direction for m in maps]),
                         np.zeros((n_maps, W.N_RESOURCES), dtype=np.int64))
    w = np.arange(n_maps) * W.N_WORLD_IDS + start.world_id()
    q = np.full(n_maps, auto.initial, dtype=np.int64)
    for _ in range(horizon):
        if auto.sink(q).any():
            return True
        todo = np.unique(w[~known[w]])
        if todo.size:
            succ[todo], local[todo] = _expand(objects, todo, gather)
            known[todo] = True
        nw = succ[w].reshape(-1)
        nq = auto.step(np.repeat(q, 5), local[w].reshape(-1))
        keep = nq != DEAD
        key = np.unique(nw[keep] * stride + nq[keep])
        if key.size == 0:
            return False
        if key.size > MAX_SEARCH_STATES:
            raise AutomatonTooLarge(formula, "search layer (map, world, DFA state) states",
                                    int(key.size), MAX_SEARCH_STATES)
        w, q = np.divmod(key, stride)
    return bool(auto.accepting(q).any())


def solve(world_map: W.CraftMap, dfa: DFA, horizon: int) -> Solution | None:
    """An optimal plan for one map, or None if no action sequence satisfies the formula."""
    return solve_graph(world_graph(world_map, horizon), dfa, horizon)


def plan(world_map: W.CraftMap, dfa: DFA, horizon: int) -> list[int] | None:
    """An optimal action sequence of length ``horizon`` (see module docstring), or None.

    ``dfa`` must be over the transformed formula's propositions (closer-until applied), e.g.
    ``CraftVectorEnv.bank.dfa(position)`` or :func:`ltl_envs.craft.closer.compile_craft`.
    """
    s = solve(world_map, dfa, horizon)
    return None if s is None else s.actions
