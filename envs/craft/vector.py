"""Many Craft worlds stepped together in numpy arrays."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ot_bench.validation import InvalidActionError

from .engine import ACTION_NAMES, EMPTY, USE, craft, generate
from .env import RULES
from .observation import Observer


class CraftVectorEnv(VectorEnv):
    """``num_envs`` Craft worlds of one task as one ``gymnasium.vector.VectorEnv``.

    World ``i`` follows exactly the transitions of ``CraftEnv(task)`` reset
    with the same seed and given the same actions: ``reset(seed=s)`` seeds
    world ``i`` with ``s + i`` (a list seeds each world), and each world draws
    its later layouts from its own generator, as a single env does.

    Autoreset is gymnasium's default, next-step: the step after a world's
    episode ends resets that world (its action is ignored, its reward is 0)
    and returns the new episode's first observation.  ``info["is_success"]``
    (with the ``"_is_success"`` mask) flags the steps that reached the goal.
    Arguments are those of :class:`~ot_bench.envs.craft.CraftEnv` (no rendering).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self, num_envs: int, task: str = "get-gold", window: int = 5, full_map: bool = False, coarse: bool = False
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs!r}")
        self.num_envs = num_envs
        self.task = RULES.task(task)
        self.observer = Observer(RULES, window, full_map, coarse, max_count=self.task.max_steps)
        self.single_observation_space = self.observer.space
        self.single_action_space = spaces.Discrete(len(ACTION_NAMES))
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

        cells = RULES.size * RULES.size
        self.grids = np.zeros((num_envs, cells), dtype=np.uint8)
        self.positions = np.zeros(num_envs, dtype=np.intp)
        self.facings = np.zeros(num_envs, dtype=np.intp)
        self.inventories = np.zeros((num_envs, len(RULES.item_names)), dtype=np.int64)
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self._ended = np.zeros(num_envs, dtype=bool)
        self._rngs: list[np.random.Generator] = []
        self._rows = np.arange(num_envs)
        self._world_start = self._rows * cells
        self._cells = self.grids.reshape(-1)  # a view: flat cells of every world
        self._delta = np.array([RULES.size, -RULES.size, -1, 1], dtype=np.intp)
        self._pickup = np.array(RULES.pickup_item, dtype=np.intp)
        self._clear_tool = np.array(RULES.clear_tool, dtype=np.intp)
        self._consumed = np.array(RULES.tool_consumed, dtype=bool)
        self._workshop = np.array([bool(recipes) for recipes in RULES.recipes_at], dtype=bool)
        self._goal = RULES.item[self.task.goal]

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        elif len(seed) == self.num_envs:
            seeds = list(seed)
        else:
            raise ValueError(f"seed must be an int, None or a list of {self.num_envs} seeds, got {len(seed)} seeds")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        self._reset_worlds(self._rows)
        return self._observe(), self._info(np.zeros(self.num_envs, dtype=bool))

    def _reset_worlds(self, worlds: np.ndarray) -> None:
        uniforms = np.stack([self._rngs[i].random(RULES.draws_per_world) for i in worlds])
        self.grids[worlds], self.positions[worlds], self.facings[worlds] = generate(RULES, self.task, uniforms)
        self.inventories[worlds] = 0
        self.steps[worlds] = 0
        self._ended[worlds] = False

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        actions = self._check(actions)
        if not self._rngs:
            raise RuntimeError("call reset() before step()")
        restarting = self._ended
        acting = ~restarting
        if restarting.any():
            self._reset_worlds(np.flatnonzero(restarting))

        moving = acting & (actions != USE)
        np.copyto(self.facings, actions, where=moving)
        target = self.positions + self._delta.take(self.facings)
        cell = self._world_start + target  # flat index into self._cells
        kind = self._cells.take(cell)
        np.copyto(self.positions, target, where=moving & (kind == EMPTY))

        # USE acts on the faced cell; only the worlds that use are looked at further.
        success = np.zeros(self.num_envs, dtype=bool)
        using = np.flatnonzero(acting & (actions == USE))
        kind, cell = kind[using], cell[using]
        inventories = self.inventories

        item = self._pickup.take(kind)
        picking = item >= 0
        worlds = using[picking]
        inventories[worlds, item[picking]] += 1
        self._cells[cell[picking]] = EMPTY
        success[worlds] = item[picking] == self._goal

        tool = self._clear_tool.take(kind)
        clearing = np.flatnonzero(tool >= 0)
        clearing = clearing[inventories[using[clearing], tool[clearing]] > 0]
        self._cells[cell[clearing]] = EMPTY
        spending = clearing[self._consumed.take(kind[clearing])]
        inventories[using[spending], tool[spending]] -= 1

        # Crafting is sequential per world (a recipe may use what the one before made),
        # and few worlds face a workshop in any step: the engine's own rule runs per world.
        at_workshop = self._workshop.take(kind)
        for world, workshop in zip(using[at_workshop].tolist(), kind[at_workshop].tolist(), strict=True):
            success[world] = self._goal in craft(RULES.recipes_at[workshop], inventories[world])

        self.steps += acting
        truncated = acting & ~success & (self.steps >= self.task.max_steps)
        self._ended = success | truncated
        return self._observe(), success.astype(np.float32), success, truncated, self._info(success)

    def _check(self, actions: object) -> np.ndarray:
        array = np.asarray(actions)
        if (
            array.shape != (self.num_envs,)
            or array.dtype.kind not in "iu"
            or (array.size and (array.min() < 0 or array.max() >= len(ACTION_NAMES)))
        ):
            raise InvalidActionError(
                f"actions {actions!r} are outside the action space {self.action_space}: "
                f"{self.num_envs} integers in [0, {len(ACTION_NAMES)})"
            )
        return array.astype(np.intp, copy=False)

    def _observe(self) -> np.ndarray:
        return self.observer.encode(self.grids, self.positions, self.facings, self.inventories)

    @staticmethod
    def _info(success: np.ndarray) -> dict:
        return {"is_success": success, "_is_success": np.ones_like(success)}
