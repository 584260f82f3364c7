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

from ltl_datagen.formula import ARITY, CORE_OPERATORS, OPERATORS

from .errors import UnsupportedOperatorError

#: Operators the model has sub-networks for: exactly those the formula generator produces
#: (ltl_datagen's CORE_OPERATORS), unary first. The order fixes the sub-networks' order in a
#: checkpoint: ! X F G & | U.
OPERATOR_ARITY: dict[str, int] = {
    op: ARITY[op] for op in sorted(CORE_OPERATORS, key=lambda op: (ARITY[op], OPERATORS.index(op)))
}


#: ``batching="auto"``: steps with at least this many live nodes run
#: :meth:`TreeNetwork.forward_groups` ("kind"), smaller ones :meth:`TreeNetwork.forward_fused`.
#: Measured crossover (bench_agent.py, 2026-12-24): level at 1,024 Symbol envs (about 9,600
#: nodes), kind 8% faster at 1,024 Craft envs (about 13,500), fused 16-39% faster at 256 envs of
#: either (2,400-3,400 nodes).
AUTO_KIND_NODES = 8192


class GRUGates(torch.autograd.Function):
    """A GRU's gate arithmetic from its pre-activations, with a hand-written backward:
    ``r, z = sigmoid(rz)``, ``cand = tanh(i_n + r * h_n)``, ``h = cand + z * (h_prev - cand)``
    (``h_prev`` None: zero), as torch's GRU cell. One autograd node instead of about ten per
    tree level: measured 9% more env steps per CPU-second of the whole update (Symbol, 256 envs),
    where the same idea per (level, kind) group was slower (more Python calls than it saved)."""

    @staticmethod
    def forward(ctx, rz, i_n, h_n, h_prev):
        s = torch.sigmoid(rz)
        r, z = s.chunk(2, 1)
        cand = torch.tanh(torch.addcmul(i_n, r, h_n))
        h = (1 - z) * cand if h_prev is None else torch.addcmul(cand, z, h_prev - cand)
        ctx.save_for_backward(s, cand, h_n, h_prev)
        return h

    @staticmethod
    def backward(ctx, gh):
        s, cand, h_n, h_prev = ctx.saved_tensors
        r, z = s.chunk(2, 1)
        if h_prev is None:
            g_z = -gh * cand
            g_prev = None
        else:
            g_z = gh * (h_prev - cand)
            g_prev = gh * z if ctx.needs_input_grad[3] else None
        g_a = (gh - gh * z) * (1 - cand * cand)
        g_rz = torch.cat([g_a * h_n, g_z], 1) * s * (1 - s)
        return g_rz, g_a, g_a * r, g_prev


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
    levels: list[tuple[int, int, int, int]] | None = None
    """Per height: (start, end) of its nodes and (first, last + 1) of its groups."""
    level_children: list[tuple[torch.Tensor, list[int]]] | None = None
    """Per height: sorted positions of the children of its nodes (each node's own children in
    order, groups in order; leaves have none) and the number of them per group."""
    slot_info: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
    """Per slot (N, M): live, module, height, parent slot -- reused where trees did not change."""
    trees: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    """The (kinds, children, mask) arrays this plan was made for."""
    km_env: torch.Tensor | None = None
    """The nodes in kind-major order (sorted by module, then position): their environments..."""
    km_prev_self: torch.Tensor | None = None
    """...their previous-step positions..."""
    km_prev_parent: torch.Tensor | None = None
    """...their parents' previous-step positions..."""
    km_groups: list[tuple[int, int]] | None = None
    """...and (module, count) of each run of one module, in that order."""
    km_inverse: torch.Tensor | None = None
    """(n,) kind-major position of every sorted node: brings kind-major results to level order."""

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
        members = np.flatnonzero(heights == h)
        g0, g1 = int(members[0]), int(members[-1]) + 1
        levels.append((groups[g0][0], groups[g1 - 1][1], g0, g1))
        # the children of the level's nodes, group by group, only as many as each node has
        arities = [int(module_arity[groups[g][2]]) for g in range(g0, g1)]
        idx = [child_pos[groups[g][0]:groups[g][1], :a].reshape(-1)
               for g, a in zip(range(g0, g1), arities)]
        level_children.append((
            t(np.concatenate(idx)),
            [(groups[g][1] - groups[g][0]) * a for g, a in zip(range(g0, g1), arities)],
        ))

    # kind-major order: the products that only read the previous step (observation features,
    # the parent's down message, the node's own state) are one matrix product per module
    sorted_module = skey % n_mod
    km = np.argsort(sorted_module, kind="stable")
    km_inverse = np.empty(n, dtype=np.int64)
    km_inverse[km] = np.arange(n)
    counts = np.bincount(sorted_module, minlength=n_mod)
    km_groups = [(int(mod), int(c)) for mod, c in enumerate(counts) if c]

    return TreePlan(
        n_envs=n_envs, max_nodes=m, groups=groups, env=t(env), children=t(child_pos),
        prev_self=t(prev_self), prev_parent=t(prev_parent), root=t(root), slot_pos=slot_pos,
        levels=levels, level_children=level_children, slot_info=slot_info,
        trees=(kinds.copy(), children.copy(), mask.copy()),
        km_env=t(env[km]), km_prev_self=t(prev_self[km]), km_prev_parent=t(prev_parent[km]),
        km_groups=km_groups, km_inverse=t(km_inverse),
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
    weights: FusedWeights | None = None
    """The rearranged weights :meth:`TreeNetwork.forward_fused` used, for the next step."""

    def detach(self) -> TreeState:
        return TreeState(self.hidden.detach(), self.down.detach(), self.plan)


@dataclass
class FusedWeights:
    """Every module's weights laid out for :meth:`TreeNetwork.forward_fused` (lists by module).

    ``pre[m]`` (in, out) maps [features, down message, first layer's previous state] to
    [r and z inputs (2H, input and hidden products summed), candidate input product (H),
    candidate hidden product (H)] for GRUs, or to the first layer's pre-activation (H) for the
    feed-forward "no time" model (which reads neither messages nor state across time).
    ``upper[m]`` (GRUs of 2 layers or more) maps the previous states of layers 2.. to their
    hidden products (3H each; block-diagonal). They are two products, not one over all inputs,
    because one would multiply the zero blocks between the layers: with Craft's 2 layers of 64
    and 96 feature + message inputs, 57% of one (224, 448) matrix, against none of (160, 256) and
    (64, 192). ``child[m]`` maps a node's concatenated child messages to the first layer's (3H or
    H) input products; ``ih`` are upper layers' input products, ``out`` the message layer,
    ``up`` its up half (leaves).
    """

    pre: list[torch.Tensor]
    pre_bias: list[torch.Tensor]
    upper: list[torch.Tensor]
    upper_bias: list[torch.Tensor]
    child: list[torch.Tensor | None]
    ih: list[list[torch.Tensor]]
    ih_bias: list[list[torch.Tensor]]
    out: list[torch.Tensor]
    out_bias: list[torch.Tensor]
    up: list[torch.Tensor]
    up_bias: list[torch.Tensor]
    versions: tuple[int, ...]
    grad: bool

    @classmethod
    def build(cls, net: TreeNetwork, versions: tuple[int, ...], grad: bool) -> FusedWeights:
        F_, S, H, L = net._features, net.message, net.hidden, net.layers
        w = cls([], [], [], [], [], [[] for _ in range(L - 1)], [[] for _ in range(L - 1)], [],
                [], [], [], versions, grad)
        for sub in net._net_list:
            first = sub.cells[0]
            if net.recurrent:
                w_ih, b_ih = first.weight_ih, first.bias_ih
                w_hh, b_hh = first.weight_hh, first.bias_hh
                zero = w_ih.new_zeros
                w.pre.append(torch.cat([
                    torch.cat([w_ih[:, : F_ + S].t(), zero(F_ + S, H)], 1),  # (F + S, 4H)
                    torch.cat([w_hh[: 2 * H].t(), zero(H, H), w_hh[2 * H :].t()], 1),  # (H, 4H)
                ], 0))
                w.pre_bias.append(torch.cat([b_ih[: 2 * H] + b_hh[: 2 * H], b_ih[2 * H :],
                                             b_hh[2 * H :]]))
                if L > 1:
                    w.upper.append(torch.block_diag(
                        *(sub.cells[layer].weight_hh.t() for layer in range(1, L))))
                    w.upper_bias.append(torch.cat([sub.cells[layer].bias_hh
                                                   for layer in range(1, L)]))
                for layer in range(1, L):
                    cell = sub.cells[layer]
                    w.ih[layer - 1].append(cell.weight_ih.t().contiguous())
                    w.ih_bias[layer - 1].append(cell.bias_ih)
            else:
                w_ih = first.weight
                w.pre.append(w_ih[:, :F_].t().contiguous())
                w.pre_bias.append(first.bias)
                for layer in range(1, L):
                    w.ih[layer - 1].append(sub.cells[layer].weight.t().contiguous())
                    w.ih_bias[layer - 1].append(sub.cells[layer].bias)
            w.child.append(w_ih[:, F_ + S :].t().contiguous() if sub.arity else None)
            w.out.append(sub.out.weight.t().contiguous())
            w.out_bias.append(sub.out.bias)
            w.up.append(sub.out.weight[:S].t().contiguous())
            w.up_bias.append(sub.out.bias[:S])
        return w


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
        self.batching = "auto"
        """"fused", "kind" or "auto" (A2CConfig.tree_batching): which implementation a step uses."""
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
        if self.batching == "fused" or (self.batching == "auto" and plan.pad < AUTO_KIND_NODES):
            return self.forward_fused(features, plan, prev)
        return self.forward_groups(features, plan, prev)

    def fused_weights(self, prev: TreeState | None) -> FusedWeights:
        """The weights of :meth:`forward_fused`, rearranged from the sub-networks' parameters.

        Rearranging costs a few dozen small ops, so it happens once per rollout, not per step:
        the bundle travels in the :class:`TreeState` and is reused while no parameter changed
        (an optimizer step or ``load_state_dict`` changes their versions) and while it carries
        gradients if gradients are wanted.
        """
        params = tuple(self.parameters())
        versions = tuple(q._version for q in params)
        grad = torch.is_grad_enabled()
        old = None if prev is None else prev.weights
        if old is not None and old.versions == versions and (old.grad or not grad):
            return old
        return FusedWeights.build(self, versions, grad)

    def forward_fused(
        self, features: torch.Tensor, plan: TreePlan, prev: TreeState | None
    ) -> tuple[torch.Tensor, TreeState]:
        """Same function as :meth:`forward_groups` in far fewer, larger operations.

        A GRU's input product splits by input: the observation features, the parent's down
        message and the node's own previous state are known before the step starts, so their
        products (all layers' hidden products included) are ONE matrix product per module for
        the whole step, in kind-major order. Inside the step, level by level, only the children's
        up messages still need a product per (level, module) group; the gate arithmetic, which
        does not depend on the module, runs once per level on all of its nodes.
        """
        assert plan.levels is not None and plan.level_children is not None
        assert plan.km_groups is not None and plan.km_inverse is not None
        w = self.fused_weights(prev)
        n, S, H, L = plan.pad, self.message, self.hidden, self.layers
        recurrent = self.recurrent
        x = features.index_select(0, plan.km_env)
        km_sizes = [c for _, c in plan.km_groups]
        upper = None
        if recurrent:
            if prev is None:
                x = torch.cat([x, x.new_zeros(n, S + H)], 1)
                if L > 1:  # no previous state: the upper layers' hidden products are the bias
                    upper = torch.cat([w.upper_bias[mod].expand(c, -1)
                                       for mod, c in plan.km_groups])
            else:
                # split, not slices: its backward is one concatenation, no zero-filled buffers
                h_km = prev.hidden.index_select(0, plan.km_prev_self).view(n, L * H)
                h_first, *h_upper = h_km.split([H, (L - 1) * H], 1) if L > 1 else (h_km,)
                x = torch.cat([x, prev.down.index_select(0, plan.km_prev_parent), h_first], 1)
                if h_upper:
                    upper = torch.cat([
                        torch.addmm(w.upper_bias[mod], part, w.upper[mod])
                        for (mod, _), part in zip(plan.km_groups, h_upper[0].split(km_sizes))
                    ])
        pre = torch.cat([
            torch.addmm(w.pre_bias[mod], part, w.pre[mod])
            for (mod, _), part in zip(plan.km_groups, x.split(km_sizes))
        ])
        if upper is not None:
            pre = torch.cat([pre, upper], 1)
        pre = pre.index_select(0, plan.km_inverse)
        level_sizes = [le - ls for ls, le, _, _ in plan.levels]
        pre_parts = pre.split(level_sizes)
        if recurrent and prev is not None:
            h_prev = prev.hidden.index_select(0, plan.prev_self).split(level_sizes)
        else:
            h_prev = None
        pre_split = [2 * H, H, H, *([3 * H] * (L - 1))] if recurrent else [H]
        hs: list[torch.Tensor] = []
        ups: list[torch.Tensor] = []
        downs: list[torch.Tensor] = []
        for li, (_, _, g0, g1) in enumerate(plan.levels):
            groups = plan.groups[g0:g1]
            sizes = [e - s for s, e, _, _ in groups]
            mods = [mod for _, _, mod, _ in groups]
            nl = level_sizes[li]
            p_parts = pre_parts[li].split(pre_split, 1)
            if ups:  # operators: add the products of this step's child messages
                idx, counts = plan.level_children[li]
                up_all = torch.cat(ups, 0) if len(ups) > 1 else ups[0]
                kids = up_all.index_select(0, idx).split(counts)
                c = torch.cat([
                    torch.mm(k.view(size, -1), w.child[mod])
                    for k, size, mod in zip(kids, sizes, mods)
                ])
                if recurrent:
                    c_rz, c_n = c.split([2 * H, H], 1)
                    rz, i_n = p_parts[0] + c_rz, p_parts[1] + c_n
                else:
                    a0 = p_parts[0] + c
            else:
                if recurrent:
                    rz, i_n = p_parts[0], p_parts[1]
                else:
                    a0 = p_parts[0]
            states = []
            for layer in range(L):
                if layer:  # upper layers read the layer below, per module
                    below = states[-1].split(sizes)
                    gi = torch.cat([
                        torch.addmm(w.ih_bias[layer - 1][mod], part, w.ih[layer - 1][mod])
                        for part, mod in zip(below, mods)
                    ])
                if recurrent:
                    h_l = None if h_prev is None else h_prev[li][:, layer]
                    if layer:
                        g_rz, g_n = gi.split([2 * H, H], 1)
                        h_rz, h_n = p_parts[2 + layer].split([2 * H, H], 1)
                        rz, i_n = g_rz + h_rz, g_n
                    else:
                        h_n = p_parts[2]
                    states.append(GRUGates.apply(rz, i_n, h_n, h_l))
                else:
                    states.append(torch.tanh(gi if layer else a0))
            flat = torch.cat(states, 1) if L > 1 else states[0]
            parts = flat.split(sizes)
            if ups:
                out = torch.cat([
                    torch.addmm(w.out_bias[mod], part, w.out[mod]) for part, mod in zip(parts, mods)
                ])
                up, down = out.split(S, 1)
            else:  # leaves: nobody reads their down message
                up = torch.cat([
                    torch.addmm(w.up_bias[mod], part, w.up[mod]) for part, mod in zip(parts, mods)
                ])
                down = up.new_zeros(nl, S)
            hs.append(flat.view(nl, L, H))
            ups.append(up)
            downs.append(down)
        hidden = torch.cat([*hs, features.new_zeros(1, L, H)], 0)
        down_all = torch.cat([*downs, features.new_zeros(1, S)], 0)
        root = hidden.index_select(0, plan.root)[:, -1]
        return root, TreeState(hidden, down_all, plan, w)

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
        assert plan.level_children is not None
        for li, (_, _, first, g) in enumerate(plan.levels):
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
        # keep the fused step's rearranged weights for a later fused step ("auto")
        return root, TreeState(hidden, down_all, plan, None if prev is None else prev.weights)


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
