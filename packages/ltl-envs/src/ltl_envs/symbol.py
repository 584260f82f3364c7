"""The Symbol domain (paper section IV-A): each step the agent emits a valuation of k propositions.

Action: ``MultiBinary(k)`` (vector env: ``(num_envs, k)`` of 0/1 in any bool, integer or float
dtype, as the space's ``contains`` accepts; see :mod:`ltl_envs.actions`); bit ``i`` sets
proposition ``SYMBOL.propositions[i]`` (``a`` ... ``e``). Observation: the formula arrays
(see :mod:`ltl_envs.vector`) plus ``valuation`` (int8 ``(k,)``), the previous step's valuation,
zeros at reset (as in the authors' code, original-code.md section 5.1). Horizon 15 by default (the
corpus horizon). The trace the DFA reads is exactly the sequence of actions.

``rename_propositions=True`` (a training augmentation) shows each episode's formula with its
propositions renamed by a permutation drawn per episode, and renames each action back before the
DFA reads it: the episode is the renamed formula's, whose language is the original's renamed (the
same acceptance ratio, the same difficulty), so a corpus of N formulas trains like one of up to
N * k! that share its skeletons. ``valuation`` (observation) is the action as emitted;
``info["valuation"]`` and :meth:`formula` are the original formula's.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from ltl_datagen.automaton import DFA
from ltl_datagen.domains import SYMBOL
from ltl_datagen.formula import Formula, node_vocabulary

from . import actions as check_actions
from . import checks, rng
from .single import FormulaEnv
from .vector import FormulaVectorEnv


class SymbolVectorEnv(FormulaVectorEnv):
    """``num_envs`` Symbol environments stepped as arrays (see :mod:`ltl_envs.vector`)."""

    domain = SYMBOL
    env_name = "ltl_envs/Symbol-v0"
    action_help = f"one 0/1 per proposition {', '.join(SYMBOL.propositions)}"

    def __init__(
        self, corpus, split: str = "train", num_envs: int = 1, *,
        rename_propositions: bool = False, **kwargs: Any,
    ) -> None:
        self.rename_propositions = checks.flag("rename_propositions", rename_propositions)
        self._dfa_columns: list | None = None
        super().__init__(corpus, split, num_envs, **kwargs)
        k = SYMBOL.k
        self._powers = (1 << np.arange(k, dtype=np.int64))
        self._valuation = np.zeros((self.num_envs, k), dtype=np.int8)
        # perm[i, j]: the name proposition j goes by in env i's episode (identity unless renaming)
        self.perm = np.tile(np.arange(k, dtype=np.int64), (self.num_envs, 1))
        vocab = max(self.vocabulary.values()) + 1
        self._prop_kind = np.array([self.vocabulary[p] for p in SYMBOL.propositions], np.int64)
        # per env: node kind -> kind shown (propositions through perm, the rest unchanged)
        self._kind_map = np.tile(np.arange(vocab, dtype=np.int16), (self.num_envs, 1))
        # The corpus already holds each formula's DFA: load them all now (no Spot needed).
        self.bank.ensure_compiled(np.arange(self.bank.n))

    def _make_vocabulary(self) -> dict[str, int]:
        return node_vocabulary(SYMBOL)

    def _alphabet(self) -> tuple[str, ...]:
        return SYMBOL.propositions

    def _compile(self, row: int, formula: Formula) -> DFA:
        if self._dfa_columns is None:
            self._dfa_columns = [
                self.corpus.column(c)
                for c in ("dfa_props", "dfa_states", "dfa_table", "dfa_accepting")
            ]
        props, states, table, accepting = (c[row] for c in self._dfa_columns)
        width = 1 << len(props)
        return DFA(
            tuple(props), np.asarray(table, dtype=np.int32).reshape(states, width),
            np.asarray(accepting, dtype=bool),
        )

    def _domain_spaces(self) -> dict[str, gym.Space]:
        return {"valuation": gym.spaces.MultiBinary(SYMBOL.k)}

    def _action_space(self) -> gym.Space:
        return gym.spaces.MultiBinary(SYMBOL.k)

    def _check_actions(self, actions: Any) -> np.ndarray:
        return check_actions.binary(
            self.env_name, actions, (self.num_envs, SYMBOL.k), self.action_help
        )

    def _reset_world(self, idx: np.ndarray) -> None:
        self._valuation[idx] = 0
        if self.rename_propositions:
            u = rng.draws(self._seeds[idx], self._episode[idx], rng.STREAM_RENAME, SYMBOL.k)
            perm = np.argsort(u, axis=1, kind="stable")  # a uniform permutation per row
            self.perm[idx] = perm
            self._kind_map[idx[:, None], self._prop_kind[None, :]] = self._prop_kind[perm]

    def _step_world(self, actions: np.ndarray) -> np.ndarray:
        self._valuation[...] = actions
        bits = self._valuation.astype(np.int64)
        if self.rename_propositions:
            # proposition j holds when the name it goes by, perm[j], was emitted
            bits = np.take_along_axis(bits, self.perm, axis=1)
        return bits @ self._powers

    def _observation(self) -> dict[str, np.ndarray]:
        obs = super()._observation()
        if self.rename_propositions:
            obs["formula_kinds"] = np.take_along_axis(
                self._kind_map, obs["formula_kinds"].astype(np.int64), axis=1
            )
        return obs

    def _domain_obs(self) -> dict[str, np.ndarray]:
        return {"valuation": self._valuation.copy()}


class SymbolEnv(FormulaEnv):
    """A single Symbol environment: a :class:`SymbolVectorEnv` of one (same kwargs)."""

    vector_class = SymbolVectorEnv
    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "render_fps": 4}
