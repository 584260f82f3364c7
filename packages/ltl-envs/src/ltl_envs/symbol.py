"""The Symbol domain (paper section IV-A): each step the agent emits a valuation of k propositions.

Action: ``MultiBinary(k)`` (vector env: ``(num_envs, k)`` of 0/1 in any bool, integer or float
dtype, as the space's ``contains`` accepts; see :mod:`ltl_envs.actions`); bit ``i`` sets
proposition ``SYMBOL.propositions[i]`` (``a`` ... ``e``). Observation: the formula arrays
(see :mod:`ltl_envs.vector`) plus ``valuation`` (int8 ``(k,)``), the previous step's valuation,
zeros at reset (as in the authors' code, original-code.md section 5.1). Horizon 15 by default (the
corpus horizon). The trace the DFA reads is exactly the sequence of actions.

``rename_propositions=True`` (a training augmentation, :mod:`ltl_envs.vector`): the five
propositions are renamed by one permutation per episode and each action is renamed back before
the DFA reads it, so a corpus of N formulas trains like one of up to N * k! that share its
skeletons. ``valuation`` (observation) is the action as emitted; ``info["valuation"]`` and
:meth:`formula` are the original formula's.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from ltl_datagen.automaton import DFA
from ltl_datagen.domains import SYMBOL
from ltl_datagen.formula import Formula, node_vocabulary

from . import actions as check_actions
from .single import FormulaEnv
from .vector import FormulaVectorEnv


class SymbolVectorEnv(FormulaVectorEnv):
    """``num_envs`` Symbol environments stepped as arrays (see :mod:`ltl_envs.vector`)."""

    domain = SYMBOL
    env_name = "ltl_envs/Symbol-v0"
    action_help = f"one 0/1 per proposition {', '.join(SYMBOL.propositions)}"

    #: Symbol's propositions are interchangeable: renaming permutes all of them.
    rename_groups = (tuple(range(SYMBOL.k)),)

    def __init__(self, corpus, split: str = "train", num_envs: int = 1, **kwargs: Any) -> None:
        self._dfa_columns: list | None = None
        super().__init__(corpus, split, num_envs, **kwargs)
        k = SYMBOL.k
        self._powers = (1 << np.arange(k, dtype=np.int64))
        self._valuation = np.zeros((self.num_envs, k), dtype=np.int8)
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

    def _step_world(self, actions: np.ndarray) -> np.ndarray:
        self._valuation[...] = actions
        return self._original_valuations(self._valuation.astype(np.int64) @ self._powers)

    def _domain_obs(self) -> dict[str, np.ndarray]:
        return {"valuation": self._valuation.copy()}


class SymbolEnv(FormulaEnv):
    """A single Symbol environment: a :class:`SymbolVectorEnv` of one (same kwargs)."""

    vector_class = SymbolVectorEnv
    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "render_fps": 4}
