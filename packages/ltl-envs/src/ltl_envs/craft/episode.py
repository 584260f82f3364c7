"""One rendered Craft episode, for the commands that draw episodes (``ltl-envs show``,
``ltl-agent show``): the frames, the rewards and how the episode ended."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

#: ``act(t, obs) -> action`` for step ``t`` (0-based) of environment 0.
Policy = Callable[[int, dict[str, Any]], Any]


@dataclass(frozen=True)
class Episode:
    frames: list[np.ndarray]
    """RGB (H, W, 3) uint8: the start, then one per step."""
    rewards: list[float]
    result: str
    """``success``, ``violation`` or ``failure`` (the horizon ended it unaccepted)."""

    @property
    def steps(self) -> int:
        """Steps until the DFA first accepted on a success (what evaluation's mean steps and
        optimality gap count: a Craft episode runs on to the horizon, which must keep it
        accepted), else the episode's length."""
        if self.result == "success":
            return next(t for t, r in enumerate(self.rewards, 1) if r >= 0.99)
        return len(self.rewards)

    @property
    def total(self) -> float:
        return float(sum(self.rewards))


def record(env: Any, obs: dict[str, Any], act: Policy) -> Episode:
    """Run environment 0 of ``env`` (a ``CraftVectorEnv`` with ``render_mode="rgb_array"`` and
    ``autoreset=False``, just reset to ``obs``) under ``act`` until the episode ends."""
    frames, rewards = [env.render_env(0)], []
    for t in range(env.horizon):
        action = np.asarray(act(t, obs), dtype=np.int64).reshape(env.num_envs)
        obs, reward, term, trunc, info = env.step(action)
        frames.append(env.render_env(0))
        rewards.append(float(reward[0]))
        if term[0] or trunc[0]:
            result = ("success" if info["success"][0]
                      else "violation" if info["violation"][0] else "failure")
            return Episode(frames, rewards, result)
    raise RuntimeError(f"the episode outlived the horizon ({env.horizon} steps)")  # env bug
