"""Stepping an augmented env beside the plain one, for the tests that check an augmentation
(commuted operands, renamed propositions) lives exactly the plain episode."""

from __future__ import annotations

import numpy as np


def step_in_lockstep(env, plain, actions, info_keys, plain_actions=None):
    """Step both envs (``plain`` with ``plain_actions``, default the same actions); assert equal
    rewards, terminations and ``info[key]`` for each of ``info_keys``. Returns ``(obs, plain
    obs, terminated, info)``."""
    obs, r, term, _, info = env.step(actions)
    pobs, pr, pterm, _, pinfo = plain.step(actions if plain_actions is None else plain_actions)
    np.testing.assert_array_equal(r, pr)
    np.testing.assert_array_equal(term, pterm)
    for key in info_keys:
        np.testing.assert_array_equal(info[key], pinfo[key])
    return obs, pobs, term, info
