"""Per-step action checks: accept what the declared action space contains, refuse the rest.

Why: RL libraries do not all hand actions over in the dtype we would pick. Stable-Baselines3 and
CleanRL-style loops sample ``MultiBinary`` actions from a Bernoulli distribution and pass float32
``0.0``/``1.0``; Gymnasium's ``MultiBinary.contains`` accepts those (any dtype whose values are
exactly 0 or 1), so refusing them would make the env reject actions its own space accepts. For
``Discrete`` Gymnasium accepts integers whose dtype casts safely to int64 (int8..int64,
uint8..uint32; its batched ``MultiDiscrete`` also bool) and no floats, not even ``2.0``; we
follow it, so ``single_action_space.contains(row)`` for every row and "``step(a)`` does not
raise" are the same test. (A vector env's batched ``action_space`` is Gymnasium's
``batch_space`` of it, which for ``MultiBinary`` is an int8 ``Box`` that refuses float32; we go by
the single space, whose rows the libraries sample.)

The checks run on every step, so they are whole-array numpy operations (no loop over
environments) and build their message only on failure. A message is one line: the env, the shape
or values expected, and what was given (the first offending value and its environment).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import ActionError

#: dtype kinds a MultiBinary action may have: bool, signed and unsigned integers, floats. Gymnasium
#: would also take complex and object arrays of 0/1; no library emits those, and a clear error
#: serves their author better.
_BINARY_KINDS = "biuf"


def _first_bad(bad: np.ndarray, a: np.ndarray) -> str:
    """``"<value> (env <i>)"`` for the first offending element, for a one-line message."""
    pos = np.unravel_index(int(np.argmax(bad)), a.shape)
    return f"{a[pos].item()!r} (env {pos[0]})"


def as_array(env_name: str, actions: Any) -> np.ndarray:
    """``np.asarray(actions)``, with a ragged nested list an :class:`ActionError`."""
    try:
        return np.asarray(actions)
    except (ValueError, TypeError):  # ragged nested lists
        raise ActionError(
            f"{env_name}: actions must be one array (rows of equal length), got {actions!r:.80}"
        ) from None


def binary(env_name: str, actions: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``actions`` as int8 0/1 of ``shape``, or :class:`ActionError`.

    Accepted: bool, integer or float arrays (or nested lists) whose values are exactly 0 or 1,
    i.e. what ``gymnasium.spaces.MultiBinary(shape).contains`` accepts. NaN, 0.5, 2 and strings
    are refused. ``what`` describes one env's action, for the messages.
    """
    a = as_array(env_name, actions)
    if a.shape != shape:
        raise ActionError(
            f"{env_name}: actions must have shape {shape} (one row per env: {what}), got "
            f"{a.shape}"
        )
    if a.dtype.kind not in _BINARY_KINDS:
        raise ActionError(
            f"{env_name}: actions must be 0/1 values (bool, integer or float dtype), got dtype "
            f"{a.dtype}"
        )
    if a.dtype.kind != "b":
        bad = (a != 0) & (a != 1)  # NaN compares unequal to both, so it is caught here too
        if bad.any():
            raise ActionError(
                f"{env_name}: action values must be 0 or 1, got {_first_bad(bad, a)}"
            )
    return a.astype(np.int8, copy=False)


def discrete(env_name: str, actions: Any, shape: tuple[int, ...], n: int, what: str) -> np.ndarray:
    """``actions`` as int64 in ``0..n-1`` of ``shape``, or :class:`ActionError`.

    Accepted: what ``gymnasium.spaces.MultiDiscrete`` (the batched ``Discrete(n)``) accepts,
    arrays whose dtype casts safely to int64 (bool, int8..int64, uint8..uint32) with values in
    range. Floats are refused even when integral, as Gymnasium refuses them (``Discrete(5)
    .contains(2.0)`` is False): a float action usually means a continuous policy head by mistake.
    """
    a = as_array(env_name, actions)
    if a.shape != shape:
        raise ActionError(
            f"{env_name}: actions must have shape {shape} (one per env: {what}), got {a.shape}"
        )
    if not np.can_cast(a.dtype, np.int64):
        raise ActionError(
            f"{env_name}: actions must be integers in 0..{n - 1} (a dtype that casts safely to "
            f"int64; floats are refused, as by the Discrete space), got dtype {a.dtype}"
        )
    a = a.astype(np.int64, copy=False)
    bad = (a < 0) | (a >= n)
    if bad.any():
        raise ActionError(
            f"{env_name}: actions must be in 0..{n - 1} ({what}), got {_first_bad(bad, a)}"
        )
    return a
