"""The exact Craft planner against brute force: every action sequence of a short horizon.

At horizon 6 there are 5^6 = 15,625 action sequences, few enough to simulate them all with the
world's own step function. That enumeration is the definition the planner must meet: its world
graph holds exactly the reachable world states with their true successors, a map is solvable iff
some sequence is accepted, ``shortest`` is the least first step of lasting acceptance over the
accepted sequences, and the returned plan is one of those sequences.
"""

from __future__ import annotations

from itertools import product

import numpy as np
import pytest

from ltl_datagen.domains import CRAFT
from ltl_datagen.formula import parse
from ltl_envs.craft import planner
from ltl_envs.craft import world as W
from ltl_envs.craft.closer import closer_until
from ltl_envs.craft.env import compile_craft
from ltl_envs.craft.maps import MapBank

from .craft_runs import lasting_acceptance, rollout

HORIZON = 6
SEQUENCES = np.array(list(product(range(5), repeat=HORIZON)), dtype=np.int64)  # (15625, 6)
BANK = MapBank(HORIZON, bank_size=12)


def _brute_force(world_map: W.CraftMap, dfa) -> tuple[np.ndarray, np.ndarray]:
    """Per sequence of SEQUENCES: accepted (n,) and the first step from which it stays accepting."""
    return lasting_acceptance(dfa, rollout(world_map, SEQUENCES)[1])


def test_world_graph_holds_exactly_the_reachable_states_and_their_steps():
    for j in range(4):
        world_map = BANK.map(j)
        g = planner.world_graph(world_map, HORIZON)
        assert g.next.dtype == np.int32 and g.valuation.dtype == np.int32
        ids, vals = rollout(world_map, SEQUENCES)
        # follow every sequence through the graph from state 0 alongside the simulation
        node = np.zeros(len(SEQUENCES), dtype=np.int64)
        node_ids = {0: {int(ids[0, 0])}}
        depth = {0: 0}
        for t in range(HORIZON):
            a = SEQUENCES[:, t]
            assert (g.valuation[node, a] == vals[:, t]).all()
            node = g.next[node, a].astype(np.int64)
            assert (node >= 0).all()
            for k, wid in zip(node.tolist(), ids[:, t + 1].tolist()):
                node_ids.setdefault(k, set()).add(wid)
                depth[k] = min(depth.get(k, t + 1), t + 1)
        # one node per world state: a function both ways, and every graph state is reached
        assert all(len(s) == 1 for s in node_ids.values())
        reachable = set(np.unique(ids).tolist())
        assert len(node_ids) == g.next.shape[0] == len(reachable)
        assert {next(iter(s)) for s in node_ids.values()} == reachable
        # states first reached at the horizon are not expanded (-1), all others are
        edge = np.array([depth[k] == HORIZON for k in range(g.next.shape[0])])
        assert (g.next[edge] == -1).all() and (g.next[~edge] >= 0).all()
        assert (g.valuation[edge] == 0).all()


FORMULAS = [
    "F gold", "F (gold & F workbench)", "F tree & F factory", "!tree U toolshed",
    "G !bin & F grass", "X X F gem", "F (tree & X toolshed)", "G (F workbench)",
]


@pytest.mark.parametrize("text", FORMULAS)
def test_solution_is_exactly_optimal_against_every_action_sequence(text):
    dfa = compile_craft(closer_until(parse(text, CRAFT)))
    for j in range(BANK.bank_size):
        world_map = BANK.map(j)
        accepted, lasting = _brute_force(world_map, dfa)
        sol = planner.solve(world_map, dfa, HORIZON)
        plan = planner.plan(world_map, dfa, HORIZON)
        yes = planner.solvable([world_map], dfa, HORIZON)
        if not accepted.any():
            assert sol is None and plan is None and not yes
            continue
        assert sol is not None and yes
        assert sol.shortest == lasting[accepted].min()
        assert plan == sol.actions and len(plan) == HORIZON
        row = np.flatnonzero((np.array(plan) == SEQUENCES).all(axis=1))[0]
        assert accepted[row] and lasting[row] == sol.shortest


def test_the_cases_cover_immediate_late_and_impossible_solutions():
    """The formulas above reach shortest 1, shortest > 1 and unsolvable maps (else the exact
    comparisons would leave part of the planner unchecked)."""
    seen, unsolvable = set(), 0
    for text in FORMULAS:
        dfa = compile_craft(closer_until(parse(text, CRAFT)))
        for j in range(BANK.bank_size):
            sol = planner.solve(BANK.map(j), dfa, HORIZON)
            if sol is None:
                unsolvable += 1
            else:
                seen.add(sol.shortest)
    assert 1 in seen and max(seen) >= 4 and unsolvable > 0
