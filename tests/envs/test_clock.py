"""clock=True: the observation shows the steps taken so far, one-hot, and nothing else changes."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ltl_envs import CraftVectorEnv, SymbolVectorEnv
from ltl_envs.errors import LtlEnvsError


def test_the_clock_shows_the_steps_taken_and_the_episode_is_unchanged(symbol_corpus):
    n = 16
    env = SymbolVectorEnv(symbol_corpus, "train", n, seed=3, clock=True)
    plain = SymbolVectorEnv(symbol_corpus, "train", n, seed=3)
    assert "clock" not in plain.single_observation_space.spaces
    assert env.single_observation_space["clock"] == gym.spaces.MultiBinary(env.horizon + 1)
    obs, _ = env.reset()
    pobs, _ = plain.reset()
    assert (obs["clock"][:, 0] == 1).all() and obs["clock"].sum() == n
    rng = np.random.default_rng(0)
    elapsed = np.zeros(n, dtype=np.int64)
    ended = 0
    for _ in range(3 * env.horizon):
        act = (rng.random((n, 5)) < 0.5).astype(np.int8)
        obs, r, term, _, info = env.step(act)
        pobs, pr, pterm, _, _ = plain.step(act)
        np.testing.assert_array_equal(r, pr)
        np.testing.assert_array_equal(term, pterm)
        for key in pobs:
            np.testing.assert_array_equal(obs[key], pobs[key])
        np.testing.assert_array_equal(info["elapsed"], elapsed + 1)
        elapsed = np.where(term, 0, elapsed + 1)
        assert obs["clock"].dtype == np.int8 and (obs["clock"].sum(1) == 1).all()
        np.testing.assert_array_equal(obs["clock"].argmax(1), elapsed)
        if term.any():
            final = info["final_obs"]["clock"][term]
            np.testing.assert_array_equal(final.argmax(1), info["elapsed"][term])
            ended += int(term.sum())
        assert env.observation_space.contains(obs)
    assert ended > 0
    with pytest.raises(LtlEnvsError, match="clock must be True or False"):
        SymbolVectorEnv(symbol_corpus, "train", 1, clock="on")


def test_craft_shows_the_clock_too(craft_corpus):
    env = CraftVectorEnv(craft_corpus, "train", 4, seed=0, clock=True, map_pool=2, map_bank=8)
    obs, _ = env.reset()
    assert obs["clock"].shape == (4, env.horizon + 1) and (obs["clock"][:, 0] == 1).all()
    obs, *_ = env.step(np.zeros(4, dtype=np.int64))
    assert (obs["clock"][:, 1] == 1).all()
