"""The Craft world (paper section IV-B, DESIGN.md section 5) as batched array operations.

Layout: a 7x7 grid whose outer ring is wall, so the robot moves in the 5x5 interior. A map places
one of each object on distinct interior cells, in :data:`OBJECTS` order (= ``CRAFT.propositions``):
the unmovable ``tree, toolshed, workbench, factory`` and the recycle ``bin``, and the resources
``gold, grass, silver, gem``; the robot starts on a free cell with a direction. Cells are numbered
``row * 7 + col``; row 0 is the top.

Actions (``Discrete(5)``): ``0`` up, ``1`` down, ``2`` left, ``3`` right, ``4`` use. A move turns
the robot to that direction and enters the cell if it is free (walls, unmovable objects and
resources lying on the grid block; moving into one just turns to face it). ``use`` acts on the
faced cell: a resource there is picked up (held); facing the bin, the robot drops every held item
into it, or, holding nothing, takes back everything the bin holds. Several items may be held.

A resource's status is 0 (on its cell), 1 (held) or 2 (in the bin). A world state is therefore
``(robot cell, direction, status of the 4 resources)`` on a fixed map.

Propositions (one valuation bit each, bits 0-8 in ``CRAFT.propositions`` order): ``tree`` ...
``bin`` hold when the robot is 4-adjacent to that object (Manhattan distance 1); ``gold`` ...
``gem`` hold while the resource is held. Bits 9-17 are the ``closer_<p>`` twins of closer-until
(see :mod:`ltl_envs.craft.closer`): ``closer_p`` holds when the step reduced the robot's Manhattan
distance to p, or left it equal and turned the robot to face p (facing is needed to pick a resource
up, and turning is progress towards it). The distance to a resource is to its cell, to the bin
while it is in the bin, and 0 while held.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ltl_datagen.domains import CRAFT

SIZE = 7
N_CELLS = SIZE * SIZE
OBJECTS: tuple[str, ...] = CRAFT.propositions
N_OBJECTS = len(OBJECTS)  # 9
FIXED = 5  # tree, toolshed, workbench, factory, bin
BIN = 4
N_RESOURCES = N_OBJECTS - FIXED  # gold, grass, silver, gem
ALPHABET: tuple[str, ...] = (*OBJECTS, *(f"closer_{p}" for p in OBJECTS))
ACTIONS: tuple[str, ...] = ("up", "down", "left", "right", "use")
USE = 4
#: Cell offset of each direction (up, down, left, right).
DELTA = np.array([-SIZE, SIZE, -1, 1], dtype=np.int64)
#: Largest Manhattan distance between interior cells; distances are divided by it in observations.
MAX_DISTANCE = 8

_rows, _cols = np.divmod(np.arange(N_CELLS), SIZE)
MANHATTAN = (np.abs(_rows[:, None] - _rows[None, :]) + np.abs(_cols[:, None] - _cols[None, :]))
WALL = (_rows == 0) | (_rows == SIZE - 1) | (_cols == 0) | (_cols == SIZE - 1)
INTERIOR = np.flatnonzero(~WALL)
#: Sentinel cell for "nowhere" (held items): never equal to a real cell.
NOWHERE = N_CELLS
N_STATUS = 3**N_RESOURCES
N_WORLD_IDS = N_CELLS * 4 * N_STATUS
_STATUS_POW = 3 ** np.arange(N_RESOURCES, dtype=np.int64)


@dataclass(frozen=True)
class CraftMap:
    """One map: the cell of each object (``OBJECTS`` order) and the robot's start."""

    objects: np.ndarray  # int64 (9,)
    robot: int
    direction: int

    def __post_init__(self) -> None:
        obj = np.asarray(self.objects, dtype=np.int64)
        object.__setattr__(self, "objects", obj)
        cells = [*obj.tolist(), self.robot]
        if obj.shape != (N_OBJECTS,) or len(set(cells)) != len(cells) or WALL[cells].any():
            raise ValueError(f"invalid Craft map: objects {obj.tolist()}, robot {self.robot}")


@dataclass
class WorldBatch:
    """World states of a batch: ``objects`` (B, 9) cells, ``pos`` (B,), ``dir`` (B,), ``status``
    (B, 4). Arrays are int64; the batch may mix maps (``objects`` differ per row)."""

    objects: np.ndarray
    pos: np.ndarray
    dir: np.ndarray
    status: np.ndarray

    def world_id(self) -> np.ndarray:
        """A dense id of (pos, dir, status), for deduplication in search."""
        return (self.pos * 4 + self.dir) * N_STATUS + self.status @ _STATUS_POW


def sample_maps(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random maps from uint64 draws ``u`` of shape (M, 26): objects (M, 9), robot (M,), dir (M,).

    The 9 objects and the robot take 10 distinct interior cells uniformly (a random permutation of
    the 25 interior cells, from the first 25 draws); the direction is uniform.
    """
    order = np.argsort(u[:, :25], axis=1, kind="stable")
    cells = INTERIOR[order[:, : N_OBJECTS + 1]]
    direction = (u[:, 25] >> np.uint64(33)).astype(np.int64) % 4
    return cells[:, :N_OBJECTS], cells[:, N_OBJECTS], direction


def target_cells(w: WorldBatch) -> np.ndarray:
    """Cell each proposition's distance is measured to: (B, 9); held resources -> NOWHERE."""
    cells = w.objects.copy()
    res = cells[:, FIXED:]
    res[:] = np.where(w.status == 2, w.objects[:, BIN : BIN + 1], res)
    res[:] = np.where(w.status == 1, NOWHERE, res)
    return cells


def features(w: WorldBatch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(props (B, 9) bool, distance (B, 9) int, facing (B, 9) bool)`` of world states."""
    cells = target_cells(w)
    held = cells == NOWHERE
    dist = MANHATTAN[w.pos[:, None], np.minimum(cells, N_CELLS - 1)]
    dist = np.where(held, 0, dist)
    facing = (cells == (w.pos + DELTA[w.dir])[:, None]) & ~held
    props = np.empty_like(held)
    props[:, :FIXED] = dist[:, :FIXED] == 1
    props[:, FIXED:] = w.status == 1
    return props, dist, facing


def step(w: WorldBatch, action: np.ndarray) -> WorldBatch:
    """The successor world states under ``action`` (B,) (new arrays; ``w`` is not modified)."""
    move = action < USE
    new_dir = np.where(move, np.minimum(action, 3), w.dir)
    target = w.pos + DELTA[new_dir]
    lying = np.where(w.status == 0, w.objects[:, FIXED:], -1)
    on_grid = np.concatenate([w.objects[:, :FIXED], lying], axis=1)
    blocked = WALL[target] | (on_grid == target[:, None]).any(axis=1)
    pos = np.where(move & ~blocked, target, w.pos)
    use = ~move
    facing = w.pos + DELTA[w.dir]
    status = w.status.copy()
    pick = use[:, None] & (w.objects[:, FIXED:] == facing[:, None]) & (w.status == 0)
    status[pick] = 1
    at_bin = use & (w.objects[:, BIN] == facing)
    holding = (w.status == 1).any(axis=1)
    drop = (at_bin & holding)[:, None] & (w.status == 1)
    take = (at_bin & ~holding)[:, None] & (w.status == 2)
    status[drop] = 2
    status[take] = 1
    return WorldBatch(w.objects, pos, new_dir, status)


def transition_bits(
    before: tuple[np.ndarray, np.ndarray, np.ndarray],
    after: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray:
    """The 18 valuation bits (B, 18) bool of each step (``ALPHABET`` order) from the features
    before and after it."""
    _, d0, f0 = before
    props, d1, f1 = after
    closer = (d1 < d0) | ((d1 == d0) & f1 & ~f0)
    return np.concatenate([props, closer], axis=1)


def pack_bits(bits: np.ndarray) -> np.ndarray:
    """18 valuation bits (..., 18) bool -> int64 valuations (...), bit ``i`` = ``ALPHABET[i]``."""
    packed = np.packbits(bits, axis=-1, bitorder="little").astype(np.int64)  # (..., 3)
    return (packed << np.array([0, 8, 16], dtype=np.int64)).sum(axis=-1)


def transition_valuations(
    before: tuple[np.ndarray, np.ndarray, np.ndarray],
    after: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray:
    """18-bit valuation (int64) of each step from the features before and after it."""
    return pack_bits(transition_bits(before, after))


def successors(
    w: WorldBatch, before: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
) -> tuple[WorldBatch, np.ndarray]:
    """Every action from every state of ``w``: the successor states (B * 5 rows, row
    ``5 * i + a`` = ``step`` of state ``i`` under action ``a``) and the valuation bits of those
    steps, (B, 5, 18) bool. ``before``: ``features(w)`` if already known.

    Row ``a`` of the bits is the environment's one-step look-ahead for action ``a`` (what the
    authors' code gave its agent as ``closer_feature``: the distance change per action and
    object), and the planner's expansion of a search frontier."""
    b, n = w.pos.shape[0], len(ACTIONS)
    if before is None:
        before = features(w)
    rep = np.repeat(np.arange(b), n)
    after = step(WorldBatch(w.objects[rep], w.pos[rep], w.dir[rep], w.status[rep]),
                 np.tile(np.arange(n, dtype=np.int64), b))
    bits = transition_bits(tuple(x[rep] for x in before), features(after))
    return after, bits.reshape(b, n, len(ALPHABET))
