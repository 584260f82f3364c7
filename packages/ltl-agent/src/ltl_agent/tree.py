"""The compositional network of the paper's Fig. 2, evaluated for a whole batch of formulas at once.

One sub-network per operator and per proposition type, shared by every node of that type in every
formula. At each time step every node reads

* the co-trained observation features (the same for all nodes of one environment),
* the *down* message its parent emitted at the previous step (zeros for the root), and
* the *up* messages its children emitted at this step (so a step runs bottom-up),

updates its own recurrent state, and emits new up/down messages through one linear layer. The
root's top-layer state feeds the actor and critic.

Batching (DESIGN.md section 6): a :class:`TreePlan` sorts the live nodes of all environments by
(height, kind). Nodes of one height only depend on lower heights, and nodes of one kind share
weights, so each (height, kind) group is ONE sub-network call on gathered inputs; outputs stay in
that sorted order, which is where the next group (or the next step) gathers them from. There is no
Python loop over environments or nodes, only over the (few dozen) groups.

:class:`ReferenceTree` evaluates the same modules one node of one formula at a time, in the most
direct way; the tests check that both give the same outputs and gradients, and the benchmark
reports the speed ratio.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .errors import UnsupportedOperatorError

#: Operators the model has sub-networks for: exactly those the formula generator produces.
OPERATOR_ARITY: dict[str, int] = {"!": 1, "X": 1, "F": 1, "G": 1, "&": 2, "|": 2, "U": 2}


class NodeNet(nn.Module):
    """The sub-network of one node type: a GRU stack (or, for "no time", a feed-forward stack).

    ``in = features + message (down from the parent) + arity * message (up from the children)``.
    One linear layer on the flattened state of all layers makes both outgoing messages, as the
    authors' ``out_linear`` (original-code.md section 6.1), split into its up and down halves.
    """

    def __init__(
        self, features: int, arity: int, hidden: int, layers: int, message: int, recurrent: bool
    ) -> None:
        super().__init__()
        self.arity = arity
        self.recurrent = recurrent
        self.hidden = hidden
        self.layers = layers
        in_size = features + message * (1 + arity)
        sizes = [in_size] + [hidden] * (layers - 1)
        if recurrent:
            self.cells = nn.ModuleList(nn.GRUCell(s, hidden) for s in sizes)
            for cell in self.cells:
                nn.init.orthogonal_(cell.weight_ih)
                nn.init.orthogonal_(cell.weight_hh)
                nn.init.zeros_(cell.bias_ih)
                nn.init.zeros_(cell.bias_hh)
        else:
            self.cells = nn.ModuleList(nn.Linear(s, hidden) for s in sizes)
        self.out = nn.Linear(hidden * layers, 2 * message)
        self.message = message

    def forward(
        self, x: torch.Tensor, h_prev: torch.Tensor, down: bool = True
    ) -> tuple[torch.Tensor, ...]:
        """``x`` (B, in), ``h_prev`` (B, layers, hidden) -> (h (B, layers, hidden), up, down).

        ``down=False`` (for nodes without children, whose down message nobody reads) computes
        only the up half of the output layer and returns zeros as the down message.
        """
        states = []
        inp = x
        # unbind, not one select per layer: its backward stacks instead of zero-filling per layer
        h_layers = h_prev.unbind(1) if self.layers > 1 else (h_prev.squeeze(1),)
        for layer, cell in enumerate(self.cells):
            if self.recurrent:
                inp = cell(inp, h_layers[layer])
            else:
                inp = torch.tanh(cell(inp))
            states.append(inp)
        if len(states) == 1:  # the same numbers as the general case, two ops fewer
            h, flat = inp.unsqueeze(1), inp
        else:  # (B, layers * hidden) viewed as (B, layers, hidden): one copy, not two
            flat = torch.cat(states, 1)
            h = flat.view(flat.shape[0], self.layers, self.hidden)
        if not down:
            s = self.message
            up = F.linear(flat, self.out.weight[:s], self.out.bias[:s])
            return h, up, up.new_zeros(up.shape)
        up, dn = self.out(flat).split(self.message, dim=1)
        return h, up, dn


@dataclass
class TreePlan:
    """Index arrays that schedule one time step of a batch of trees (see module docstring).

    Positions refer to the live nodes sorted by (height, module); ``pad`` (= number of live nodes)
    is the position of an all-zero row appended to every state tensor.
    """

    n_envs: int
    max_nodes: int
    groups: list[tuple[int, int, int, int]]
    """(start, end, module, height) of each group, in sorted order."""
    env: torch.Tensor
    """(n,) environment of each sorted node: gathers its observation features."""
    children: torch.Tensor
    """(n, 2) sorted positions of each node's children (-1 where absent)."""
    prev_self: torch.Tensor
    """(n,) position of the same node in the previous step's state (pad at an episode start)."""
    prev_parent: torch.Tensor
    """(n,) position of the node's parent in the previous step's state (pad for roots/starts)."""
    root: torch.Tensor
    """(N,) sorted position of each environment's root."""
    slot_pos: np.ndarray
    """(N * max_nodes,) sorted position of every slot (pad where empty); the next plan reads it."""
    levels: list[tuple[int, int, torch.Tensor, torch.Tensor, torch.Tensor]] | None = None
    """Per height: (start, end, rows (G, P) padded with end-start, modules (G,), unpad (n_l,)) --
    the level's groups stacked for one batched-matmul call over all its kinds."""
    level_children: list[tuple[torch.Tensor, list[int]]] | None = None
    """Per height: sorted positions of the children of its nodes (each node's own children in
    order, groups in order; leaves have none) and the number of them per group."""
    slot_info: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
    """Per slot (N, M): live, module, height, parent slot -- reused where trees did not change."""
    trees: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    """The (kinds, children, mask) arrays this plan was made for."""

    @property
    def pad(self) -> int:
        return int(self.env.shape[0])


def node_heights(children: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Height of every node (leaves 0) for a batch of pre-order trees, vectorised over the batch."""
    n, m = valid.shape
    has = children >= 0
    safe_m = np.where(has, children, m)
    if (safe_m > np.arange(m)[None, :, None]).all():
        # pre-order (children after their parent): one sweep from the last slot to the first
        height = np.zeros((n, m + 1), dtype=np.int64)
        height[:, m] = -1  # a missing child
        rows = np.arange(n)
        for i in range(m - 1, -1, -1):
            c = safe_m[:, i]
            h = np.maximum(height[rows, c[:, 0]], height[rows, c[:, 1]]) + 1
            height[:, i] = np.where(valid[:, i], h, 0)
        return height[:, :m]
    height = np.zeros((n, m), dtype=np.int64)
    safe = np.where(has, children, 0).astype(np.int64)
    for _ in range(m):
        ch = np.take_along_axis(height, safe.reshape(n, m * 2), axis=1)
        ch = np.where(has.reshape(n, m * 2), ch, -1).reshape(n, m, 2)
        new = np.where(valid, ch.max(axis=2) + 1, 0)
        if np.array_equal(new, height):
            break
        height = new
    return height


def make_plan(
    kinds: np.ndarray,
    children: np.ndarray,
    mask: np.ndarray,
    kind_to_module: np.ndarray,
    module_arity: np.ndarray,
    kind_names: Sequence[str],
    prev: TreePlan | None,
    episode_start: np.ndarray,
) -> TreePlan:
    """Schedule one step for observation arrays ``kinds``/``children``/``mask`` (N, M[, 2]).

    ``episode_start[i]`` says environment ``i`` begins a new episode (maybe a new formula), so its
    nodes start from zero state instead of reading ``prev``.
    """
    kinds = np.asarray(kinds, dtype=np.int64)
    children = np.asarray(children, dtype=np.int64)
    mask = np.asarray(mask)
    n_envs, m = kinds.shape
    episode_start = np.asarray(episode_start, dtype=bool)
    # Trees only change where an episode starts: reuse the previous plan's per-slot analysis for
    # every other environment (checked, so a caller that changes trees anyway stays correct).
    reuse = (
        prev is not None and prev.slot_info is not None and prev.n_envs == n_envs
        and prev.max_nodes == m
    )
    if reuse:
        keep = ~episode_start
        pk, pc, pm = prev.trees  # type: ignore[misc]
        reuse = (
            np.array_equal(kinds[keep], pk[keep]) and np.array_equal(children[keep], pc[keep])
            and np.array_equal(mask[keep], pm[keep])
        )
    if reuse:
        valid, module, height, parent = (a.copy() for a in prev.slot_info)  # type: ignore[union-attr]
        redo = np.flatnonzero(episode_start)
        if redo.size:
            v, mo, he, pa = _slot_info(
                kinds[redo], children[redo], mask[redo], redo, kind_to_module, module_arity,
                kind_names,
            )
            valid[redo], module[redo], height[redo], parent[redo] = v, mo, he, pa
    else:
        valid, module, height, parent = _slot_info(
            kinds, children, mask, np.arange(n_envs), kind_to_module, module_arity, kind_names
        )
    slot_info = (valid, module, height, parent)
    live = np.flatnonzero(valid.reshape(-1))
    module = module.reshape(-1)
    height = height.reshape(-1)
    n_mod = int(module_arity.shape[0])
    key = height[live] * n_mod + module[live]
    order_idx = np.argsort(key, kind="stable")
    order = live[order_idx]
    skey = key[order_idx]
    n = order.shape[0]
    slot_pos = np.full(n_envs * m, n, dtype=np.int64)
    slot_pos[order] = np.arange(n)

    cuts = np.flatnonzero(np.diff(skey)) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [n]])
    groups = [
        (int(s), int(e), int(skey[s] % n_mod), int(skey[s] // n_mod)) for s, e in zip(starts, ends)
    ]

    env = order // m
    base = (env * m)[:, None]
    ch = children.reshape(-1, 2)[order]
    child_pos = np.where(ch >= 0, slot_pos[base + np.maximum(ch, 0)], -1)

    flat_parent = parent.reshape(-1)[order]

    if prev is None:
        prev_pad = 0
        prev_self = np.zeros(n, dtype=np.int64)
        prev_parent = np.zeros(n, dtype=np.int64)
    else:
        prev_pad = prev.pad
        fresh = episode_start[env]
        prev_self = np.where(fresh, prev_pad, prev.slot_pos[order])
        has_parent = (flat_parent >= 0) & ~fresh
        prev_parent = np.where(
            has_parent, prev.slot_pos[env * m + np.maximum(flat_parent, 0)], prev_pad
        )
    root = slot_pos[np.arange(n_envs) * m]

    def t(a: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(a, dtype=np.int64))

    levels = []
    level_children = []
    heights = np.array([g[3] for g in groups])
    for h in np.unique(heights):
        members = [groups[i] for i in np.flatnonzero(heights == h)]
        ls, le = members[0][0], members[-1][1]
        width = max(e - s for s, e, _, _ in members)
        rows = np.full((len(members), width), le - ls, dtype=np.int64)
        unpad = np.empty(le - ls, dtype=np.int64)
        for g, (s, e, _, _) in enumerate(members):
            rows[g, : e - s] = np.arange(s - ls, e - ls)
            unpad[s - ls : e - ls] = g * width + np.arange(e - s)
        mods = np.array([mod for _, _, mod, _ in members], dtype=np.int64)
        levels.append((int(ls), int(le), t(rows), t(mods), t(unpad)))
        # the children of the level's nodes, group by group, only as many as each node has
        arities = [int(module_arity[mod]) for _, _, mod, _ in members]
        idx = [child_pos[s:e, :a].reshape(-1) for (s, e, _, _), a in zip(members, arities)]
        level_children.append(
            (t(np.concatenate(idx)), [(e - s) * a for (s, e, _, _), a in zip(members, arities)])
        )

    return TreePlan(
        n_envs=n_envs, max_nodes=m, groups=groups, env=t(env), children=t(child_pos),
        prev_self=t(prev_self), prev_parent=t(prev_parent), root=t(root), slot_pos=slot_pos,
        levels=levels, level_children=level_children, slot_info=slot_info,
        trees=(kinds.copy(), children.copy(), mask.copy()),
    )


def _slot_info(
    kinds: np.ndarray,
    children: np.ndarray,
    mask: np.ndarray,
    env_ids: np.ndarray,
    kind_to_module: np.ndarray,
    module_arity: np.ndarray,
    kind_names: Sequence[str],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Check the trees of some environments (``env_ids``, for messages) and return per slot
    (rows, M): live, module (-1 where empty), height and parent slot (-1 for roots/empty)."""
    n_rows, m = kinds.shape
    valid = (mask != 0) & (kinds > 0)
    if not valid[:, 0].all():
        bad = int(env_ids[np.flatnonzero(~valid[:, 0])[0]])
        raise UnsupportedOperatorError(f"environment {bad}: observation has an empty formula tree")
    flat_kinds = kinds.reshape(-1)
    live = np.flatnonzero(valid.reshape(-1))
    module = np.full(flat_kinds.shape, -1, dtype=np.int64)
    lk = flat_kinds[live]
    known = lk < len(kind_to_module)
    unsupported = ~known | (kind_to_module[np.where(known, lk, 0)] < 0)
    if unsupported.any():
        bad = int(lk[unsupported][0])
        name = kind_names[bad] if bad < len(kind_names) else f"#{bad}"
        raise UnsupportedOperatorError(
            f"the formula uses {name!r}, for which the model has no sub-network (it has: "
            f"{', '.join(n for n, k in zip(kind_names, kind_to_module) if k >= 0)}); "
            "rewrite the formula with ! & | X F G U (ltl_datagen's Formula.to_core() does)"
        )
    module[live] = kind_to_module[lk]
    arity = (children >= 0).sum(axis=2).reshape(-1)
    if (arity[live] != module_arity[module[live]]).any():
        raise UnsupportedOperatorError("a formula tree node has the wrong number of children")
    height = node_heights(children, valid)
    parent = np.full((n_rows, m), -1, dtype=np.int64)
    rows = np.repeat(np.arange(n_rows)[:, None], m, axis=1)
    cols = np.repeat(np.arange(m)[None, :], n_rows, axis=0)
    for j in range(2):
        c = children[:, :, j]
        ok = (c >= 0) & valid
        parent[rows[ok], c[ok]] = cols[ok]
    return valid, module.reshape(n_rows, m), height, parent


@dataclass
class TreeState:
    """Recurrent state of a batch of trees after one step, in that step's sorted order."""

    hidden: torch.Tensor
    """(n + 1, layers, hidden): every live node's state, plus a zero pad row."""
    down: torch.Tensor
    """(n + 1, message): every live node's message to its children at the next step, plus pad."""
    plan: TreePlan

    def detach(self) -> TreeState:
        return TreeState(self.hidden.detach(), self.down.detach(), self.plan)


class TreeNetwork(nn.Module):
    """All sub-networks of the compositional model plus the batched evaluation of trees."""

    def __init__(
        self,
        vocabulary: dict[str, int],
        propositions: Sequence[str],
        features: int,
        hidden: int,
        layers: int,
        message: int,
        recurrent: bool = True,
    ) -> None:
        super().__init__()
        self.vocabulary = dict(vocabulary)
        self.fused = False
        self._features = features
        self.hidden = hidden
        self.layers = layers
        self.message = message
        self.recurrent = recurrent
        names = [*OPERATOR_ARITY, *propositions]
        missing = [p for p in names if p not in vocabulary]
        if missing:
            raise UnsupportedOperatorError(f"vocabulary lacks node kinds {missing}")
        self.module_names = names
        self.nets = nn.ModuleDict()
        for name in names:
            arity = OPERATOR_ARITY.get(name, 0)
            self.nets[_key(name)] = NodeNet(features, arity, hidden, layers, message, recurrent)
        size = max(vocabulary.values()) + 1
        kind_to_module = np.full(size, -1, dtype=np.int64)
        kind_names = ["<pad>"] * size
        for name, kid in vocabulary.items():
            kind_names[kid] = name
        for i, name in enumerate(names):
            kind_to_module[vocabulary[name]] = i
        self.kind_to_module = kind_to_module
        self.kind_names = kind_names
        self.module_arity = np.array([OPERATOR_ARITY.get(n, 0) for n in names], dtype=np.int64)
        self._net_list = [self.nets[_key(n)] for n in names]

    def plan(
        self,
        kinds: np.ndarray,
        children: np.ndarray,
        mask: np.ndarray,
        prev: TreeState | None,
        episode_start: np.ndarray,
    ) -> TreePlan:
        return make_plan(
            kinds, children, mask, self.kind_to_module, self.module_arity, self.kind_names,
            None if prev is None else prev.plan, episode_start,
        )

    def forward(
        self, features: torch.Tensor, plan: TreePlan, prev: TreeState | None
    ) -> tuple[torch.Tensor, TreeState]:
        """One time step: ``features`` (N, F) -> root states (N, hidden) and the new state."""
        if self.fused:
            return self.forward_levels(features, plan, prev)
        return self.forward_groups(features, plan, prev)

    def stacked_weights(self) -> dict[str, list[torch.Tensor]]:
        """Every kind's weights stacked along a leading kind axis, first-layer inputs zero-padded
        to the binary size (a missing child's input slot is zero, so the padding is inert)."""
        din = self._features + 3 * self.message
        out: dict[str, list[torch.Tensor]] = {"w_ih": [], "b_ih": [], "w_hh": [], "b_hh": []}
        for layer in range(self.layers):
            cells = [net.cells[layer] for net in self._net_list]
            if self.recurrent:
                w = [c.weight_ih for c in cells]
                out["w_hh"].append(torch.stack([c.weight_hh for c in cells]))
                out["b_hh"].append(torch.stack([c.bias_hh for c in cells]))
                out["b_ih"].append(torch.stack([c.bias_ih for c in cells]))
            else:
                w = [c.weight for c in cells]
                out["b_ih"].append(torch.stack([c.bias for c in cells]))
            if layer == 0:
                w = [F.pad(x, (0, din - x.shape[1])) for x in w]
            out["w_ih"].append(torch.stack(w))
        out["w_out"] = [torch.stack([net.out.weight for net in self._net_list])]
        out["b_out"] = [torch.stack([net.out.bias for net in self._net_list])]
        return out

    def forward_levels(
        self, features: torch.Tensor, plan: TreePlan, prev: TreeState | None
    ) -> tuple[torch.Tensor, TreeState]:
        """Same as :meth:`forward_groups`, but each height level is ONE batched matmul per layer
        over all its kinds (``torch.baddbmm`` on per-kind weights gathered by kind): far fewer,
        larger ops, which is what a CPU needs for small sub-networks."""
        assert plan.levels is not None
        n, S, H, L = plan.pad, self.message, self.hidden, self.layers
        w = self.stacked_weights()
        x_obs = features.index_select(0, plan.env)
        recurrent = prev is not None and self.recurrent
        h_prev = prev.hidden.index_select(0, plan.prev_self) if recurrent else None
        d_in = (prev.down.index_select(0, plan.prev_parent) if recurrent
                else features.new_zeros(n, S))
        hs: list[torch.Tensor] = []
        ups: list[torch.Tensor] = []
        downs: list[torch.Tensor] = []
        for ls, le, rows, mods, unpad in plan.levels:
            nl = le - ls
            parts = [x_obs[ls:le], d_in[ls:le]]
            if ups:  # operators; the leaves (height 0) have no child inputs at all
                up_all = torch.cat([*ups, features.new_zeros(1, S)], 0)
                ch = plan.children[ls:le]
                ch = torch.where(ch < 0, torch.full_like(ch, up_all.shape[0] - 1), ch)
                parts.append(up_all.index_select(0, ch.reshape(-1)).reshape(nl, 2 * S))
            x = torch.cat(parts, 1)
            din = x.shape[1]
            x = torch.cat([x, x.new_zeros(1, x.shape[1])], 0)[rows]  # (G, P, din)
            if h_prev is not None:
                hp = torch.cat([h_prev[ls:le], h_prev.new_zeros(1, L, H)], 0)[rows]
            else:
                hp = None
            states = []
            inp = x
            for layer in range(L):
                w_ih = w["w_ih"][layer][mods]
                if layer == 0 and din < w_ih.shape[2]:
                    w_ih = w_ih[:, :, :din]
                gi = torch.baddbmm(w["b_ih"][layer][mods].unsqueeze(1), inp, w_ih.transpose(1, 2))
                if not self.recurrent:
                    inp = torch.tanh(gi)
                else:
                    b_hh = w["b_hh"][layer][mods].unsqueeze(1)
                    if hp is None:
                        gh = b_hh.expand(-1, gi.shape[1], -1)
                        h_l = None
                    else:
                        h_l = hp[:, :, layer]
                        gh = torch.baddbmm(b_hh, h_l, w["w_hh"][layer][mods].transpose(1, 2))
                    i_r, i_z, i_n = gi.chunk(3, 2)
                    h_r, h_z, h_n = gh.chunk(3, 2)
                    r = torch.sigmoid(i_r + h_r)
                    z = torch.sigmoid(i_z + h_z)
                    cand = torch.tanh(i_n + r * h_n)
                    inp = (1 - z) * cand if h_l is None else cand + z * (h_l - cand)
                states.append(inp)
            hcat = torch.cat(states, 2)  # (G, P, L*H)
            msg = torch.baddbmm(w["b_out"][0][mods].unsqueeze(1), hcat,
                                w["w_out"][0][mods].transpose(1, 2))
            g, p = rows.shape
            h_level = hcat.reshape(g * p, L, H).index_select(0, unpad)
            up, down = msg.reshape(g * p, 2 * S).index_select(0, unpad).split(S, 1)
            hs.append(h_level)
            ups.append(up)
            downs.append(down)
        hidden = torch.cat([*hs, features.new_zeros(1, L, H)], 0)
        down_all = torch.cat([*downs, features.new_zeros(1, S)], 0)
        root = hidden.index_select(0, plan.root)[:, -1]
        return root, TreeState(hidden, down_all, plan)

    def forward_groups(
        self, features: torch.Tensor, plan: TreePlan, prev: TreeState | None
    ) -> tuple[torch.Tensor, TreeState]:
        """One sub-network call per (height, kind) group.

        Inputs are cut into per-group pieces with ``split`` (one autograd node whose backward is a
        single concatenation), never with per-group slices or gathers of the whole batch: each of
        those would zero-fill a batch-sized gradient in the backward pass, which dominated the
        run time before.
        """
        assert plan.levels is not None
        n, S = plan.pad, self.message
        sizes = [e - s for s, e, _, _ in plan.groups]
        x_parts = features.index_select(0, plan.env).split(sizes)
        if prev is None or not self.recurrent:
            h_parts = features.new_zeros(n, self.layers, self.hidden).split(sizes)
            d_parts = features.new_zeros(n, S).split(sizes)
        else:
            h_parts = prev.hidden.index_select(0, plan.prev_self).split(sizes)
            d_parts = prev.down.index_select(0, plan.prev_parent).split(sizes)
        hs: list[torch.Tensor] = []
        ups: list[torch.Tensor] = []
        downs: list[torch.Tensor] = []
        g = 0
        assert plan.level_children is not None
        for li, (_, le, *_) in enumerate(plan.levels):
            first = g
            while g < len(plan.groups) and plan.groups[g][0] < le:
                g += 1
            child_parts: tuple[torch.Tensor, ...] = ()
            if ups:  # operators: gather all of this level's child messages at once, exactly the
                # children there are (no padding), group after group
                idx, counts = plan.level_children[li]
                up_all = torch.cat(ups, 0) if len(ups) > 1 else ups[0]
                child_parts = up_all.index_select(0, idx).split(counts)
            for j in range(first, g):
                net = self._net_list[plan.groups[j][2]]
                parts = [x_parts[j], d_parts[j]]
                if net.arity:
                    c = child_parts[j - first]
                    parts.append(c.view(c.shape[0] // net.arity, net.arity * S))
                h, up, down = net(torch.cat(parts, 1), h_parts[j], down=net.arity > 0)
                hs.append(h)
                ups.append(up)
                downs.append(down)
        hidden = torch.cat([*hs, features.new_zeros(1, self.layers, self.hidden)], 0)
        down_all = torch.cat([*downs, features.new_zeros(1, S)], 0)
        root = hidden.index_select(0, plan.root)[:, -1]
        return root, TreeState(hidden, down_all, plan)


def _key(name: str) -> str:
    """ModuleDict keys may not contain '.', and should be readable in checkpoints."""
    return {"!": "not", "&": "and", "|": "or"}.get(name, name)


class ReferenceTree:
    """The same model evaluated the plain way: per formula, per node, batch size one.

    Used as the ground truth of the batched :class:`TreeNetwork` in tests and as the "unbatched"
    column of the benchmark. State is a per-environment dict ``node -> (h, down)``.
    """

    def __init__(self, net: TreeNetwork) -> None:
        self.net = net

    def step(
        self,
        features: torch.Tensor,
        kinds: np.ndarray,
        children: np.ndarray,
        mask: np.ndarray,
        state: list[dict[int, tuple[torch.Tensor, torch.Tensor]]] | None,
        episode_start: np.ndarray,
    ) -> tuple[torch.Tensor, list[dict[int, tuple[torch.Tensor, torch.Tensor]]]]:
        net = self.net
        roots = []
        new_state = []
        for e in range(kinds.shape[0]):
            old = {} if state is None or episode_start[e] else state[e]
            live = [i for i in range(kinds.shape[1]) if mask[e, i] and kinds[e, i] > 0]
            parent = {int(c): i for i in live for c in children[e, i] if c >= 0}
            out: dict[int, tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = {}
            for i in reversed(live):  # children have larger indices than parents
                mod = int(net.kind_to_module[kinds[e, i]])
                if mod < 0:
                    raise UnsupportedOperatorError(
                        f"the formula uses {net.kind_names[kinds[e, i]]!r}, which has no "
                        "sub-network"
                    )
                sub = net._net_list[mod]
                zeros_h = features.new_zeros(1, net.layers, net.hidden)
                zeros_m = features.new_zeros(1, net.message)
                h_prev = old[i][0] if (i in old and net.recurrent) else zeros_h
                p = parent.get(i)
                d_in = old[p][1] if (p is not None and p in old and net.recurrent) else zeros_m
                parts = [features[e : e + 1], d_in]
                parts += [out[int(c)][1] for c in children[e, i][: sub.arity]]
                h, up, down = sub(torch.cat(parts, 1), h_prev)
                out[i] = (h, up, down)
            roots.append(out[0][0][:, -1])
            new_state.append({i: (v[0], v[2]) for i, v in out.items()})
        return torch.cat(roots, 0), new_state
