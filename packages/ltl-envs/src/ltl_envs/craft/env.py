"""The Craft environments: :class:`CraftVectorEnv` (batched) and :class:`CraftEnv` (one).

World, actions and propositions: :mod:`ltl_envs.craft.world` (actions ``0`` up, ``1`` down,
``2`` left, ``3`` right, ``4`` use). Each corpus formula is rewritten by closer-until
(:mod:`ltl_envs.craft.closer`) and compiled with ltl-datagen (cached); the observation's tree is
the *transformed* formula, whose ``closer_<p>`` leaves have their own node kinds
(``node_vocabulary(CRAFT, extra=closer names)``).

Observation (besides the formula arrays of :mod:`ltl_envs.vector`):

* ``grid``: ``MultiBinary`` (11, 7, 7), int8 one-hot channels: 0 wall, 1 tree, 2 toolshed,
  3 workbench, 4 factory, 5 bin, 6 gold, 7 grass, 8 silver, 9 gem (resources only while lying on
  the grid), 10 robot. The whole 7x7 world, row 0 at the top.
* ``inventory``: float32 (8,): held gold, grass, silver, gem, then the same four "in the bin".
* ``direction``: float32 (4,) one-hot: up, down, left, right (the faced cell is what ``use`` hits).
* ``distances``: float32 (9,): Manhattan distance to each proposition's object, in
  ``CRAFT.propositions`` order, divided by 8 (the largest interior distance); 0 while held.
* ``lookahead`` (unless ``lookahead=False``): float32 (5, 18): row ``a`` holds the valuation bits
  (``ALPHABET`` order: the 9 propositions, then their ``closer_`` twins) that action ``a`` would
  give from the current state, the one-step look-ahead of :func:`~ltl_envs.craft.world.successors`.
  The authors' code gave its agent the same information (``closer_feature``, the distance change
  per action and object); without it an agent must infer from the grid which move makes
  ``closer_p`` true before it can learn any formula (README, "Craft results").
* ``valuation`` (unless ``valuation=False``): ``MultiBinary`` (18,) int8, the valuation bits
  (``ALPHABET`` order) that the step just taken gave, zeros at reset: what Symbol's ``valuation``
  shows, the letter the DFA last read. The grid shows where the robot is, not which letters its
  last move made true (``closer_p``, a ``use`` at an object), and the formula's progress turns on
  exactly those. With renaming, the renamed episode's bits (as the grid).
* ``revisits`` (only with ``revisits=True``): float32 (5,): for each action, how often the robot
  has already stood, this episode, in the world state that action leads to (cell, direction, the
  resources' status), capped at :data:`REVISIT_CAP` and divided by it. Why: a greedy recurrent
  agent that times out on a long errand mostly circles (``scripts/craft_loops.py``); this is its
  own episode's history, nothing the env knows beyond what it has shown, made per-action. A
  ``use`` that changes no world state (at a workshop) leads where the robot stands: at least 1.

``rename_propositions=True`` (a training augmentation, :mod:`ltl_envs.vector`) renames the four
workshops (``tree, toolshed, workbench, factory``) among themselves and the four resources among
themselves, the ``bin`` never (its ``use`` differs); a proposition's ``closer_`` twin goes with
it. The episode's map is renamed with the formula (the object named ``perm[j]`` stands where
object ``j`` stood), so the renamed formula on the renamed map is the original episode up to
names: the same moves solve it, ``shortest`` and :meth:`optimal_actions` hold unchanged. Maps
place every object uniformly, so a renamed map is as likely as any other. The world, the grid,
:meth:`current_map` and :meth:`scene` (renders) are the renamed episode's;
``info["valuation"]`` and :meth:`formula` the original formula's.

Maps come from a per-formula pool of solvable maps (:mod:`ltl_envs.craft.maps`); ``info`` adds
``shortest`` (int64, the optimal plan's first step of lasting acceptance on this episode's map, -1
if the formula is unsolvable there; mask ``_shortest`` = episode ended; also in reset's info).
:meth:`CraftVectorEnv.optimal_actions` gives the planner's action sequence of each current episode.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from ltl_datagen.automaton import DFA, compile_formula
from ltl_datagen.dfa_cache import compile_cached
from ltl_datagen.domains import CRAFT
from ltl_datagen.formula import Formula, node_vocabulary

from .. import actions as check_actions
from .. import checks, rng
from ..errors import LtlEnvsError
from ..single import FormulaEnv
from ..vector import FormulaVectorEnv
from . import world as W
from .closer import closer_name, closer_until
from .maps import MapBank
from .render import Scene, draw

N_CHANNELS = 11
#: ``revisits`` counts are capped here (then divided by it, so the feature lies in [0, 1]).
REVISIT_CAP = 3


def craft_propositions(transformed: Formula) -> tuple[str, ...]:
    """A closer-until formula's propositions in ``ALPHABET`` order: its DFA's valuation bits."""
    used = transformed.propositions()
    return tuple(p for p in W.ALPHABET if p in used)


def compile_craft(transformed: Formula, *, disk_cache: bool = False) -> DFA:
    """The DFA of a closer-until formula, over its propositions in ``ALPHABET`` order.

    ``disk_cache``: through :mod:`ltl_datagen.dfa_cache` (the environments do; corpus generation,
    which checks many formulas it then rejects, does not)."""
    props = craft_propositions(transformed)
    if disk_cache:
        return compile_cached(transformed, props)
    return compile_formula(transformed, props)


class CraftVectorEnv(FormulaVectorEnv):
    """``num_envs`` Craft environments stepped as arrays.

    Extra kwargs: ``map_pool`` (solvable maps kept per formula, 16), ``map_bank`` (candidate maps
    shared by all formulas, 256), ``map_tries`` (maps tried per formula before it is reported
    unsolvable, 64), ``map_seed`` (0, in ``[0, 2**64)``; the maps are a function of it, not of the
    episode seed), ``novel_maps`` (False; True draws the candidate maps from a stream disjoint
    from training's, so an evaluation with it never meets a map training used: ``ltl-agent eval``
    sets it, with ``map_seed`` = the evaluation seed), ``lookahead`` (True: the ``lookahead``
    observation; False leaves it out, the paper's observation), ``valuation`` (True: the
    ``valuation`` observation; False leaves it out, as Craft runs trained before it had one),
    ``revisits`` (False; True: the ``revisits`` observation), ``plan_bias`` (0: each episode
    draws its formula's pool maps uniformly; ``b > 0`` draws map ``k`` with probability
    proportional to ``shortest_k ** b``, the planner's shortest plan on it, so long errands are
    met more often: on the default corpus's training pools with ``map_bank=4096``, 7+ step
    plans are 20% of uniform draws, 28% with ``b = 1`` and 36% with ``b = 2``). The first three
    must be >= 1; pool and tries are capped at ``map_bank``.
    """

    domain = CRAFT
    env_name = "ltl_envs/Craft-v0"
    #: The workshops, and the resources, behave alike (the bin does not): renaming permutes each
    #: group within itself.
    rename_groups = (tuple(range(W.BIN)), tuple(range(W.FIXED, W.N_OBJECTS)))
    action_help = "one of 0 up, 1 down, 2 left, 3 right, 4 use"
    metadata: ClassVar[dict[str, Any]] = {
        **FormulaVectorEnv.metadata, "render_modes": ["rgb_array"], "render_fps": 4,
    }

    def __init__(
        self, corpus, split: str = "train", num_envs: int = 1, *, map_pool: int = 16,
        map_bank: int = 256, map_tries: int = 64, map_seed: int = 0, novel_maps: bool = False,
        lookahead: bool = True, valuation: bool = True, revisits: bool = False,
        plan_bias: float = 0.0, **kwargs: Any,
    ) -> None:
        # Checked before the corpus is loaded; a pool or a try budget of 0 would otherwise serve
        # every formula as unsolvable without a word.
        map_pool = checks.integer("map_pool", map_pool, lo=1)
        map_bank = checks.integer("map_bank", map_bank, lo=1)
        map_tries = checks.integer("map_tries", map_tries, lo=1)
        map_seed = checks.seed_value("map_seed", map_seed)
        self.lookahead = checks.flag("lookahead", lookahead)  # read by _domain_spaces
        self.valuation = checks.flag("valuation", valuation)
        self.revisits = checks.flag("revisits", revisits)
        self.plan_bias = checks.real("plan_bias", plan_bias, lo=0.0, hi=16.0)
        super().__init__(corpus, split, num_envs, **kwargs)
        self.maps = MapBank(self.horizon, bank_size=map_bank, pool_size=map_pool,
                            max_tries=map_tries, map_seed=map_seed,
                            novel=checks.flag("novel_maps", novel_maps))
        n = self.num_envs
        self.objects = np.zeros((n, W.N_OBJECTS), dtype=np.int64)
        self.pos = np.zeros(n, dtype=np.int64)
        self.dir = np.zeros(n, dtype=np.int64)
        self.status = np.zeros((n, W.N_RESOURCES), dtype=np.int64)
        self.shortest = np.full(n, -1, dtype=np.int64)
        self._start_pos = np.zeros(n, dtype=np.int64)
        self._start_dir = np.zeros(n, dtype=np.int64)
        self._plans = np.full((n, self.horizon), -1, dtype=np.int8)
        self._last_bits = np.zeros((n, len(W.ALPHABET)), dtype=np.int8)
        # world_id of the state before each step of the current episode (slot t: after t steps)
        self._visited = np.zeros((n, self.horizon + 1), dtype=np.int64)
        self._features = W.features(self._world())
        f = self.bank.n
        self._pool_start = np.full(f, -1, dtype=np.int64)
        self._pool_len = np.zeros(f, dtype=np.int64)
        self._pool_map = np.zeros(0, dtype=np.int64)
        self._pool_shortest = np.zeros(0, dtype=np.int64)
        self._pool_plans = np.zeros((0, self.horizon), dtype=np.int8)
        # with plan_bias: row p holds formula p's pool maps' cumulative shares of the pool's
        # weight (the last exactly 1; 2 past the pool's end), so a draw u in [0, 1) picks the
        # map whose number is the count of shares <= u, exactly, in one comparison per reset
        self._pool_share = np.zeros((f if self.plan_bias else 0, self.maps.pool_size))
        self._arange = np.arange(n)

    @property
    def unsolvable(self) -> dict[int, int]:
        """Formula ids (corpus row ids) no tried map solves -> maps tried. Never dropped: they are
        served on an unsolvable map and fail."""
        return self.maps.unsolvable

    # ------------------------------------------------------------------ hooks
    def _make_vocabulary(self) -> dict[str, int]:
        return node_vocabulary(CRAFT, extra=tuple(closer_name(p) for p in CRAFT.propositions))

    def _alphabet(self) -> tuple[str, ...]:
        return W.ALPHABET

    def _transform(self, formula: Formula) -> Formula:
        return closer_until(formula)

    def _compile(self, row: int, formula: Formula) -> DFA:
        return compile_craft(formula, disk_cache=True)

    def _domain_spaces(self) -> dict[str, gym.Space]:
        return {
            # MultiBinary, not a uint8 Box: the grid is one-hot, not an image. Libraries that
            # look for images (Stable-Baselines3: any 3-d Box) would warn that its bounds are not
            # [0, 255] and guess its channel axis; a 0/1 space is flattened like the others.
            "grid": gym.spaces.MultiBinary((N_CHANNELS, W.SIZE, W.SIZE)),
            "inventory": gym.spaces.Box(0.0, 1.0, (2 * W.N_RESOURCES,), np.float32),
            "direction": gym.spaces.Box(0.0, 1.0, (4,), np.float32),
            "distances": gym.spaces.Box(0.0, 1.0, (W.N_OBJECTS,), np.float32),
            **({"lookahead": gym.spaces.Box(0.0, 1.0, (len(W.ACTIONS), len(W.ALPHABET)),
                                            np.float32)} if self.lookahead else {}),
            **({"valuation": gym.spaces.MultiBinary(len(W.ALPHABET))} if self.valuation else {}),
            **({"revisits": gym.spaces.Box(0.0, 1.0, (len(W.ACTIONS),), np.float32)}
               if self.revisits else {}),
        }

    def _action_space(self) -> gym.Space:
        return gym.spaces.Discrete(len(W.ACTIONS))

    def _check_actions(self, actions: Any) -> np.ndarray:
        return check_actions.discrete(
            self.env_name, actions, (self.num_envs,), len(W.ACTIONS), self.action_help
        )

    def _world(self) -> W.WorldBatch:
        return W.WorldBatch(self.objects, self.pos, self.dir, self.status)

    def _prepare_worlds(self, positions: np.ndarray) -> None:
        self._ensure_pools(positions)

    def _ensure_pools(self, pos: np.ndarray) -> None:
        todo = np.unique(pos[self._pool_start[pos] < 0]).tolist()
        if not todo:
            return
        maps, shortest, plans = [self._pool_map], [self._pool_shortest], [self._pool_plans]
        start = self._pool_map.size
        for p in todo:
            pool = self.maps.pool(int(self.bank.ids[p]), self.bank.dfa(p))
            self._pool_start[p] = start
            self._pool_len[p] = pool.maps.size
            start += pool.maps.size
            maps.append(pool.maps)
            shortest.append(pool.shortest)
            plans.append(pool.plans)
            if self.plan_bias:
                # an unsolvable pool (shortest -1) weighs as plans of one step
                w = np.cumsum(np.maximum(pool.shortest, 1).astype(np.float64) ** self.plan_bias)
                self._pool_share[p] = 2.0
                self._pool_share[p, : w.size] = w / w[-1]
                self._pool_share[p, w.size - 1] = 1.0
        self._pool_map = np.concatenate(maps)
        self._pool_shortest = np.concatenate(shortest)
        self._pool_plans = np.concatenate(plans)

    def _reset_world(self, idx: np.ndarray) -> None:
        f = self.f[idx]
        self._ensure_pools(f)
        u = rng.draws(self._seeds[idx], self._episode[idx], rng.STREAM_MAP, 1)[:, 0]
        if self.plan_bias:
            below = self._pool_share[f] <= rng.to_unit(u)[:, None]
            k = self._pool_start[f] + below.sum(1)
        else:
            k = self._pool_start[f] + rng.below(u, self._pool_len[f])
        j = self._pool_map[k]
        if self.rename_propositions:
            # the object named perm[o] stands where object o stands on the drawn map
            renamed = np.empty((idx.size, W.N_OBJECTS), dtype=np.int64)
            np.put_along_axis(renamed, self.perm[idx], self.maps.objects[j], axis=1)
            self.objects[idx] = renamed
        else:
            self.objects[idx] = self.maps.objects[j]
        self.pos[idx] = self.maps.robot[j]
        self.dir[idx] = self.maps.direction[j]
        self.status[idx] = 0
        self._start_pos[idx] = self.pos[idx]
        self._start_dir[idx] = self.dir[idx]
        self.shortest[idx] = self._pool_shortest[k]
        self._plans[idx] = self._pool_plans[k]
        self._last_bits[idx] = 0
        self._features = W.features(self._world())

    def _step_world(self, actions: np.ndarray) -> np.ndarray:
        new = W.step(self._world(), actions)
        self.pos, self.dir, self.status = new.pos, new.dir, new.status
        after = W.features(new)
        bits = W.transition_bits(self._features, after)
        self._last_bits[...] = bits
        self._features = after
        return self._original_valuations(W.pack_bits(bits))

    def _domain_obs(self) -> dict[str, np.ndarray]:
        n = self.num_envs
        grid = np.zeros((n, N_CHANNELS, W.N_CELLS), dtype=np.int8)
        grid[:, 0, :] = W.WALL
        on_grid = np.ones((n, W.N_OBJECTS), dtype=bool)
        on_grid[:, W.FIXED:] = self.status == 0
        rows = np.repeat(self._arange, W.N_OBJECTS)
        chans = np.tile(np.arange(1, W.N_OBJECTS + 1), n)
        grid[rows, chans, self.objects.reshape(-1)] = on_grid.reshape(-1)
        grid[self._arange, N_CHANNELS - 1, self.pos] = 1
        inventory = np.concatenate([self.status == 1, self.status == 2], axis=1)
        direction = np.zeros((n, 4), dtype=np.float32)
        direction[self._arange, self.dir] = 1.0
        obs = {
            "grid": grid.reshape(n, N_CHANNELS, W.SIZE, W.SIZE),
            "inventory": inventory.astype(np.float32),
            "direction": direction,
            "distances": (self._features[1] / W.MAX_DISTANCE).astype(np.float32),
        }
        if self.lookahead or self.revisits:
            world = self._world()
            after, bits = W.successors(world, self._features)
            if self.lookahead:
                obs["lookahead"] = bits.astype(np.float32)
            if self.revisits:
                obs["revisits"] = self._revisits(world, after)
        if self.valuation:
            obs["valuation"] = self._last_bits.copy()
        return obs

    def _revisits(self, world: W.WorldBatch, after: W.WorldBatch) -> np.ndarray:
        """Record the current ``world`` at slot ``t`` of the episode's history (a second call
        at the same step rewrites the same value) and count, per action, the earlier visits of
        the state it leads to (``after``: :func:`~ltl_envs.craft.world.successors`' states)."""
        self._visited[self._arange, self.t] = world.world_id()
        nxt = after.world_id().reshape(self.num_envs, len(W.ACTIONS))
        seen = np.arange(self.horizon + 1)[None, :] <= self.t[:, None]
        count = ((self._visited[:, None, :] == nxt[:, :, None]) & seen[:, None, :]).sum(2)
        return (np.minimum(count, REVISIT_CAP) / REVISIT_CAP).astype(np.float32)

    def _episode_info(self, info: dict[str, Any], done: np.ndarray) -> None:
        info["shortest"] = self.shortest.copy()
        info["_shortest"] = done

    def _reset_info(self, info: dict[str, Any]) -> None:
        info["shortest"] = self.shortest.copy()

    # ------------------------------------------------------------------ extras
    def action_violations(self) -> np.ndarray:
        """(num_envs, 5) bool: whether each action, taken now, would end the episode in a
        violation (the DFA reads the valuation of the ``lookahead`` row of that action). For an
        auxiliary training loss (``ltl-agent``'s ``violation_aux``); not an observation."""
        if self._seeds is None:
            raise LtlEnvsError(f"{self.env_name}: call reset() before action_violations()")
        bits = W.successors(self._world(), self._features)[1]
        return self.would_violate(W.pack_bits(bits))

    def optimal_actions(self) -> np.ndarray:
        """(num_envs, horizon) int8: the planner's optimal plan for each current episode, from its
        first step (-1 rows where the formula is unsolvable on the episode's map)."""
        return self._plans.copy()

    def current_map(self, env_index: int = 0) -> W.CraftMap:
        """The map environment ``env_index`` started its episode on."""
        i = env_index
        return W.CraftMap(
            self.objects[i].copy(), int(self._start_pos[i]), int(self._start_dir[i])
        )

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        return tuple(self.render_env(i) for i in range(self.num_envs))

    def render_env(self, env_index: int) -> np.ndarray:
        """An RGB frame (H, W, 3) uint8 of environment ``env_index``: grid, robot, held items,
        the formula."""
        return draw(self.scene(env_index))

    def scene(self, env_index: int = 0) -> Scene:
        """A snapshot of environment ``env_index`` for drawing (:mod:`.render`)."""
        i = env_index
        return Scene(
            objects=self.objects[i].copy(), status=self.status[i].copy(), pos=int(self.pos[i]),
            dir=int(self.dir[i]), t=int(self.t[i]), horizon=self.horizon, q=int(self.q[i]),
            shortest=int(self.shortest[i]), formula=str(self.shown_formula(self.formula(i), i)),
            run_formula=str(self.shown_formula(self.run_formula(i), i)),
        )


class CraftEnv(FormulaEnv):
    """A single Craft environment: a :class:`CraftVectorEnv` of one (same kwargs)."""

    vector_class = CraftVectorEnv
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4}
