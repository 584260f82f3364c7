"""The batched tree network equals the per-formula, per-node reference, and mirrors Spot's parse."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from agent_helpers import MIXED, small_config, symbol_spec, tree_obs

from ltl_agent import tree as tree_module
from ltl_agent.errors import UnsupportedOperatorError
from ltl_agent.models import build_agent
from ltl_agent.tree import ReferenceTree, make_plan
from ltl_datagen import parse


def _run(
    agent, batched: bool, steps: list[tuple[list[str], np.ndarray]], feats: list[torch.Tensor]
):
    """Root states for a sequence of steps; formulas may change where ``start`` is set."""
    ref = ReferenceTree(agent.tree)
    state = None
    roots = []
    for (formulas, start), f in zip(steps, feats):
        obs = tree_obs(formulas)
        if batched:
            plan = agent.tree.plan(
                obs["formula_kinds"], obs["formula_children"], obs["formula_mask"], state, start
            )
            root, state = agent.tree(f, plan, state)
        else:
            root, state = ref.step(
                f, obs["formula_kinds"], obs["formula_children"], obs["formula_mask"], state, start
            )
        roots.append(root)
    return torch.stack(roots)


def _recording(method, calls: list[str]):
    """``method``, appending its name to ``calls`` at every call."""

    def wrapper(*args, **kwargs):
        calls.append(method.__name__)
        return method(*args, **kwargs)

    return wrapper


@pytest.mark.parametrize("batching", ["fused", "kind", "auto"])
@pytest.mark.parametrize("model,layers", [("ours", 1), ("ours", 2), ("ours", 3), ("no-time", 1)])
def test_batched_tree_matches_reference_outputs_and_gradients(model, layers, batching,
                                                               monkeypatch):
    torch.manual_seed(0)
    agent = build_agent(symbol_spec(), small_config(model=model, layers=layers))
    agent.tree.batching = batching
    n = len(MIXED)
    rng = np.random.default_rng(0)
    steps = []
    formulas = list(MIXED)
    for t in range(5):
        start = np.ones(n, bool) if t == 0 else rng.random(n) < 0.3
        formulas = [
            MIXED[(i + t) % n] if s and t else f for i, (f, s) in enumerate(zip(formulas, start))
        ]
        steps.append((list(formulas), start))
    feats = [torch.randn(n, 5) for _ in steps]
    used_impl: list[str] = []
    if batching == "auto":  # a threshold inside the steps' node counts: both implementations run,
        # one after the other, and hand each other their state
        live = [int(((o["formula_mask"] != 0) & (o["formula_kinds"] > 0)).sum())
                for o in (tree_obs(fs) for fs, _ in steps)]
        assert min(live) < max(live)
        monkeypatch.setattr(tree_module, "AUTO_KIND_NODES", max(live))
        for name in ("forward_fused", "forward_groups"):
            monkeypatch.setattr(agent.tree, name, _recording(getattr(agent.tree, name), used_impl))

    out_b = _run(agent, True, steps, feats)
    if batching == "auto":
        assert set(used_impl) == {"forward_fused", "forward_groups"}
    grads_b = torch.autograd.grad(out_b.square().sum(), list(agent.tree.parameters()),
                                  allow_unused=True)
    out_r = _run(agent, False, steps, feats)
    grads_r = torch.autograd.grad(out_r.square().sum(), list(agent.tree.parameters()),
                                  allow_unused=True)
    torch.testing.assert_close(out_b, out_r, rtol=1e-5, atol=1e-6)
    used = 0
    for gb, gr in zip(grads_b, grads_r):
        assert (gb is None) == (gr is None)
        if gb is not None:
            torch.testing.assert_close(gb, gr, rtol=1e-4, atol=1e-6)
            used += 1
    assert used > 10  # most sub-networks took part


def test_state_carries_over_time_only_in_recurrent_model():
    torch.manual_seed(0)
    obs = tree_obs(["F a", "a U b"])
    for model, expect_change in (("ours", True), ("no-time", False)):
        agent = build_agent(symbol_spec(), small_config(model=model))
        f = torch.ones(2, 5)
        plan = agent.tree.plan(obs["formula_kinds"], obs["formula_children"], obs["formula_mask"],
                               None, np.ones(2, bool))
        r1, s = agent.tree(f, plan, None)
        plan2 = agent.tree.plan(obs["formula_kinds"], obs["formula_children"],
                                obs["formula_mask"], s, np.zeros(2, bool))
        r2, _ = agent.tree(f, plan2, s)
        assert (not torch.allclose(r1, r2)) == expect_change


@pytest.mark.parametrize("text", ["G(a | b) & (c U d) & F e", "!(a U (b | X c))", "F(a & F b)"])
def test_network_tree_is_spots_parse(text):
    """Rebuild a formula from what the batched network actually runs (each node's sub-network and
    the positions its inputs are gathered from): it is the parse, and Spot reads it as the same
    formula that defines the automaton."""
    import spot

    from ltl_datagen.formula import ap, node

    f = parse(text)
    obs = tree_obs(["F a", text])  # a second formula, so positions are not trivially 0..n-1
    agent = build_agent(symbol_spec(), small_config())
    plan = agent.tree.plan(obs["formula_kinds"], obs["formula_children"], obs["formula_mask"],
                           None, np.ones(2, bool))
    kind_of, height_of = {}, {}
    for start, end, mod, height in plan.groups:
        for p in range(start, end):
            kind_of[p], height_of[p] = agent.tree.module_names[mod], height

    def rebuild(p: int):
        name = kind_of[p]
        arity = agent.tree._net_list[agent.tree.module_names.index(name)].arity
        kids = [int(plan.children[p, j]) for j in range(arity)]
        assert all(height_of[k] < height_of[p] for k in kids)  # children run first
        return ap(name) if arity == 0 else node(name, *(rebuild(k) for k in kids))

    net_formula = rebuild(int(plan.root[1]))
    assert net_formula == f
    assert net_formula.to_spot() == spot.formula(text)
    assert len(kind_of) == len(list(f.walk())) + 2  # every node exactly once ("F a" has 2)
    assert height_of[int(plan.root[1])] == f.depth  # levels = the parse's height


@pytest.mark.parametrize("text,op", [("a R b", "R"), ("a -> F b", "->"), ("G(a <-> b)", "<->")])
def test_operator_without_subnetwork_is_a_clear_error(text, op):
    agent = build_agent(symbol_spec(), small_config())
    obs = tree_obs(["F a", text])
    with pytest.raises(UnsupportedOperatorError, match=f"'{op}'.*no sub-network"):
        make_plan(obs["formula_kinds"], obs["formula_children"], obs["formula_mask"],
                  agent.tree.kind_to_module, agent.tree.module_arity, agent.tree.kind_names,
                  None, np.ones(2, bool))
    flat = build_agent(symbol_spec(), small_config(model="no-structure"))
    with pytest.raises(UnsupportedOperatorError, match=f"'{op}'"):
        flat(dict(obs, valuation=np.zeros((2, 5), np.int8)), None, np.ones(2, bool))
