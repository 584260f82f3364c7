"""Simulating Craft action sequences with the world's own step function, for the tests that
judge the planner against brute force (test_planner.py) and random search (test_craft.py)."""

from __future__ import annotations

import numpy as np

from ltl_envs.craft import world as W


def rollout(world_map: W.CraftMap, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World ids (n, T + 1) and packed step valuations (n, T) of action sequences (n, T)."""
    n, horizon = actions.shape
    w = W.WorldBatch(np.repeat(world_map.objects[None], n, 0), np.full(n, world_map.robot),
                     np.full(n, world_map.direction), np.zeros((n, W.N_RESOURCES), np.int64))
    ids, vals = [w.world_id()], []
    before = W.features(w)
    for t in range(horizon):
        w = W.step(w, actions[:, t])
        after = W.features(w)
        vals.append(W.transition_valuations(before, after))
        ids.append(w.world_id())
        before = after
    return np.stack(ids, 1), np.stack(vals, 1)


def lasting_acceptance(dfa, vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per trace of valuations (n, T): accepted (n,) and the first step from which it stays
    accepting to the end (n,; -1 where it does not end accepting)."""
    local = dfa.local_valuations(vals, W.ALPHABET)
    n, horizon = vals.shape
    state = np.zeros(n, dtype=np.int64)
    lasting = np.full(n, -1)
    for t in range(horizon):
        state = dfa.table[state, local[:, t]]
        acc = dfa.accepting[state]
        lasting = np.where(acc, np.where(lasting < 0, t + 1, lasting), -1)
    return dfa.accepting[state], lasting
