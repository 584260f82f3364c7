"""A single environment as a batch of one.

:class:`FormulaEnv` wraps a vector env with ``num_envs=1`` and no autoreset, and unbatches its
arrays, so single and vector environments share every line of dynamics (and, with seed ``s + i``,
a single env replays environment ``i`` of a vector env seeded with ``s``). After an episode ends,
``step`` raises until ``reset`` is called.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from . import actions, checks
from .errors import ActionError
from .vector import FormulaVectorEnv


class FormulaEnv(gym.Env):
    """Single-environment view of a domain's vector env (constructor kwargs are the same)."""

    vector_class: ClassVar[type[FormulaVectorEnv]]

    def __init__(self, corpus, split: str = "train", **kwargs: Any) -> None:
        kwargs.pop("num_envs", None)
        self.vector = self.vector_class(corpus, split, 1, autoreset=False, **kwargs)
        self.render_mode = self.vector.render_mode
        self.observation_space = self.vector.single_observation_space
        self.action_space = self.vector.single_action_space

    # Attributes the agent reads on ``env.unwrapped``.
    @property
    def vocabulary(self) -> dict[str, int]:
        return self.vector.vocabulary

    @property
    def max_nodes(self) -> int:
        return self.vector.max_nodes

    @property
    def domain(self):
        return self.vector.domain

    @property
    def horizon(self) -> int:
        return self.vector.horizon

    @property
    def num_formulas(self) -> int:
        return self.vector.num_formulas

    def set_max_elements(self, k: int | None) -> None:
        self.vector.set_max_elements(k)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        # Checked before gymnasium seeds np_random, which has its own error for a bad seed.
        checks.base_seed(seed, 1)
        super().reset(seed=seed)
        obs, info = self.vector.reset(seed=seed, options=options)
        return _first(obs), _first(info)

    def step(self, action: Any):
        # The vector env checks dtype and values; the shape is checked here so that the message
        # speaks of one action, not of a batch of one (``[3]`` for Craft is not ``3``).
        a = actions.as_array(self.vector.env_name, action)
        if a.shape != self.action_space.shape:
            raise ActionError(
                f"{self.vector.env_name}: an action must have shape {self.action_space.shape} "
                f"({self.vector.action_help}), got {a.shape}"
            )
        a = a[None]
        obs, reward, terminated, truncated, info = self.vector.step(a)
        return (
            _first(obs), float(reward[0]), bool(terminated[0]), bool(truncated[0]), _first(info)
        )

    def render(self):
        return self.vector.render_env(0) if self.render_mode is not None else None


def _first(d: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in d.items():
        if k.startswith("_"):
            continue
        if isinstance(v, dict):
            out[k] = _first(v)
        else:
            x = v[0]
            out[k] = x.item() if isinstance(x, np.generic) else x
    return out
