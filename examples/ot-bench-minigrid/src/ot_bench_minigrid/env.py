"""A thin adapter over MiniGrid's DoorKey: what ot-bench's option templates need of an env, MiniGrid unchanged.

:class:`DoorKeyTask` holds an unmodified ``minigrid.envs.DoorKeyEnv`` and adds:

* ``task_name``: ``doorkey-16x16`` for the whole task, ``doorkey-16x16-go-to-key``
  for one subtask (each subtask is a task of its own, learned at level 2);
* ``elapsed_steps``: MiniGrid's ``step_count``;
* ``instant_step(outcome)``: one step in which the world grants ``outcome`` through
  its own state setter (:meth:`grant`): ``None`` is a step of doing nothing
  (MiniGrid's unused ``done`` action), ``"at-key"`` puts the agent in front of the
  key, ``"key"`` puts the key in its hand, ``"at-door"`` puts the agent in front of
  the door, ``"open-door"`` unlocks and opens the door, ``"past-door"`` puts the agent
  on a random free cell of the goal's room (MiniGrid's ``place_agent``);
* ``snapshot()`` and ``reset(options={"state": snapshot})``: an episode that starts
  where another one was (ot-bench's ``call_starts``);
* ``info["is_success"]``: the task's success (the whole task: MiniGrid's, the
  agent on the goal; a subtask: :meth:`DoorKeyTask.subtask_done`, its template's
  termination).

The observation is MiniGrid's own: its egocentric 7x7 view, one-hot per cell
(object, colour, state) as MiniGrid's ``OneHotPartialObsWrapper`` encodes it, flattened
(980 values), then the agent's direction, one-hot (4): a ``uint8`` vector of 984
(:class:`FlatOneHotObservation` over ``OneHotPartialObsWrapper`` gives the same for any
MiniGrid env).  Actions are MiniGrid's seven.  The whole task keeps MiniGrid's
reward (``1 - 0.9 * steps / max_steps`` on reaching the goal) and step limit
(``10 * size ** 2``); a subtask's episode starts where its precondition holds (the
state setter: in front of the key; the key in hand; the key in hand before the door;
the door open, the agent in the goal's room), is rewarded 1 when it terminates and is
truncated at its template's timeout.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from minigrid.core.constants import COLOR_TO_IDX, OBJECT_TO_IDX, STATE_TO_IDX
from minigrid.core.grid import Grid
from minigrid.core.world_object import Door, Goal, Key, WorldObj
from minigrid.envs import DoorKeyEnv

ACTION_NAMES = ("left", "right", "forward", "pickup", "drop", "toggle", "done")
LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE, DONE = range(7)
SUBTASKS = ("go-to-key", "pick-up-key", "go-to-door", "open-door", "go-to-goal")
GRANTS = ("at-key", "key", "at-door", "open-door", "past-door")
# What a subtask's episode starts from: the grants that make its precondition hold (the key ahead; the key in hand,
# the agent where MiniGrid put it; the key in hand before the door; the door open, the agent past it).
SET_UP = {
    "go-to-key": (),
    "pick-up-key": ("at-key",),
    "go-to-door": ("key",),
    "open-door": ("key", "at-door"),
    "go-to-goal": ("key", "open-door", "past-door"),
}
# When a subtask is done (the method of DoorKeyTask that says so).
DONE_WHEN = {
    "go-to-key": "key_in_front",
    "pick-up-key": "carrying_key",
    "go-to-door": "door_in_front",
    "open-door": "door_open",
    "go-to-goal": "at_goal",
}
DIRECTIONS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # MiniGrid's agent_dir 0..3: right, down, left, up
_BITS = (len(OBJECT_TO_IDX), len(COLOR_TO_IDX), len(STATE_TO_IDX))


def task_name(size: int, subtask: str | None = None) -> str:
    """``(16, None)`` -> ``"doorkey-16x16"``; ``(16, "go-to-key")`` -> ``"doorkey-16x16-go-to-key"``."""
    return f"doorkey-{size}x{size}" + (f"-{subtask}" if subtask else "")


def one_hot(image: np.ndarray) -> np.ndarray:
    """MiniGrid's ``OneHotPartialObsWrapper`` encoding of an encoded view (``(w, h, 3)`` -> ``(w, h, 20)``)."""
    out = np.zeros((*image.shape[:2], sum(_BITS)), dtype=np.uint8)
    rows, cols = np.indices(image.shape[:2])
    out[rows, cols, image[..., 0]] = 1
    out[rows, cols, _BITS[0] + image[..., 1]] = 1
    out[rows, cols, _BITS[0] + _BITS[1] + image[..., 2]] = 1
    return out


def observe(observation: dict[str, Any]) -> np.ndarray:
    """MiniGrid's observation as the world's vector: the one-hot view, flattened, then the direction, one-hot."""
    return flat(one_hot(observation["image"]), observation["direction"])


def flat(view: np.ndarray, direction: int) -> np.ndarray:
    return np.concatenate([view.ravel(), np.eye(4, dtype=np.uint8)[direction]])


class FlatOneHotObservation(gym.ObservationWrapper):
    """Over MiniGrid's ``OneHotPartialObsWrapper``: its one-hot view flattened, then the direction, one-hot; the
    world's observation, for any MiniGrid env (what the bench gives stable-baselines3's learners)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = spaces.Box(0, 1, (int(np.prod(env.observation_space["image"].shape)) + 4,), np.uint8)

    def observation(self, observation: dict[str, Any]) -> np.ndarray:
        return flat(observation["image"], observation["direction"])


class DoorKeyTask(gym.Env):
    """MiniGrid's DoorKey of side ``size`` as an ot-bench world env: the whole task, or one ``subtask``.

    ``max_steps``: the episode's step limit (default: MiniGrid's ``10 * size ** 2``;
    the world registers each subtask's env with its template's timeout).
    """

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 10}
    action_names = ACTION_NAMES

    def __init__(
        self, size: int = 8, subtask: str | None = None, max_steps: int | None = None, render_mode: str | None = None
    ) -> None:
        if subtask is not None and subtask not in SUBTASKS:
            raise ValueError(f"unknown DoorKey subtask {subtask!r}; valid subtasks: {', '.join(SUBTASKS)}")
        modes = self.metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise ValueError(f"render_mode {render_mode!r} is not supported; use one of {modes}")
        self.minigrid = DoorKeyEnv(size=size, max_steps=max_steps, render_mode="rgb_array" if render_mode else None)
        self.size, self.subtask, self.render_mode = size, subtask, render_mode
        self.task_name = task_name(size, subtask)
        view = self.minigrid.agent_view_size
        self.observation_space = spaces.Box(0, 1, (view * view * sum(_BITS) + 4,), np.uint8)
        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        self.door_pos: tuple[int, int] = (0, 0)
        self.goal_pos: tuple[int, int] = (0, 0)
        self._key_pos: tuple[int, int] | None = None
        self._over = True

    # -- the Gymnasium API ------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        observation, _ = self.minigrid.reset(seed=seed)
        state = (options or {}).get("state")
        if state is not None:
            self._restore(state)
        self._find_objects()
        if state is None and self.subtask is not None:
            for outcome in SET_UP[self.subtask]:
                self.grant(outcome)
        if state is not None or self.subtask is not None:
            observation = self.minigrid.gen_obs()  # the state has changed since MiniGrid's reset observed it
        self.minigrid.step_count = 0
        self._over = False
        return observe(observation), {"is_success": False}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action < 7:
            legend = ", ".join(f"{i}={name}" for i, name in enumerate(ACTION_NAMES))
            raise ValueError(f"action {action!r} is outside the action space Discrete(7) ({legend})")
        action = int(action)
        if self._over:
            raise RuntimeError("the episode has ended: call reset() before step()")
        observation, reward, terminated, truncated, _ = self.minigrid.step(action)
        if self.subtask is None:
            success = bool(terminated)
        else:
            success = self.subtask_done(self.subtask)
            reward, terminated = float(success), bool(terminated or success)
        self._over = bool(terminated or truncated)
        return observe(observation), float(reward), bool(terminated), bool(truncated), {"is_success": success}

    def render(self) -> np.ndarray | str | None:
        if self.render_mode == "rgb_array":
            return self.minigrid.get_frame()
        if self.render_mode == "ansi":
            return self.minigrid.pprint_grid()
        return None

    # -- what option templates need -----------------------------------------------------------------------------

    @property
    def elapsed_steps(self) -> int:
        return int(self.minigrid.step_count)

    def instant_step(self, outcome: str | None) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One step in which the world grants ``outcome`` (``None``: a step of doing nothing)."""
        if self._over:
            raise RuntimeError("the episode has ended: call reset() before instant_step()")
        if outcome is not None:
            self.grant(outcome)
        return self.step(DONE)

    def idle_action(self) -> int:
        """A step of doing nothing on the raw env (MiniGrid's ``done`` does nothing in DoorKey)."""
        return DONE

    def grant(self, outcome: str) -> None:
        """The state setter: make ``outcome`` true at once (no step is spent)."""
        world = self.minigrid
        if outcome == "key":
            if self.key_pos is not None:
                world.grid.set(*self.key_pos, None)
            world.carrying = Key("yellow")
            world.carrying.cur_pos = np.array([-1, -1])
        elif outcome == "open-door":
            door = world.grid.get(*self.door_pos)
            door.is_locked, door.is_open = False, True
        elif outcome == "past-door":  # MiniGrid's own placement: a free cell right of the wall, facing a random way
            world.place_agent(top=(self.door_pos[0] + 1, 0), size=(self.size - self.door_pos[0] - 1, self.size))
        elif outcome == "at-door":
            world.agent_pos, world.agent_dir = (self.door_pos[0] - 1, self.door_pos[1]), 0
        elif outcome == "at-key":
            key = self.key_pos
            if key is None:
                raise ValueError("grant 'at-key': the key is not on the grid")
            free = [d for d, (dx, dy) in enumerate(DIRECTIONS) if self.passable((key[0] - dx, key[1] - dy), left=True)]
            if free:
                direction = free[int(self.np_random.integers(len(free)))]
                dx, dy = DIRECTIONS[direction]
                world.agent_pos, world.agent_dir = (key[0] - dx, key[1] - dy), direction
        else:
            raise ValueError(f"unknown outcome {outcome!r}; the world grants: None, {', '.join(GRANTS)}")

    def snapshot(self) -> dict[str, np.ndarray]:
        """The world's state now (grid, agent, what it carries), for ``reset(options={"state": ...})``."""
        world = self.minigrid
        carrying = [1, *world.carrying.encode()] if world.carrying is not None else [0, 0, 0, 0]
        return {
            "grid": world.grid.encode(),
            "agent": np.array([*world.agent_pos, world.agent_dir], dtype=np.int64),
            "carrying": np.array(carrying, dtype=np.int64),
        }

    # -- the true state, as templates read it -------------------------------------------------------------------

    @property
    def key_pos(self) -> tuple[int, int] | None:
        """Where the key lies, or None while the agent carries it."""
        grid = self.minigrid.grid
        if self._key_pos is not None and isinstance(grid.get(*self._key_pos), Key):
            return self._key_pos
        self._key_pos = next(
            ((i % grid.width, i // grid.width) for i, cell in enumerate(grid.grid) if isinstance(cell, Key)), None
        )
        return self._key_pos

    def key_in_front(self) -> bool:
        return isinstance(self.front, Key)

    def door_in_front(self) -> bool:
        return self.front is self.door

    def carrying_key(self) -> bool:
        return isinstance(self.minigrid.carrying, Key)

    def door_open(self) -> bool:
        return bool(self.door.is_open)

    def at_goal(self) -> bool:
        return tuple(self.minigrid.agent_pos) == self.goal_pos

    def subtask_done(self, subtask: str) -> bool:
        """Whether ``subtask`` is done: its template's termination, and its own env's success."""
        return bool(getattr(self, DONE_WHEN[subtask])())

    @property
    def door(self) -> Door:
        return self.minigrid.grid.get(*self.door_pos)

    @property
    def front(self) -> WorldObj | None:
        return self.minigrid.grid.get(*self.minigrid.front_pos)

    def passable(self, cell: tuple[int, int], left: bool = False) -> bool:
        """Whether the agent may stand on ``cell`` (``left``: and it lies left of the door's wall)."""
        x, y = cell
        if not (0 <= x < self.size and 0 <= y < self.size) or (left and x >= self.door_pos[0]):
            return False
        found = self.minigrid.grid.get(x, y)
        return found is None or found.can_overlap()

    # -- inside -------------------------------------------------------------------------------------------------

    def _find_objects(self) -> None:
        grid = self.minigrid.grid
        for index, cell in enumerate(grid.grid):
            if isinstance(cell, Door):
                self.door_pos = (index % grid.width, index // grid.width)
            elif isinstance(cell, Goal):
                self.goal_pos = (index % grid.width, index // grid.width)
        self._key_pos = None

    def _restore(self, state: dict[str, np.ndarray]) -> None:
        world = self.minigrid
        grid, _ = Grid.decode(np.asarray(state["grid"], dtype=np.uint8))
        if (grid.width, grid.height) != (world.width, world.height):
            raise ValueError(f"a snapshot of a {grid.width}x{grid.height} grid cannot start a {self.task_name} episode")
        world.grid = grid
        x, y, direction = (int(v) for v in state["agent"])
        world.agent_pos, world.agent_dir = (x, y), direction
        has, *carried = (int(v) for v in state["carrying"])
        world.carrying = WorldObj.decode(*carried) if has else None
        if world.carrying is not None:
            world.carrying.cur_pos = np.array([-1, -1])
