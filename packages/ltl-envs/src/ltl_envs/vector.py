"""The batched environment all domains share: formula drawing, DFA stepping, rewards, autoreset.

The vector env is the real implementation (DESIGN.md section 5); a single env is a batch of one
(:mod:`ltl_envs.single`). A domain subclass supplies the world: its spaces, how a step's actions
become valuations over the domain's alphabet, and its part of the observation.

**Autoreset: SAME_STEP.** When an episode ends in :meth:`step`, the environment is reset inside
the same call: the returned observation is the new episode's first one, and the final observation
of the finished episode is in ``info["final_obs"]`` (a dict of full-batch arrays, valid where
``info["_final_obs"]``). Every other ``info`` entry describes the step just taken, i.e. for an
environment whose episode ended, the finished episode.

**info** (arrays of length ``num_envs``, valid for every environment):

* ``dfa_state`` (int64): DFA state after the step;
* ``violation`` (bool): the step entered a dead DFA state (reward -1, terminated);
* ``elapsed`` (int64): steps taken in the episode, including this one;
* ``valuation`` (int64): the step's valuation as a bit set over the domain's alphabet (Symbol: bit
  ``i`` = proposition ``i``; Craft: :data:`ltl_envs.craft.world.ALPHABET`), i.e. the trace letter;
* ``success`` (bool), ``formula_id`` (int64 corpus row id): with masks ``_success`` and
  ``_formula_id`` that are True exactly where the episode ended at this step (Gymnasium's
  convention for "at episode end"); ``formula_id`` is nevertheless right for every environment.

**Termination.** An episode ends on a violation or after ``horizon`` steps; both are reported as
``terminated`` (the horizon is part of the task: success is judged at step T), ``truncated`` is
always False.

**Selection.** ``"uniform"``: each reset draws a formula uniformly from the candidates (the split's
formulas with ``elements <= set_max_elements(k)``); ``"sequential"``: the k-th reset overall (in
environment order within a step) gets candidate ``k mod n``; a callable
``fn(rng: numpy.random.Generator, candidate_ids: numpy.ndarray) -> int`` returns a corpus row id
(called once per resetting environment: a Python loop, so slower).

**Commuted operands** (``commute_operands=True``, a training augmentation for every domain): each
episode shows every ``&`` and ``|`` node of its tree with its two operands in an order drawn per
episode and node (a fair coin each). The network reads a binary node's children in order, so
``a & F b`` and ``F b & a`` are different inputs to it although they are one formula; the DFA,
the rewards and ``info`` are untouched (the formula is the same, only its picture changes). Only
``formula_children`` differs from the plain env's: the two child columns of a flipped node are
swapped, which keeps every child after its parent (the order the network's plan relies on).

**Renamed propositions** (``rename_propositions=True``, a training augmentation): each episode
draws a permutation of the domain's interchangeable propositions (:attr:`rename_groups`: Symbol's
five, Craft's four workshops among themselves and four resources among themselves), shows the
formula with every proposition (and, in Craft, its ``closer_`` twin) renamed by it, and has the
domain run the renamed episode: Symbol renames each action back before the DFA reads it, Craft
also renames the map's objects. The episode is the renamed formula's, isomorphic to the original
one (same language up to renaming, same difficulty, same optimal plans), so a corpus of N
formulas trains like many more that share its skeletons. ``perm[i, j]`` is the name proposition
``j`` goes by in env ``i``'s episode; ``info["valuation"]``, the DFA and :meth:`formula` stay the
original formula's.

**Augmentation seeds.** Both augmentations draw from the episode seeds unless a reset passes
``options={"augment_seeds": seeds}`` (one per environment, like a list ``seed``): then the
renamings and operand orders come from those, and everything else (formulas, Craft's maps) still
from the episode seeds. Environments with equal episode seeds and different augmentation seeds
run one episode under different pictures: what a view ensemble (``ltl-agent eval --views``)
needs, the same map in every view of a Craft formula.

**Clock** (``clock=True``, not in the paper): the observation gains ``clock``, a one-hot int8
``(horizon + 1,)`` of the steps taken so far (index 0 at reset, ``horizon`` in a final
observation). Success is judged at the horizon, and many hard LTLf formulas are satisfied only by
acting at the right step (``c U (G !c & X c)``: c until the last step, then not c), which an agent
that sees only the last valuation must count out in its recurrent state.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ltl_datagen.automaton import DFA
from ltl_datagen.corpus import Corpus, read_corpus
from ltl_datagen.domains import Domain
from ltl_datagen.errors import CorpusError as DatagenCorpusError
from ltl_datagen.formula import Formula, ap

from . import checks, rng
from .errors import ArgumentError, CorpusDomainError, CorpusError, LtlEnvsError, SelectionError
from .formulas import FormulaBank
from .rewards import decay_table, step_outcome

#: Binary operators whose operands may be shown in either order (``commute_operands``).
COMMUTATIVE = ("&", "|")

Selection = str | Callable[[np.random.Generator, np.ndarray], int]

#: Largest ``max_nodes``: the tree observation arrays are int16 (child indices < max_nodes).
MAX_NODES_LIMIT = int(np.iinfo(np.int16).max) + 1


def load_corpus(corpus: str | Path | Corpus, domain: Domain, env_name: str) -> Corpus:
    """Open a corpus and check it belongs to ``domain``.

    ltl-datagen's ``CorpusError`` is re-raised as this package's :class:`CorpusError` (which is
    both), so the environments keep their promise that every user error is an ``LtlEnvsError``.
    """
    if isinstance(corpus, Corpus):
        c = corpus
    elif isinstance(corpus, (str, Path)):
        try:
            c = read_corpus(corpus)
        except DatagenCorpusError as exc:
            raise CorpusError(str(exc)) from exc
    else:
        raise ArgumentError(
            f"corpus must be a path to a corpus file or an ltl_datagen Corpus, got {corpus!r}"
        )
    if c.domain.name != domain.name:
        raise CorpusDomainError(
            f"corpus {c.path or '<in memory>'} is a {c.domain.name!r} corpus, but {env_name} "
            f"needs a {domain.name!r} one (make it with `ltl-datagen make --domain "
            f"{domain.name}`, or use ltl_envs/{c.domain.name.capitalize()}-v0)"
        )
    return c


class FormulaVectorEnv(VectorEnv):
    """Shared batched machinery; see the module docstring for the API it implements."""

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.SAME_STEP,
        "render_modes": [],
    }
    domain: ClassVar[Domain]
    env_name: ClassVar[str]
    #: One environment's action in words, for :class:`~ltl_envs.errors.ActionError` messages.
    action_help: ClassVar[str]
    #: Groups of proposition indices (``domain.propositions`` order) that ``rename_propositions``
    #: permutes among themselves: propositions the domain treats alike. Empty: no renaming.
    rename_groups: ClassVar[tuple[tuple[int, ...], ...]] = ()

    def __init__(
        self,
        corpus: str | Path | Corpus,
        split: str = "train",
        num_envs: int = 1,
        *,
        selection: Selection = "uniform",
        horizon: int | None = None,
        reward_decay: float = 0.8,
        max_nodes: int | None = None,
        seed: int | None = None,
        render_mode: str | None = None,
        autoreset: bool = True,
        formula_view: str = "static",
        commute_operands: bool = False,
        rename_propositions: bool = False,
        clock: bool = False,
        max_episode_steps: int | None = None,  # passed by gymnasium.make_vec; the horizon rules
    ) -> None:
        num_envs = checks.integer("num_envs", num_envs, lo=1)
        if not (isinstance(selection, str) and selection in ("uniform", "sequential")) and not (
            callable(selection)
        ):
            raise SelectionError(
                f"selection must be 'uniform', 'sequential' or a callable, got {selection!r}"
            )
        reward_decay = checks.real("reward_decay", reward_decay, lo=0.0, hi=1.0)
        seed = checks.base_seed(seed, num_envs)
        if horizon is not None:
            horizon = checks.integer("horizon", horizon, lo=1)
        if max_nodes is not None:
            # Tree arrays are int16 and child indices go up to max_nodes - 1.
            max_nodes = checks.integer("max_nodes", max_nodes, lo=1, hi=MAX_NODES_LIMIT)
        if not isinstance(split, str):
            raise ArgumentError(f"split must be a split name (a string), got {split!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ArgumentError(
                f"render_mode {render_mode!r} is not supported by {self.env_name}; "
                f"choose one of {self.metadata['render_modes'] or 'none'}"
            )
        self.commute_operands = checks.flag("commute_operands", commute_operands)
        self.rename_propositions = checks.flag("rename_propositions", rename_propositions)
        if self.rename_propositions and not self.rename_groups:
            raise ArgumentError(f"{self.env_name} has no interchangeable propositions to rename")
        self.clock = checks.flag("clock", clock)
        self.corpus = load_corpus(corpus, self.domain, self.env_name)
        self.horizon = horizon if horizon is not None else self.corpus.horizon
        self.num_envs = num_envs
        self.split = split
        self.reward_decay = float(reward_decay)
        self.render_mode = render_mode
        self._autoreset = autoreset
        self._selection = selection
        self.vocabulary = self._make_vocabulary()
        self.bank = FormulaBank(
            self.corpus, split, alphabet=self._alphabet(), vocabulary=self.vocabulary,
            max_nodes=max_nodes, transform=self._transform, compile=self._compile,
            view=formula_view,
        )
        self.formula_view = formula_view
        # kind id -> whether its operands commute (& and |), for commute_operands
        vocab_size = max(self.vocabulary.values()) + 1
        self._commutes = np.zeros(vocab_size, dtype=bool)
        self._commutes[[self.vocabulary[op] for op in COMMUTATIVE]] = True
        self.max_nodes = self.bank.max_nodes
        self.num_formulas = self.bank.n
        self._max_elements: int | None = None
        self._cand = self.bank.candidates(None)
        self._decay = decay_table(self.reward_decay, self.horizon)

        n = self.num_envs
        self.single_observation_space = gym.spaces.Dict(
            {
                "formula_kinds": gym.spaces.Box(
                    0, max(self.vocabulary.values()), (self.max_nodes,), np.int16
                ),
                "formula_children": gym.spaces.Box(
                    -1, self.max_nodes - 1, (self.max_nodes, 2), np.int16
                ),
                "formula_mask": gym.spaces.MultiBinary(self.max_nodes),
                **({"clock": gym.spaces.MultiBinary(self.horizon + 1)} if self.clock else {}),
                **self._domain_spaces(),
            }
        )
        self.single_action_space = self._action_space()
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)

        self._seed = seed
        self._seeds: np.ndarray | None = None
        self._augment: np.ndarray | None = None  # augmentation seeds, None: the episode seeds
        self._episode = np.zeros(n, dtype=np.uint64)
        self._sequential_counter = 0
        self._py_rng = np.random.default_rng(seed)
        self.f = np.zeros(n, dtype=np.int64)  # formula position in the split, per env
        self.q = np.zeros(n, dtype=np.int64)  # DFA state
        self.t = np.zeros(n, dtype=np.int64)  # steps taken
        self.stay = np.zeros(n, dtype=np.int64)
        self._needs_reset = np.ones(n, dtype=bool)
        self._kinds = np.zeros((n, self.max_nodes), dtype=np.int16)
        self._children = np.full((n, self.max_nodes, 2), -1, dtype=np.int16)
        self._mask = np.zeros((n, self.max_nodes), dtype=np.int8)
        # commute_operands: per env and node, whether this episode shows its operands swapped
        self._flip = np.zeros((n, self.max_nodes), dtype=bool)
        self._init_renaming(vocab_size)

    # ------------------------------------------------------------------ domain hooks
    def _make_vocabulary(self) -> dict[str, int]:
        raise NotImplementedError

    def _alphabet(self) -> tuple[str, ...]:
        raise NotImplementedError

    def _transform(self, formula: Formula) -> Formula:
        return formula

    def _compile(self, row: int, formula: Formula) -> DFA:
        raise NotImplementedError

    def _domain_spaces(self) -> dict[str, gym.Space]:
        raise NotImplementedError

    def _action_space(self) -> gym.Space:
        raise NotImplementedError

    def _check_actions(self, actions: Any) -> np.ndarray:
        """The batch as the world wants it, accepting exactly what ``action_space`` contains
        (:mod:`ltl_envs.actions`); anything else is an :class:`~ltl_envs.errors.ActionError`."""
        raise NotImplementedError

    def _reset_world(self, idx: np.ndarray) -> None:
        raise NotImplementedError

    def _prepare_worlds(self, positions: np.ndarray) -> None:
        """Build now whatever the world caches per formula (Craft: its pool of solvable maps)."""

    def _step_world(self, actions: np.ndarray) -> np.ndarray:
        """Advance the worlds; return each env's valuation (int64 bit set over the alphabet)."""
        raise NotImplementedError

    def _domain_obs(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _episode_info(self, info: dict[str, Any], done: np.ndarray) -> None:
        """Add domain entries to a step's info (before the done envs are reset)."""

    def _reset_info(self, info: dict[str, Any]) -> None:
        """Add domain entries to reset's info."""

    # ------------------------------------------------------------------ renaming
    def _init_renaming(self, vocab_size: int) -> None:
        """Identity renamings, and the alphabet's layout: the alphabet is layers of ``k`` letters
        (Symbol: the propositions; Craft: the propositions, then their ``closer_`` twins), and a
        letter is renamed with its proposition, ``index % k``."""
        n, k = self.num_envs, self.domain.k
        alphabet = self._alphabet()
        if len(alphabet) % k:
            raise AssertionError(f"{self.env_name}: alphabet of {len(alphabet)} letters is not "
                                 f"layers of the {k} propositions")
        self._layers = k * np.arange(len(alphabet) // k, dtype=np.int64)
        self._letter_powers = 1 << np.arange(len(alphabet), dtype=np.int64)
        # per env, alphabet letter -> the letter it goes by (propositions through perm)
        self._letter_perm = np.tile(np.arange(len(alphabet), dtype=np.int64), (n, 1))
        self._letter_kind = np.array([self.vocabulary[a] for a in alphabet], np.int64)
        # per env: node kind -> kind shown (letters through _letter_perm, the rest unchanged)
        self._kind_map = np.tile(np.arange(vocab_size, dtype=np.int16), (n, 1))

    def _draw_renamings(self, idx: np.ndarray) -> None:
        """A uniform permutation within each of :attr:`rename_groups` per starting episode."""
        k = self.domain.k
        u = rng.draws(self._augment_seeds(idx), self._episode[idx], rng.STREAM_RENAME, k)
        perm = np.tile(np.arange(k, dtype=np.int64), (idx.size, 1))
        for group in self.rename_groups:
            g = np.asarray(group, dtype=np.int64)
            perm[:, g] = g[np.argsort(u[:, g], axis=1, kind="stable")]
        letters = (perm[:, None, :] + self._layers[None, :, None]).reshape(idx.size, -1)
        self._letter_perm[idx] = letters
        self._kind_map[idx[:, None], self._letter_kind[None, :]] = self._letter_kind[letters]

    @property
    def perm(self) -> np.ndarray:
        """(num_envs, k): ``perm[i, j]`` is the name proposition ``j`` goes by in env ``i``'s
        episode (identity unless renaming); the first layer of the letters' renaming."""
        return self._letter_perm[:, : self.domain.k]

    def _original_valuations(self, renamed: np.ndarray) -> np.ndarray:
        """Bit sets over the alphabet as the renamed episodes produced them -> the original
        formula's: letter ``a`` holds when the letter it goes by, ``_letter_perm[:, a]``, held.
        ``renamed`` is (num_envs,) or (num_envs, A): several candidates per env."""
        if not self.rename_propositions:
            return renamed
        perm = self._letter_perm.reshape(self.num_envs, *[1] * (renamed.ndim - 1), -1)
        bits = (renamed[..., None] >> perm) & 1
        return bits @ self._letter_powers

    def would_violate(self, valuations: np.ndarray) -> np.ndarray:
        """(num_envs, A) candidate valuations of the next step, as the episode's world gives them
        (renamed where renaming is on) -> (num_envs, A) bool: whether a step giving each would
        enter a dead DFA state, i.e. end the episode in a violation.

        A training signal (the counterfactual outcome of every candidate step, from the env's own
        automaton), never part of the observation: an agent that acts on it would be reading the
        automaton, not the formula."""
        valuations = np.asarray(valuations, dtype=np.int64)
        n, a = valuations.shape
        if n != self.num_envs:
            raise LtlEnvsError(f"{self.env_name}: would_violate takes ({self.num_envs}, A) "
                               f"valuations, got {valuations.shape}")
        f, q = np.repeat(self.f, a), np.repeat(self.q, a)
        new = self.bank.next_state(f, q, self._original_valuations(valuations).reshape(-1))
        return self.bank.dead(f, new).reshape(n, a)

    def precompute(self) -> None:
        """Compile every formula of the split (and build what the world keeps per formula: a
        Craft formula's pool of solvable maps) now instead of the first time it is drawn.

        Episodes are unchanged: only when the work is done moves. Without it, the first
        thousands of episodes of a Craft env read and check automata and map pools from the
        disk cache (or search them), so a benchmark timing a few updates would time mostly that.
        """
        every = np.arange(self.bank.n)
        self.bank.ensure_compiled(every)
        self._prepare_worlds(every)

    # ------------------------------------------------------------------ curriculum
    def set_max_elements(self, k: int | None) -> None:
        """Draw only formulas with ``elements <= k`` from the next reset on (None: all)."""
        self._cand = self.bank.candidates(k)
        self._max_elements = k

    @property
    def max_elements(self) -> int | None:
        return self._max_elements

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset all environments (or those of ``options["reset_mask"]``).

        ``seed=s`` seeds environment ``i`` with ``s + i`` (a list gives one seed per environment;
        seeds are in ``[0, 2**64)``) and restarts the episode counters, so the same seed replays
        the same episodes. ``options["augment_seeds"]`` (same forms as ``seed``): the seeds of the
        renaming and operand-order draws instead of the episode seeds (module docstring), until
        the next seeded reset.
        """
        n = self.num_envs
        seeds = checks.episode_seeds(seed, n)
        augment = None if options is None else options.get("augment_seeds")
        if augment is not None:
            self._augment = np.asarray(checks.episode_seeds(augment, n), dtype=np.uint64)
        elif seeds is not None:
            self._augment = None
        if seeds is not None:
            self._seeds = np.asarray(seeds, dtype=np.uint64)
            self._episode[:] = 0
            self._sequential_counter = 0
            self._py_rng = np.random.default_rng(seeds[0])
        elif self._seeds is None:
            base = self._seed if self._seed is not None else rng.fresh_seed()
            self._seeds = (np.uint64(base) + np.arange(n, dtype=np.uint64)).astype(np.uint64)
        mask = None if options is None else options.get("reset_mask")
        if mask is None:
            idx = np.arange(n)
        else:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != (n,):
                raise ArgumentError(f"reset_mask must have shape ({n},), got {mask.shape}")
            idx = np.flatnonzero(mask)
        self._begin(idx)
        info: dict[str, Any] = {
            "formula_id": self.bank.ids[self.f],
            "dfa_state": self.q.copy(),
        }
        self._reset_info(info)
        return self._observation(), info

    def step(self, actions: Any):
        if self._seeds is None:
            raise LtlEnvsError(f"{self.env_name}: call reset() before step()")
        if not self._autoreset and self._needs_reset.any():
            raise LtlEnvsError(f"{self.env_name}: the episode has ended; call reset() first")
        actions = self._check_actions(actions)
        valuations = self._step_world(actions)
        f = self.f
        new = self.bank.next_state(f, self.q, valuations)
        self.t += 1
        out = step_outcome(
            self.q, new, self.bank.accepting(f, new), self.bank.dead(f, new), self.t, self.stay,
            self.horizon, self._decay,
        )
        self.q = new
        self.stay = out.stay
        if self.bank.view == "progressed":
            self._kinds, children, self._mask = self.bank.trees(f, new)
            self._children = self._commuted(self._kinds, children, self._flip)
        done = out.terminated
        info: dict[str, Any] = {
            "dfa_state": new.copy(),
            "violation": out.violation,
            "elapsed": self.t.copy(),
            "valuation": valuations,
            "success": out.success & done,
            "_success": done,
            "formula_id": self.bank.ids[f],
            "_formula_id": done,
        }
        self._episode_info(info, done)
        obs = self._observation()
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self._autoreset:
            if done.any():
                idx = np.flatnonzero(done)
                info["final_obs"] = obs
                info["_final_obs"] = done
                self._begin(idx)
                obs = self._observation()
        else:
            self._needs_reset = done.copy()
        return obs, out.reward, done, truncated, info

    # ------------------------------------------------------------------ internals
    def _begin(self, idx: np.ndarray) -> None:
        """Start new episodes in environments ``idx``: draw formulas, reset worlds."""
        if idx.size == 0:
            return
        pos = self._draw_formulas(idx)
        self.bank.ensure_compiled(pos)
        self._episode[idx] += np.uint64(1)
        self.f[idx] = pos
        self.q[idx] = 0
        self.t[idx] = 0
        self.stay[idx] = 0
        self._needs_reset[idx] = False
        kinds, children, mask = self.bank.trees(pos, np.zeros(idx.size, dtype=np.int64))
        if self.commute_operands:
            u = rng.draws(self._augment_seeds(idx), self._episode[idx], rng.STREAM_COMMUTE,
                          self.max_nodes)
            self._flip[idx] = (u & np.uint64(1)).astype(bool)
            children = self._commuted(kinds, children, self._flip[idx])
        self._kinds[idx] = kinds
        self._children[idx] = children
        self._mask[idx] = mask
        if self.rename_propositions:
            self._draw_renamings(idx)
        self._reset_world(idx)

    def _augment_seeds(self, idx: np.ndarray) -> np.ndarray:
        """The seeds the augmentations of environments ``idx`` draw from (see :meth:`reset`)."""
        return (self._seeds if self._augment is None else self._augment)[idx]

    def _commuted(self, kinds: np.ndarray, children: np.ndarray, flip: np.ndarray) -> np.ndarray:
        """``children`` with the operands of the commutative nodes marked in ``flip`` swapped
        (the arrays as given when ``commute_operands`` is off)."""
        if not self.commute_operands:
            return children
        swap = flip & self._commutes[kinds]
        return np.where(swap[:, :, None], children[:, :, ::-1], children)

    def _draw_formulas(self, idx: np.ndarray) -> np.ndarray:
        cand = self._cand
        sel = self._selection
        if sel == "uniform":
            u = rng.draws(self._seeds[idx], self._episode[idx], rng.STREAM_FORMULA, 1)[:, 0]
            return cand[rng.below(u, cand.size)]
        if sel == "sequential":
            k = self._sequential_counter + np.arange(idx.size)
            self._sequential_counter += idx.size
            return cand[k % cand.size]
        ids = self.bank.ids[cand]
        out = np.empty(idx.size, dtype=np.int64)
        for j in range(idx.size):
            rid = sel(self._py_rng, ids)
            pos = self.bank.position_of(int(rid))
            if self._max_elements is not None and self.bank.elements[pos] > self._max_elements:
                raise SelectionError(
                    f"selection callback returned formula id {rid}, which is not a candidate "
                    f"(it has more than {self._max_elements} elements)"
                )
            out[j] = pos
        return out

    def _observation(self) -> dict[str, np.ndarray]:
        if self.rename_propositions:
            kinds = np.take_along_axis(self._kind_map, self._kinds.astype(np.int64), axis=1)
        else:
            kinds = self._kinds.copy()
        obs = {
            "formula_kinds": kinds,
            "formula_children": self._children.copy(),
            "formula_mask": self._mask.copy(),
        }
        if self.clock:
            tick = np.zeros((self.num_envs, self.horizon + 1), dtype=np.int8)
            tick[np.arange(self.num_envs), np.minimum(self.t, self.horizon)] = 1
            obs["clock"] = tick
        obs.update(self._domain_obs())
        return obs

    # ------------------------------------------------------------------ conveniences
    def formula(self, env_index: int = 0) -> Formula:
        """The raw corpus formula environment ``env_index`` is running."""
        return self.bank.formulas[int(self.f[env_index])]

    def shown_formula(self, formula: Formula, env_index: int = 0) -> Formula:
        """``formula`` (over the alphabet) as environment ``env_index``'s episode names its
        propositions: renamed by the episode's permutation under ``rename_propositions``, else
        ``formula`` itself."""
        if not self.rename_propositions:
            return formula
        alphabet = self._alphabet()
        names = {a: ap(alphabet[b]) for a, b in zip(alphabet, self._letter_perm[env_index])}
        return formula.replace_ap(names)

    def run_formula(self, env_index: int = 0) -> Formula:
        """The formula the observation shows and the DFA of environment ``env_index`` runs: the
        corpus formula in ``! & | X F G U`` (:func:`ltl_envs.formulas.run_form`; Craft: then
        closer-until)."""
        return self.bank.run_formulas[int(self.f[env_index])]
