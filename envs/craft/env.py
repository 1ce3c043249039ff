"""The Gymnasium adapter over the Craft engine."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ot_bench.validation import check_render_mode, discrete_action

from .engine import ACTION_NAMES, CraftWorld, Rules, generate
from .observation import Observer
from .render import ansi_frame, rgb_frame

RULES = Rules.load()


class CraftEnv(gym.Env):
    """The Craft gridworld of Andreas et al. (2017), one task per environment.

    ## Description

    A 10x10 grid whose outer ring is boundary.  The world holds 4 each of
    iron, grass and wood, three workshops (toolshed, workbench, factory) and,
    for the gold and gem tasks, a treasure on the top row walled in by water
    (gold) or stone (gem).  The agent collects resources and crafts items at
    workshops to obtain the task's goal item.  The recipes, the generation and
    the tasks are data (``rules.toml``): for example ``make-bridge`` needs wood
    and iron at the factory, and ``get-gold`` a bridge to cross the water.

    ## Action Space

    ``Discrete(5)``: 0 DOWN, 1 UP, 2 LEFT, 3 RIGHT, 4 USE.  A move turns the
    agent to face that way and moves it if the target cell is free.  USE acts
    on the faced cell: picks up a resource, crafts at a workshop every recipe
    of that workshop whose inputs are held (in ``rules.toml`` order), removes
    water with a bridge (the bridge is used up) or stone with an axe (kept).
    An action outside the space raises :class:`ot_bench.validation.InvalidActionError`.

    ## Observation Space

    ``Box(0, high, (293,), float32)`` by default: a one-hot 5x5 egocentric
    window (275), the inventory counts (14), the facing (4); with
    ``coarse=True`` also the original Craft's coarse view (275), with
    ``full_map=True`` the one-hot map and the agent's cell.  The layout is
    documented in :mod:`ot_bench.envs.craft.observation`.

    ## Rewards

    Sparse: 1 on the step the goal item enters the inventory, else 0.

    ## Starting State

    Every object on a uniformly random free cell, in the order treasure,
    resources, workshops, agent; a random facing; an empty inventory.  With
    ``options={"state": snapshot}`` the episode starts instead from a state
    :meth:`snapshot` took (of any Craft task's world): its grid, agent and
    inventory, with this task's step budget.

    ## Episode End

    Terminated when the goal item enters the inventory; truncated after the
    task's ``max_steps`` (100 per instruction of its flat policy sketch: get
    wood 100, make stick 200, make bridge 300, make axe and get gold 400, get
    gem 500, as in the paper's A.2.2).

    ## Arguments

    * ``task``: a task name from ``rules.toml`` (``"get-gold"``, ``"make-axe"``, ...).
    * ``render_mode``: ``"rgb_array"`` or ``"ansi"``.
    * ``window``: side of the egocentric window (odd, default 5).
    * ``coarse``: add the original Craft's coarse view (the 25x25 region around
      the agent max-pooled in 5x5 blocks) after the facing.
    * ``full_map``: append the whole map to the observation.
    """

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 8}
    action_names = ACTION_NAMES

    def __init__(
        self,
        task: str = "get-gold",
        render_mode: str | None = None,
        window: int = 5,
        full_map: bool = False,
        coarse: bool = False,
    ) -> None:
        check_render_mode(render_mode, self.metadata)
        self.rules = RULES
        self.task = RULES.task(task)
        self.render_mode = render_mode
        self.world = CraftWorld(RULES)
        self.observer = Observer(RULES, window, full_map, coarse, max_count=self.task.max_steps)
        self.observation_space = self.observer.space
        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        self.task_name = self.task.name
        self.last_gained: tuple[int, ...] = ()  # items that entered the inventory on the last step
        self._goal = RULES.item[self.task.goal]
        self._done = True

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        state = (options or {}).get("state")
        if state is None:
            grids, positions, facings = generate(RULES, self.task, self.np_random.random((1, RULES.draws_per_world)))
            self.world.reset(grids[0], positions[0], facings[0])
        else:
            self.world.restore(state)
        self.last_gained = ()
        self._done = False
        return self._observe(), {"is_success": False}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        if action.__class__ is not int or not 0 <= action < 5:
            action = discrete_action(action, self.action_space, ACTION_NAMES)
        if self._done:
            raise RuntimeError("the episode has ended: call reset() before step()")
        return self._result(self.world.step(action))

    def instant_step(self, outcome: str | None) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Spend one step granting ``outcome`` (an item name), or doing nothing when ``None``.

        This is how instant option templates ("give wood") act on the world.
        """
        if self._done:
            raise RuntimeError("the episode has ended: call reset() before instant_step()")
        return self._result(self.world.grant(None if outcome is None else RULES.item[outcome]))

    def snapshot(self) -> dict[str, np.ndarray]:
        """The world's state now (grid, agent, facing, inventory), for ``reset(options={"state": ...})``."""
        return self.world.snapshot()

    @property
    def elapsed_steps(self) -> int:
        return self.world.steps

    def _result(self, gained: tuple[int, ...]) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.last_gained = gained
        success = self._goal in gained
        truncated = not success and self.world.steps >= self.task.max_steps
        self._done = success or truncated
        return self._observe(), float(success), success, truncated, {"is_success": success}

    def _observe(self) -> np.ndarray:
        world = self.world
        return self.observer.encode_one(world.flat, world.position, world.facing, world.inventory, world.version)

    def render(self) -> np.ndarray | str | None:
        if self.render_mode == "rgb_array":
            return rgb_frame(self.world)
        if self.render_mode == "ansi":
            return ansi_frame(self.world, self.task.name, self.task.max_steps)
        return None
