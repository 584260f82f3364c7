"""Every hyper-parameter of a run, in one dataclass saved next to its checkpoints.

Defaults are the paper's settings (section V, "Hyper-parameters") except where DESIGN.md section 6
improves on the authors' code: many environments per update instead of one, a real curriculum, and
full back-propagation through each episode.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ltl_datagen.files import atomic_write_text

from .errors import ConfigError

#: The four agents of the paper's results table, then LTL2Action's progression agent; the CLI's
#: ``--model`` choices.
MODELS: tuple[str, ...] = ("ours", "no-structure", "no-language", "no-time", "progression")
#: How the tree network batches a step (``A2CConfig.tree_batching``; ltl_agent.tree).
TREE_BATCHINGS: tuple[str, ...] = ("auto", "fused", "kind")
_TYPES = {"int": int, "float": float, "bool": bool, "str": str, "dict": dict}
_TYPE_NAMES = {int: "an integer", float: "a finite number", bool: "true or false", str: "a string",
               dict: "a JSON object"}


@dataclass
class A2CConfig:
    """Configuration of one training run (``ltl-agent train``)."""

    # -- what to train
    model: str = "ours"
    """ours | no-structure (formula tokens -> 32-d RNN embedding) | no-language (formula-blind
    recurrent A2C; the paper's "no structure, no language") | no-time (feed-forward tree) |
    progression (LTL2Action: an R-GCN over the progressed formula, feed-forward actor-critic)."""
    seed: int = 1
    """Seeds torch, numpy and every environment reset."""
    # -- network (paper: hidden 64; 1 GRU layer Symbol, 2 Craft; 32-d messages as the code)
    hidden: int = 64
    layers: int = 0
    """GRU layers per sub-network; 0 = the paper's choice for the domain (Symbol 1, Craft 2)."""
    message: int = 32
    """Size of the up (child -> parent) and down (parent -> child) messages."""
    embedding: int = 32
    """Formula embedding size of the no-structure baseline (paper: 32)."""
    craft_features: int = 64
    """Output size of the co-trained Craft CNN shared by all nodes."""
    gnn_layers: int = 8
    """progression: message-passing rounds of the R-GCN, one set of weights shared by all rounds
    (LTL2Action's RGCN_8x32_ROOT_SHARED: 8 rounds, 32 features, the root's features read out)."""
    gnn_hidden: int = 32
    """progression: R-GCN node features (LTL2Action: 32)."""
    lookahead_head: bool = True
    """Craft (an observation with ``lookahead``): each action's logit adds the dot product of a
    projection of the root's state with an embedding of the valuation that action would give
    (a 2-layer ``message``-wide MLP over its 18 bits), for every model alike. Without it the
    agent must learn from the grid which move makes ``closer_p`` true before any formula pays:
    measured in README's "Craft results". False: the root's state alone (the paper)."""
    violation_aux: float = 0.0
    """Craft, not in the paper: weight of an auxiliary loss that teaches the agent, for each
    action, whether the valuation it would give (its ``lookahead`` row) ends the episode in a
    violation; the env's automaton labels every action at every training step
    (``CraftVectorEnv.action_violations``), never an input. A head scores each action's
    valuation against the root's state (additive attention over the lookahead head's valuation
    embedding), and its log-probability of staying alive joins that action's logit, so the
    policy avoids what the network predicts from the formula to be fatal. 0: no such head (the
    network of every earlier run)."""
    tree_batching: str = "auto"
    """fused: per step one product per kind for everything known before the step (observation,
    down message, previous state), then per level only the child-message products per kind and
    the gate arithmetic once for the whole level; kind: one GRU call per (level, kind) group, the
    direct batching; auto: fused for a step of fewer than ``ltl_agent.tree.AUTO_KIND_NODES``
    (8,192) live nodes, kind from there on. The same function (tests check each against the
    per-node reference).
    Measured (benchmarks/bench_agent.py, default corpora, idle machine, 2026-12-24): fused
    1.23x / 1.39x (1 / 2 threads) the speed of kind at 256 Symbol envs and 1.16x / 1.26x at 256
    Craft envs, level at 1,024 Symbol envs (0.98x / 1.06x), 0.79x-0.81x at 4,096 (Symbol) and
    0.92x / 0.75x at 1,024 / 4,096 Craft envs, where its large gathers cost more than the calls
    it saves."""
    # -- A2C (paper: RMSprop, entropy 0.1, gamma 0.9; code: GAE 0.95, value 0.5, clip 0.5)
    num_envs: int = 256
    rollout_steps: int = 15
    total_env_steps: int = 5_000_000
    lr: float = 1e-3
    lr_decay_at: float = 0.75
    """Fraction of training after which the learning rate drops once by ``lr_decay`` (as the
    authors' single MultiStepLR milestone)."""
    lr_decay: float = 0.1
    rmsprop_alpha: float = 0.99
    rmsprop_eps: float = 1e-5
    gamma: float = 0.9
    gae_lambda: float = 0.95
    entropy_coef: float = 0.1
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    # -- curriculum (short -> long formulas through the env's set_max_elements)
    curriculum: bool = True
    curriculum_start: int = 0
    """Initial element limit; 0 = the smallest formula size in the train split."""
    curriculum_step: int = 1
    curriculum_threshold: float = 0.6
    """Raise the limit when the train success rate over the last window reaches this..."""
    curriculum_window: int = 20
    """...window in updates, counted since the last raise..."""
    curriculum_patience: int = 200
    """...or after this many updates at one limit, whatever the success (so it never stalls)."""
    # -- bookkeeping
    log_interval: int = 10
    eval_interval: int = 200
    eval_max_formulas: int = 512
    """Formulas per test split in the periodic evaluation during training (0 = all)."""
    checkpoint_interval: int = 100
    threads: int = 0
    """torch intra-op threads; 0 = automatic: one below 1,024 envs, else torch's default (one per
    core). Measured on 2 cores (benchmarks/bench_agent.py): at 256 envs a second thread is 0-14%
    slower (the tree runs many small ops), from 1,024 envs on up to 1.4x faster. Use 1 per run
    when several runs share the cores: oversubscribed, they slow down several-fold."""
    selection: str = "uniform"
    rename: bool = False
    """Show each training episode's formula with its propositions renamed by a random
    permutation of the interchangeable ones (Symbol: all five; Craft: the workshops among
    themselves and the resources among themselves, with the map renamed to match), so 10,000
    formulas train like many more with the same skeletons; evaluation never renames."""
    commute: bool = False
    """Show each training episode's ``&``/``|`` nodes with their operands in a random order
    (``commute_operands`` of the envs, any domain): the tree network reads a binary node's
    children in order, so ``a & F b`` and ``F b & a`` are two inputs to it for one formula;
    evaluation shows the corpus's order."""
    clock: bool = False
    """Not in the paper: the env's observation gains ``clock`` (one-hot of the steps taken), which
    every model's observation encoder reads with the rest; the agent then need not count out the
    horizon to act at the step a formula's end requires. Training and evaluation both show it."""
    valuation: bool = False
    """Craft: the env's ``valuation`` observation (the 18 bits the step just taken gave, as
    Symbol's observation always shows), which every model's observation encoder reads with the
    rest; the grid shows where the robot stands, not which letters (``closer_p``, a ``use``) its
    last move made true. False: the observation Craft runs had before it. Symbol always shows
    its valuation: True there is an error."""
    revisits: bool = False
    """Craft, not in the paper: the env's ``revisits`` observation (per action, how often the
    robot already stood this episode in the world state the action leads to), which the
    observation encoder reads with the rest and the lookahead head per action beside each
    action's valuation. Why: the greedy agent's time-outs on long errands mostly circle
    (``scripts/craft_loops.py``). Symbol has no world: True there is an error."""
    plan_bias: float = 0.0
    """Craft, not in the paper: training episodes draw their formula's pool maps with probability
    proportional to the planner's shortest plan on each map to this power (the env's
    ``plan_bias``; 0: uniformly, as evaluation's novel maps are drawn). Why: the agent fails long
    errands (test-16-20 needs 7+ steps on 39% of its episodes, uniform training draws on the
    default corpus with ``map_bank=4096`` on 20%); 2 makes them 36% of training draws. Symbol
    has no maps: another value there is an error."""
    map_bank: int = 256
    """Craft: candidate maps shared by all training formulas (the env's ``map_bank``); each
    formula trains on a pool of 16 solvable maps among them, so the agent meets at most this many
    layouts (more, relabelled, with ``rename``). Evaluation always draws novel maps. Symbol has
    no maps: another value there is an error."""
    train_mix: str = ""
    """A second corpus whose train split joins the training formulas (e.g. formulas the hardness
    filter rejects: ``ltl-datagen make --allow-constant --max-accept-ratio 1``); test splits stay
    the main corpus's, mix formulas found in them (by formula or skeleton) are dropped; a relative
    path is read from the working directory, also on --resume. Empty: none."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Free-form notes saved with the run (e.g. the corpus path)."""

    def validate(self) -> A2CConfig:
        """Raise :class:`ConfigError` for values that cannot work; return self."""
        self._check_types()
        if self.model not in MODELS:
            raise ConfigError(f"unknown model {self.model!r}; choose one of {', '.join(MODELS)}")
        for name in (
            "hidden", "message", "embedding", "craft_features", "gnn_layers", "gnn_hidden",
            "num_envs", "rollout_steps",
            "total_env_steps", "lr", "rmsprop_eps", "curriculum_step", "curriculum_window",
            "curriculum_patience", "log_interval", "checkpoint_interval", "max_grad_norm",
            "map_bank",
        ):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("threads", "eval_interval", "eval_max_formulas", "curriculum_start",
                     "entropy_coef", "value_coef", "violation_aux", "plan_bias"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("lr_decay_at", "lr_decay", "rmsprop_alpha", "curriculum_threshold"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"{name} must lie in [0, 1], got {getattr(self, name)}")
        if not 0 <= self.seed < 2**32:
            raise ConfigError(f"seed must lie in [0, 2^32), got {self.seed}")
        if self.layers < 0:
            raise ConfigError(f"layers must be >= 0 (0 = domain default), got {self.layers}")
        if not 0.0 <= self.gamma <= 1.0 or not 0.0 <= self.gae_lambda <= 1.0:
            raise ConfigError("gamma and gae_lambda must lie in [0, 1]")
        if self.tree_batching not in TREE_BATCHINGS:
            raise ConfigError(f"tree_batching must be one of {', '.join(TREE_BATCHINGS)}, got "
                              f"{self.tree_batching!r}")
        if self.plan_bias > 16:
            raise ConfigError(f"plan_bias must be at most 16, got {self.plan_bias}")
        if self.violation_aux and not self.lookahead_head:
            raise ConfigError("violation_aux scores the lookahead head's valuation embedding: "
                              "it needs lookahead_head=true")
        if self.selection not in ("uniform", "sequential"):
            raise ConfigError(f"selection must be uniform or sequential, got {self.selection!r}")
        return self

    def _check_types(self) -> None:
        """Each field must hold its default's type (a config can come from an edited checkpoint
        or from Python, where nothing else checks; ``True`` is no int and ``nan`` no number)."""
        for f in dataclasses.fields(self):
            value, want = getattr(self, f.name), _TYPES[str(f.type).split("[")[0]]
            if want is dict:
                ok = isinstance(value, dict)
            elif want is float:
                ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
                      and math.isfinite(value))
            elif want is int:
                ok = isinstance(value, int) and not isinstance(value, bool)
            else:
                ok = isinstance(value, want)
            if not ok:
                raise ConfigError(f"{f.name} must be {_TYPE_NAMES[want]}, got {value!r}")

    def resolved(self, domain: str) -> A2CConfig:
        """A copy with domain-dependent defaults filled in (layers)."""
        layers = self.layers or (2 if domain == "craft" else 1)
        return dataclasses.replace(self, layers=layers)

    def configure_torch(self) -> None:
        """Apply the process-wide torch settings a run uses (training and evaluation alike)."""
        import torch

        if self.threads:
            torch.set_num_threads(self.threads)
        elif self.num_envs < 1024:
            torch.set_num_threads(1)
        torch.set_flush_denormal(True)  # saturated gates make denormals, which are ~100x slower
        retain_freed_memory()

    @property
    def updates(self) -> int:
        """Number of gradient updates that ``total_env_steps`` buys."""
        return max(1, self.total_env_steps // (self.num_envs * self.rollout_steps))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> A2CConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ConfigError(
                f"unknown config keys {unknown}; was this written by a newer version?"
            )
        return cls(**data).validate()

    def save(self, path: Path) -> None:
        atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: Path) -> A2CConfig:
        return cls.from_dict(json.loads(path.read_text()))


def field_help() -> dict[str, str]:
    """One-line help per field, taken from the docstrings under each field (for the CLI)."""
    import ast
    import inspect
    import itertools

    src = inspect.getsource(A2CConfig)
    tree = ast.parse(src)
    out: dict[str, str] = {}
    body = tree.body[0].body  # type: ignore[attr-defined]
    for prev, node in itertools.pairwise(body):
        if (
            isinstance(prev, ast.AnnAssign)
            and isinstance(node, ast.Expr)
            and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str)
        ):
            out[prev.target.id] = " ".join(node.value.value.split())  # type: ignore[attr-defined]
    return out


#: glibc's ``mallopt`` parameters (malloc.h) and the values :func:`retain_freed_memory` sets.
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
_RETAIN = ((_M_MMAP_THRESHOLD, 32 << 20), (_M_TRIM_THRESHOLD, 2**31 - 1), (_M_TOP_PAD, 256 << 20))


def retain_freed_memory() -> bool:
    """Make glibc's malloc keep freed memory for reuse instead of returning it to the kernel.

    Every step of an update allocates and frees the same large tensors. By default glibc serves
    blocks above its mmap threshold with fresh pages and gives the top of its heap back once 128
    KB are free, so the next step's tensors fault every page in again, zero-filled by the kernel:
    at 4,096 Symbol envs that was about 450,000 page faults per update and a sixth of its CPU time
    (``sys``), the cost PyTorch's CPU tuning guides avoid by preloading jemalloc or tcmalloc.
    These settings (blocks up to 32 MB, glibc's maximum, from the heap; the heap never trimmed
    below 2 GB free) do the same without a preload. The process keeps its peak memory until it
    exits. Returns whether they were applied: False off glibc (macOS, musl), where nothing
    changes.
    """
    import ctypes
    import platform

    if platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    return all(libc.mallopt(param, value) == 1 for param, value in _RETAIN)
