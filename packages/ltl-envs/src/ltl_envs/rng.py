"""Counter-based random numbers: one independent stream per (seed, environment, episode).

Why not one ``numpy.random.Generator`` per environment: drawing for the environments that reset in
a step would need a Python loop over them. A SplitMix64 hash of (seed, episode, stream, draw) gives
the same independence as separate generators but is computed for the whole batch at once, and it
makes environment ``i`` of a vector env seeded with ``s`` identical to a single env seeded with
``s + i`` (Gymnasium's convention for vector seeding).
"""

from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)

#: Stream ids, so the draws for different purposes never coincide.
STREAM_FORMULA = 1
STREAM_MAP = 2
STREAM_MAP_CANDIDATE = 3
#: Evaluation maps (``novel_maps=True``): a stream disjoint from training's candidates.
STREAM_NOVEL_MAP_CANDIDATE = 4
#: Symbol's proposition renaming (``rename_propositions=True``), one permutation per episode.
STREAM_RENAME = 5
#: Operand order of ``&``/``|`` nodes (``commute_operands=True``), one coin per node and episode.
STREAM_COMMUTE = 6


def mix64(x: np.ndarray) -> np.ndarray:
    """SplitMix64 finaliser on a uint64 array (wrapping arithmetic)."""
    z = np.asarray(x, dtype=np.uint64) + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def draws(seeds: np.ndarray, counters: np.ndarray, stream: int, count: int) -> np.ndarray:
    """``count`` uint64 draws per row: shape ``(len(seeds), count)``."""
    with np.errstate(over="ignore"):
        s = mix64(np.asarray(seeds, dtype=np.uint64) ^ mix64(np.full(1, stream, dtype=np.uint64)))
        base = mix64(s + mix64(np.asarray(counters, dtype=np.uint64)))
        steps = np.arange(count, dtype=np.uint64) * _GOLDEN
        return mix64(base[:, None] + steps[None, :])


def to_unit(u: np.ndarray) -> np.ndarray:
    """Map uint64 draws to floats uniform in [0, 1)."""
    return (u >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


def below(u: np.ndarray, n: np.ndarray | int) -> np.ndarray:
    """Integers uniform in ``[0, n)`` from uint64 draws (float method: negligible bias)."""
    return np.minimum((to_unit(u) * n).astype(np.int64), np.asarray(n) - 1)


def fresh_seed() -> int:
    """A seed from OS entropy, for environments created with ``seed=None``."""
    return int(np.random.SeedSequence().entropy) & ((1 << 63) - 1)
