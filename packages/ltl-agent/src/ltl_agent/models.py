"""The four agents of the paper's results table, behind one interface.

* ``ours`` -- the compositional tree of GRUs (:class:`~ltl_agent.tree.TreeNetwork`);
* ``no-time`` -- the same tree with feed-forward sub-networks and no messages across time, so it
  sees only the current observation (paper: "missing any recurrent connections"; unlike the
  authors' code, which only ablated a trained full model at test time, it is trained);
* ``no-language`` -- the paper's "no structure, no language": a recurrent A2C agent that never sees
  the formula;
* ``no-structure`` -- the formula's pre-order tokens (one-hot) through a GRU into a 32-d embedding
  that is given, with the observation, to a recurrent A2C agent at every step;
* ``progression`` -- LTL2Action's agent (Vaezipoor et al., ICML 2021), not one of the paper's: the
  environment shows the formula progressed through the episode (``formula_view="progressed"``),
  an R-GCN encodes it afresh at every step, and a feed-forward actor-critic acts on that and the
  observation; progression carries the memory, so nothing is recurrent.

All share the observation encoder (raw last valuation in Symbol, as the authors' code; a small
co-trained CNN over the local grid plus the flat Craft features), the heads (Bernoulli per
proposition in Symbol, Categorical over 5 moves in Craft, where each move's logit also scores the
valuation the env's ``lookahead`` says it would give, unless ``lookahead_head`` is off) and the
recurrent-step interface used by training and evaluation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .config import A2CConfig
from .errors import DomainMismatchError, UnsupportedOperatorError
from .tree import OPERATOR_ARITY, TreeNetwork, TreeState

FORMULA_KEYS = ("formula_kinds", "formula_children", "formula_mask")


@dataclass
class EnvSpec:
    """What a model must know about its environment; saved in checkpoints to rebuild the model."""

    domain: str
    vocabulary: dict[str, int]
    max_nodes: int
    horizon: int
    n_actions: int
    action: str
    """``bernoulli`` (Symbol: one bit per proposition) or ``categorical`` (Craft: 5 moves)."""
    obs: dict[str, list[int]] = field(default_factory=dict)
    """Shapes of the non-formula observation entries, per environment."""

    @property
    def propositions(self) -> list[str]:
        from ltl_datagen.formula import OPERATORS

        names = sorted(self.vocabulary, key=self.vocabulary.__getitem__)
        return [n for n in names if n not in OPERATORS]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EnvSpec:
        return cls(**d)

    @classmethod
    def from_env(cls, env: Any) -> EnvSpec:
        """Read the spec off an ``ltl_envs`` vector env (attributes of the env contract)."""
        import gymnasium as gym

        base = getattr(env, "unwrapped", env)
        space = base.single_observation_space
        act = base.single_action_space
        if isinstance(act, gym.spaces.MultiBinary):
            n_actions, kind = int(np.prod(act.shape)), "bernoulli"
        elif isinstance(act, gym.spaces.Discrete):
            n_actions, kind = int(act.n), "categorical"
        else:
            raise DomainMismatchError(f"unsupported action space {act}")
        obs = {k: list(s.shape) for k, s in space.spaces.items() if k not in FORMULA_KEYS}
        domain = base.domain if isinstance(base.domain, str) else base.domain.name
        return cls(
            domain=domain, vocabulary={str(k): int(v) for k, v in base.vocabulary.items()},
            max_nodes=int(base.max_nodes), horizon=int(base.horizon), n_actions=n_actions,
            action=kind, obs=obs,
        )

    def check_compatible(self, other: EnvSpec) -> None:
        """Raise :class:`DomainMismatchError` unless a model for ``self`` can act in ``other``."""
        if other.domain != self.domain:
            raise DomainMismatchError(
                f"the model was trained on the {self.domain!r} domain but the corpus is "
                f"{other.domain!r}; evaluate it on a {self.domain} corpus"
            )
        for name, kid in other.vocabulary.items():
            if name in self.vocabulary and self.vocabulary[name] != kid:
                raise DomainMismatchError(
                    f"node kind {name!r} has id {kid} in the env but {self.vocabulary[name]} in "
                    "the model; the env and checkpoint come from incompatible versions"
                )
        if other.obs != self.obs or other.n_actions != self.n_actions:
            raise DomainMismatchError(
                f"observation/action shapes differ: model {self.obs}/{self.n_actions}, env "
                f"{other.obs}/{other.n_actions}"
            )


class ObsEncoder(nn.Module):
    """Observation -> features seen by every node. Symbol: the raw valuation bits. Craft: a small
    CNN over the one-hot local grid (shared by all nodes, co-trained) joined with the flat
    extras."""

    def __init__(self, spec: EnvSpec, out: int) -> None:
        super().__init__()
        self.flat_keys = sorted(k for k in spec.obs if k != "grid")
        flat = sum(int(np.prod(spec.obs[k])) for k in self.flat_keys)
        self.cnn: nn.Module | None = None
        if "grid" in spec.obs:
            c, h, w = spec.obs["grid"]
            self.cnn = nn.Sequential(
                nn.Conv2d(c, 16, 3, padding=1), nn.ReLU(),
                nn.Conv2d(16, 32, 3), nn.ReLU(), nn.Flatten(),
            )
            conv = 32 * (h - 2) * (w - 2)
            self.proj = nn.Sequential(nn.Linear(conv + flat, out), nn.ReLU())
            self.size = out
        else:
            self.size = flat

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        parts = [obs[k].reshape(obs[k].shape[0], -1).float() for k in self.flat_keys]
        if self.cnn is None:
            return torch.cat(parts, 1)
        return self.proj(torch.cat([self.cnn(obs["grid"].float()), *parts], 1))


class Agent(nn.Module):
    """Observation encoder + recurrent core + actor and critic heads."""

    def __init__(self, spec: EnvSpec, config: A2CConfig) -> None:
        super().__init__()
        self.spec = spec
        self.config = config
        self.encoder = ObsEncoder(spec, config.craft_features)
        self.actor = nn.Linear(config.hidden, spec.n_actions)
        self.critic = nn.Linear(config.hidden, 1)
        gain = 1.0 if spec.action == "bernoulli" else 0.01
        nn.init.orthogonal_(self.actor.weight, gain=gain)
        nn.init.zeros_(self.actor.bias)
        nn.init.orthogonal_(self.critic.weight)
        nn.init.zeros_(self.critic.bias)
        self.lookahead_query: nn.Module | None = None
        self.lookahead_key: nn.Module | None = None
        if config.lookahead_head and "lookahead" in spec.obs:
            # with ``revisits``, each action's row also holds how often its successor was visited
            bits, m = spec.obs["lookahead"][1] + ("revisits" in spec.obs), config.message
            self.lookahead_query = nn.Linear(config.hidden, m)
            self.lookahead_key = nn.Sequential(nn.Linear(bits, m), nn.Tanh(), nn.Linear(m, m))
        self.violation_query: nn.Module | None = None
        self.violation_score: nn.Module | None = None
        if config.violation_aux:
            if self.lookahead_key is None:
                raise DomainMismatchError(
                    "violation_aux needs the lookahead head and an observation with "
                    "`lookahead` (Craft)")
            self.violation_query = nn.Linear(config.hidden, config.message)
            self.violation_score = nn.Linear(config.message, 1)
        self.violation_logits: torch.Tensor | None = None
        """(N, actions) of the last :meth:`forward`: the predicted log-odds that each action
        ends the episode in a violation (None without ``violation_aux``)."""
        size = max(spec.vocabulary.values()) + 1
        self._supported = np.zeros(size, dtype=bool)
        names = ["<pad>"] * size
        for name, kid in spec.vocabulary.items():
            names[kid] = name
            self._supported[kid] = name in OPERATOR_ARITY or name in spec.propositions
        self._names = names

    # ------------------------------------------------------------------ interface
    def core(self, obs: dict[str, Any], feats: torch.Tensor, state: Any, start: np.ndarray):
        """Recurrent core: -> (N, hidden) state for the heads, new recurrent state."""
        raise NotImplementedError

    def forward(self, obs: dict[str, Any], state: Any, start: np.ndarray):
        """One step: -> (action logits, value (N,), new state). ``start[i]``: env i begins an
        episode (its recurrent state restarts from zero)."""
        tensors = {
            k: torch.as_tensor(np.asarray(v)) for k, v in obs.items() if k not in FORMULA_KEYS
        }
        feats = self.encoder(tensors)
        h, state = self.core(obs, feats, state, np.asarray(start, dtype=bool))
        logits = self.actor(h)
        if self.lookahead_query is not None:
            # Each action also scores the valuation it would give against what the root asks
            # for: choosing a move becomes choosing a valuation, the Symbol agent's skill.
            rows = tensors["lookahead"].float()
            if "revisits" in tensors:
                rows = torch.cat([rows, tensors["revisits"].float()[:, :, None]], 2)
            keys = self.lookahead_key(rows)  # (N, actions, message)
            logits = logits + torch.einsum("nm,nam->na", self.lookahead_query(h), keys)
            if self.violation_query is not None:
                # what the formula makes fatal: trained by the auxiliary loss alone (detached
                # here), its log-probability of staying alive added to each action's logit
                q = self.violation_query(h)[:, None, :]
                self.violation_logits = self.violation_score(torch.tanh(q + keys)).squeeze(2)
                logits = logits + F.logsigmoid(-self.violation_logits.detach())
        return logits, self.critic(h).squeeze(1), state

    def check_formulas(self, kinds: np.ndarray, mask: np.ndarray) -> None:
        """Raise :class:`UnsupportedOperatorError` if a tree holds a kind without a sub-network."""
        k = np.asarray(kinds, dtype=np.int64)[np.asarray(mask) != 0]
        top = len(self._supported) - 1
        bad = k[(k > top) | ~self._supported[np.minimum(k, top)]]
        if bad.size:
            name = self._names[bad[0]] if bad[0] < len(self._names) else f"#{bad[0]}"
            raise UnsupportedOperatorError(
                f"the formula uses {name!r}, for which the model has no sub-network "
                "(supported operators: ! & | X F G U); rewrite it with those (ltl_datagen's "
                "Formula.to_core() does)"
            )

    # ------------------------------------------------------------------ heads
    def distribution(self, logits: torch.Tensor):
        """-> (sample, mode, log_prob, entropy) functions' results packed for the A2C loop."""
        return ActionDist(logits, self.spec.action)


class ActionDist:
    """Bernoulli-per-bit (Symbol) or Categorical (Craft) actions from logits."""

    def __init__(self, logits: torch.Tensor, kind: str) -> None:
        self.logits = logits
        self.kind = kind

    def sample(self) -> torch.Tensor:
        with torch.no_grad():
            if self.kind == "bernoulli":
                return torch.bernoulli(torch.sigmoid(self.logits))
            return torch.multinomial(F.softmax(self.logits, -1), 1).squeeze(1)

    def mode(self) -> torch.Tensor:
        if self.kind == "bernoulli":
            return (self.logits > 0).to(self.logits.dtype)
        return self.logits.argmax(-1)

    def log_prob(self, action: torch.Tensor) -> torch.Tensor:
        if self.kind == "bernoulli":
            lp = action * F.logsigmoid(self.logits) + (1 - action) * F.logsigmoid(-self.logits)
            return lp.sum(-1)
        return F.log_softmax(self.logits, -1).gather(1, action[:, None].long()).squeeze(1)

    def entropy(self) -> torch.Tensor:
        if self.kind == "bernoulli":
            p = torch.sigmoid(self.logits)
            ent = -(p * F.logsigmoid(self.logits) + (1 - p) * F.logsigmoid(-self.logits))
            return ent.sum(-1)
        logp = F.log_softmax(self.logits, -1)
        return -(logp.exp() * logp).sum(-1)


class TreeAgent(Agent):
    """``ours`` (GRU sub-networks) and ``no-time`` (feed-forward sub-networks)."""

    def __init__(self, spec: EnvSpec, config: A2CConfig, recurrent: bool = True) -> None:
        super().__init__(spec, config)
        self.tree = TreeNetwork(
            spec.vocabulary, spec.propositions, self.encoder.size, config.hidden, config.layers,
            config.message, recurrent=recurrent,
        )
        self.tree.batching = config.tree_batching

    def core(self, obs, feats, state: TreeState | None, start):
        plan = self.tree.plan(
            obs["formula_kinds"], obs["formula_children"], obs["formula_mask"], state, start
        )
        return self.tree(feats, plan, state)


class FlatAgent(Agent):
    """``no-language`` (formula-blind recurrent A2C) and ``no-structure`` (+ formula embedding)."""

    def __init__(self, spec: EnvSpec, config: A2CConfig, language: bool) -> None:
        super().__init__(spec, config)
        self.language = language
        in_size = self.encoder.size
        if language:
            self.vocab_size = max(spec.vocabulary.values()) + 1
            self.token_rnn = nn.GRU(self.vocab_size, config.embedding, batch_first=True)
            self.token_out = nn.Linear(config.embedding, config.embedding)
            in_size += config.embedding
        sizes = [in_size] + [config.hidden] * (config.layers - 1)
        self.cells = nn.ModuleList(nn.GRUCell(s, config.hidden) for s in sizes)

    def embed(self, kinds: np.ndarray, mask: np.ndarray) -> torch.Tensor:
        """Pre-order one-hot tokens of each formula -> GRU -> last output -> linear (32-d)."""
        k = torch.as_tensor(np.asarray(kinds, dtype=np.int64))
        lengths = torch.as_tensor((np.asarray(mask) != 0).sum(1), dtype=torch.int64)
        onehot = F.one_hot(k.clamp(min=0), self.vocab_size).float()
        packed = nn.utils.rnn.pack_padded_sequence(
            onehot, lengths, batch_first=True, enforce_sorted=False
        )
        _, h = self.token_rnn(packed)
        return self.token_out(h[-1])

    def core(self, obs, feats, state, start):
        n = feats.shape[0]
        if state is None:
            h = feats.new_zeros(n, len(self.cells), self.config.hidden)
            emb = None
            start = np.ones(n, dtype=bool)
        else:
            h, emb = state
            keep = torch.as_tensor(~start, dtype=feats.dtype)
            h = h * keep[:, None, None]
        if start.any():
            self.check_formulas(obs["formula_kinds"][start], obs["formula_mask"][start])
        x = feats
        if self.language:
            if start.any():
                idx = np.flatnonzero(start)
                new = self.embed(obs["formula_kinds"][idx], obs["formula_mask"][idx])
                if emb is None or len(idx) == n:
                    emb = new
                else:
                    emb = emb.index_copy(0, torch.as_tensor(idx), new)
            x = torch.cat([feats, emb], 1)
        layers = []
        inp = x
        for i, cell in enumerate(self.cells):
            inp = cell(inp, h[:, i])
            layers.append(inp)
        h = torch.stack(layers, 1)
        return inp, (h, emb)


class ProgressionAgent(Agent):
    """LTL2Action's R-GCN over the progressed formula's tree (``RGCN_8x32_ROOT_SHARED``).

    As in LTL2Action's ``RGCNRootShared``: node features ``h0 = W_in onehot(kind)``; then
    ``gnn_layers`` rounds of one shared relational graph convolution,
    ``h <- tanh(W_self [h, h0] + b + sum over children c of W_rel(c) [h_c, h0_c])``, with edges
    from each operand to its operator and one relation per (operator, operand position) (``F``,
    ``G``, ``X``, ``!`` one each; ``&``, ``|``, ``U`` two each); the root's features, through a
    linear map to ``embedding`` features, are the formula's embedding. Joined with the
    observation features, two ``tanh`` layers of ``hidden`` units feed the shared actor and critic
    heads (LTL2Action: separate 64-64 ``tanh`` MLPs per head).
    """

    def __init__(self, spec: EnvSpec, config: A2CConfig) -> None:
        super().__init__(spec, config)
        d = config.gnn_hidden
        size = max(spec.vocabulary.values()) + 1
        for name in ("true", "false"):  # progressed formulas end in these
            if name in spec.vocabulary:
                self._supported[spec.vocabulary[name]] = True
        self.rel_of = np.full((size, 2), -1, dtype=np.int64)
        n_rel = 0
        for name, arity in OPERATOR_ARITY.items():
            if name in spec.vocabulary:
                for pos in range(arity):
                    self.rel_of[spec.vocabulary[name], pos] = n_rel
                    n_rel += 1
        self.n_rel = n_rel
        self.linear_in = nn.Embedding(size, d)
        self.conv_rel = nn.Linear(2 * d, n_rel * d, bias=False)
        self.conv_self = nn.Linear(2 * d, d)
        self.g_embed = nn.Linear(d, config.embedding)
        self.body = nn.Sequential(
            nn.Linear(self.encoder.size + config.embedding, config.hidden), nn.Tanh(),
            nn.Linear(config.hidden, config.hidden), nn.Tanh(),
        )

    def graph(self, kinds: np.ndarray, children: np.ndarray, mask: np.ndarray):
        """The batch's trees as one graph over their live nodes: (kinds, operand, operator,
        relation, root) index tensors."""
        live_mask = np.asarray(mask) != 0
        width = max(1, int(live_mask.sum(1).max()))
        live_mask = live_mask[:, :width]
        flat = live_mask.reshape(-1)
        live = np.flatnonzero(flat)
        ids = np.cumsum(flat) - 1
        env = live // width
        k = np.asarray(kinds)[:, :width].reshape(-1)[live].astype(np.int64)
        ch = np.asarray(children)[:, :width].reshape(-1, 2)[live].astype(np.int64)
        src, dst, rel = [], [], []
        for pos in (0, 1):
            has = ch[:, pos] >= 0
            src.append(ids[env[has] * width + ch[has, pos]])
            dst.append(np.flatnonzero(has))
            rel.append(self.rel_of[k[has], pos])
        root = ids[np.arange(live_mask.shape[0]) * width]
        t = [torch.as_tensor(np.concatenate(x)) for x in (src, dst, rel)]
        return torch.as_tensor(k), *t, torch.as_tensor(root)

    def core(self, obs, feats, state, start):
        kinds, children, mask = (obs[key] for key in FORMULA_KEYS)
        if start.any():
            self.check_formulas(kinds[start], mask[start])
        k, src, dst, rel, root = self.graph(kinds, children, mask)
        h0 = self.linear_in(k)
        h = h0
        for _ in range(self.config.gnn_layers):
            x = torch.cat([h, h0], 1)
            per_rel = self.conv_rel(x).view(-1, self.n_rel, h.shape[1])
            msg = torch.zeros_like(h).index_add_(0, dst, per_rel[src, rel])
            h = torch.tanh(self.conv_self(x) + msg)
        emb = self.g_embed(h[root])
        return self.body(torch.cat([feats, emb], 1)), None


def build_agent(spec: EnvSpec, config: A2CConfig) -> Agent:
    """The agent named by ``config.model`` for environments described by ``spec``."""
    config = config.resolved(spec.domain)
    if config.model == "ours":
        return TreeAgent(spec, config, recurrent=True)
    if config.model == "no-time":
        return TreeAgent(spec, config, recurrent=False)
    if config.model in ("no-structure", "no-language"):
        return FlatAgent(spec, config, language=config.model == "no-structure")
    if config.model == "progression":
        return ProgressionAgent(spec, config)
    raise UnsupportedOperatorError(f"unknown model {config.model!r}")
