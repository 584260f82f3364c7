"""Argument checks for the environments' constructors and ``reset``.

Why: numpy and gymnasium reject bad arguments late and in their own words (a negative seed is
numpy's "expected non-negative integer", ``reset(seed=2**64)`` an ``OverflowError``,
``max_nodes=40000`` a ``Box`` dtype error), and some bad values are accepted silently (a Craft map
pool of 0 serves every formula as unsolvable). These checks run once per construction or per
seeded reset, never per step, and raise :class:`~ltl_envs.errors.ArgumentError` naming the
argument and the allowed range.
"""

from __future__ import annotations

import operator
from collections.abc import Iterable
from numbers import Real
from typing import Any

import numpy as np

from .errors import ArgumentError

#: Seeds are uint64 (the counter-based generator of :mod:`ltl_envs.rng`): ``[0, 2**64)``.
SEED_END = 1 << 64


def integer(name: str, value: Any, *, lo: int, hi: int | None = None,
            allowed: str | None = None) -> int:
    """``value`` as an ``int`` in ``[lo, hi]``; Python and numpy integers pass, bools, floats and
    strings do not (``int("15")`` or ``int(15.7)`` would hide a mistake). ``allowed`` words the
    range in the messages (e.g. ``"in [0, 2**64)"`` rather than 20 digits)."""
    wanted = f"an integer {allowed}" if allowed else "an integer"
    if isinstance(value, bool):
        raise ArgumentError(f"{name} must be {wanted}, got {value!r}")
    try:
        v = operator.index(value)
    except TypeError:
        raise ArgumentError(f"{name} must be {wanted}, got {value!r}") from None
    if v < lo or (hi is not None and v > hi):
        if allowed:
            raise ArgumentError(f"{name} must be {wanted}, got {v}")
        bounds = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ArgumentError(f"{name} must be {bounds}, got {v}")
    return v


def real(name: str, value: Any, *, lo: float, hi: float) -> float:
    """``value`` as a ``float`` in ``[lo, hi]`` (NaN is outside every range)."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ArgumentError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not lo <= v <= hi:
        raise ArgumentError(f"{name} must be in [{lo:g}, {hi:g}], got {v}")
    return v


def flag(name: str, value: Any) -> bool:
    """A bool (numpy's too); ``1`` or ``"yes"`` are refused rather than read as true."""
    if not isinstance(value, bool | np.bool_):
        raise ArgumentError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def seed_value(name: str, value: Any) -> int:
    """One uint64 seed."""
    return integer(name, value, lo=0, hi=SEED_END - 1, allowed="in [0, 2**64)")


def base_seed(seed: Any, num_envs: int, name: str = "seed") -> int | None:
    """A vector env's base seed: environment ``i`` gets ``seed + i``, so all of them must stay
    below ``2**64``."""
    if seed is None:
        return None
    s = seed_value(name, seed)
    if s + num_envs > SEED_END:
        raise ArgumentError(
            f"{name}={s} is too large for {num_envs} environments: environment i gets {name} + i, "
            f"which must be < 2**64 (pass {name} <= {SEED_END - num_envs})"
        )
    return s


def episode_seeds(seed: Any, num_envs: int) -> list[int] | None:
    """The per-environment seeds ``reset(seed=...)`` means: ``seed + i`` for an integer, the items
    of a list of ``num_envs`` integers as they are, None for None."""
    if seed is None:
        return None
    if isinstance(seed, (str, bytes)) or not isinstance(seed, Iterable) or (
        isinstance(seed, np.ndarray) and seed.ndim == 0
    ):
        s = base_seed(seed, num_envs)
        assert s is not None
        return [s + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ArgumentError(f"reset got {len(seeds)} seeds for {num_envs} environments")
    return [seed_value(f"seed[{i}]", s) for i, s in enumerate(seeds)]
