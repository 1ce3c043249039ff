"""The Gymnasium adapter over the stacking engine: a goal-conditioned env."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from ot_bench.validation import check_render_mode

from .engine import MAX_BLOCKS, Spec, StackingWorld

SPEC = Spec.load()
GL_BACKENDS = ("egl", "osmesa", "glfw")
POSITION_LIMIT = 10.0  # bound of positions, openings and quaternions (m)
VELOCITY_LIMIT = 1000.0  # bound of velocities (m/s, rad/s); a knocked block spins at up to ~50 rad/s


def task_name(n_blocks: int, place: int | None = None) -> str:
    """``stack-3``, or ``stack-3-place-1`` for the placement of block 1 on a tower of blocks below it."""
    return f"stack-{n_blocks}" + ("" if place is None else f"-place-{place}")


class StackEnv(gym.Env):
    """Fetch-and-Stack: a gripper stacks N blocks into a tower at a random spot of a table (MuJoCo).

    ## Description

    A table, ``n_blocks`` 5 cm cubes and a two-finger gripper whose end
    effector follows a mocap body (Gymnasium-Robotics' Fetch convention), at
    25 Hz: 10 physics substeps of 4 ms per step.  The goal is a tower at a
    random table position: block ``i`` at height ``i`` (block 0 on the
    table).  With ``place=k`` the episode starts with blocks ``0..k-1`` already
    in the tower and the task is to place block ``k`` (the hierarchy's
    "one placement" level).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``: end-effector displacement in x, y, z
    (times 5 cm per step, kept inside the workspace) and the gripper command
    (-1 closed, +1 open).  Values outside [-1, 1] are clipped, as in
    Gymnasium-Robotics; an action of the wrong shape or with NaN or infinity
    raises a ``ValueError`` and never reaches the simulator.

    ## Observation Space

    ``Dict(observation, achieved_goal, desired_goal)``.  ``observation``
    (float64, ``8 + 16 N``): gripper position (3), the two fingers' openings
    (2), gripper velocity (3); then per block its position (3), position
    relative to the gripper (3), orientation quaternion (4, w first), linear
    velocity (3) and angular velocity (3).  Positions are bounded by 10 m and
    velocities by 1000 (m/s, rad/s): a sane simulation stays far inside.  ``achieved_goal``: the positions
    of all blocks (``3 N``); ``desired_goal``: their tower positions.

    ``subgoal_space`` (an attribute, not part of the observation): the box
    (``Box``, float32, ``3 + 3 N``) of the positions the gripper and the blocks
    can be brought to, where a hierarchical learner's subgoals lie (``hac``'s):
    the gripper's workspace, then per block the start area in x and y and in z
    from resting on the table to the top of an N-block tower.

    ## Rewards

    Sparse (default): 1 when every block is within 0.05 m of its goal, else
    0.  Dense: minus the mean distance of the blocks to their goals.  With
    ``place=k`` only blocks 0 to k count (the tower up to block k), and the
    sparse reward is 1 only once the gripper has let go (``is_success``);
    ``compute_reward``, which sees goals only, scores the positions.
    ``compute_reward(achieved_goal, desired_goal, info)`` is vectorized over
    leading batch axes (for hindsight relabelling).

    ## Starting State

    Blocks upright and still at uniformly random table positions at least
    8 cm apart and from the tower's spot (blocks below ``place`` already in the
    tower); the gripper open at its start position above the table centre.
    With ``options={"state": snapshot}`` the episode starts instead from a
    state :meth:`snapshot` took (of any task's world with as many blocks):
    the simulation, the goal and the gripper's command, with this task's step
    budget.

    ## Episode End

    Never terminated (a goal-conditioned task, as in Gymnasium-Robotics);
    truncated after 100 steps per block (``world.toml``).
    ``info["is_success"]`` says whether every block is in place; with
    ``place=k``, whether blocks 0 to k are and the gripper has let go (both
    fingers open), which is where the next placement can start.

    ## Arguments

    * ``n_blocks``: 1 to 4 (``ot_bench/Stack-1-v0`` is pick-and-place).
    * ``place``: start with the blocks below this one stacked and only place it.
    * ``reward_type``: ``"sparse"`` or ``"dense"``.
    * ``render_mode``: ``"rgb_array"`` (headless; set ``MUJOCO_GL`` to egl or osmesa).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        n_blocks: int = 3,
        place: int | None = None,
        reward_type: str = "sparse",
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
    ) -> None:
        if not isinstance(n_blocks, int) or not 1 <= n_blocks <= MAX_BLOCKS:
            raise ValueError(f"n_blocks must be an integer from 1 to {MAX_BLOCKS}, got {n_blocks!r}")
        if place is not None and not (isinstance(place, int) and 0 <= place < n_blocks):
            raise ValueError(f"place must be a block index from 0 to {n_blocks - 1} or None, got {place!r}")
        if reward_type not in ("sparse", "dense"):
            raise ValueError(f"reward_type must be 'sparse' or 'dense', got {reward_type!r}")
        check_render_mode(render_mode, self.metadata)
        self.n_blocks, self.place, self.reward_type = n_blocks, place, reward_type
        self.render_mode, self.width, self.height = render_mode, width, height
        self.task_name = task_name(n_blocks, place)
        self._scored = n_blocks if place is None else place + 1
        self.world = StackingWorld(SPEC, n_blocks)
        self.max_steps = SPEC.max_steps(n_blocks)
        self.success_distance = SPEC["episode"]["success_distance"]
        self.goal = np.zeros((n_blocks, 3))
        # Finite bounds, far beyond anything a sane simulation reaches: leaving them means it blew up.
        per_block = [POSITION_LIMIT] * 10 + [VELOCITY_LIMIT] * 6
        high = np.array([POSITION_LIMIT] * 5 + [VELOCITY_LIMIT] * 3 + per_block * n_blocks)
        goal_box = spaces.Box(-POSITION_LIMIT, POSITION_LIMIT, (3 * n_blocks,), dtype=np.float64)
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-high, high, dtype=np.float64),
                "achieved_goal": goal_box,
                "desired_goal": goal_box,
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        workspace, blocks, table = SPEC["workspace"], SPEC["blocks"], SPEC["table"]["height"]
        block_low = [*blocks["start_low"], table + blocks["half_size"]]
        block_high = [*blocks["start_high"], table + blocks["half_size"] * (2 * n_blocks + 1)]  # the tower's top
        self.subgoal_space = spaces.Box(
            np.array(workspace["low"] + block_low * n_blocks, dtype=np.float32),
            np.array(workspace["high"] + block_high * n_blocks, dtype=np.float32),
            dtype=np.float32,
        )
        self._renderer = None

    @property
    def elapsed_steps(self) -> int:
        return self.world.steps

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        if (state := (options or {}).get("state")) is not None:
            self.world.restore(state)
            self.goal = np.array(state["goal"], dtype=np.float64).reshape(self.n_blocks, 3)
            self.world.model.site_pos[:] = self.goal  # the tower's markers
            return self._observe(), {"is_success": self._success()}
        blocks = SPEC["blocks"]
        low, high = np.array(blocks["start_low"]), np.array(blocks["start_high"])
        spots = self._spread(self.n_blocks + 1, low, high, blocks["min_separation"])
        tower, starts = spots[0], spots[1:]
        self.goal = np.array([[*tower, SPEC.block_height(i)] for i in range(self.n_blocks)])
        positions = np.array([[*start, SPEC.block_height(0)] for start in starts])
        below = 0 if self.place is None else self.place
        positions[:below] = self.goal[:below]
        self.world.reset(positions, self.goal)
        return self._observe(), {"is_success": self._success()}

    def snapshot(self) -> dict[str, np.ndarray]:
        """The world's state now (simulation, goal, gripper command), for ``reset(options={"state": ...})``."""
        return {**self.world.snapshot(), "goal": self.goal.ravel().copy()}

    def _spread(self, count: int, low: np.ndarray, high: np.ndarray, separation: float) -> np.ndarray:
        """``count`` uniform points of the box at least ``separation`` apart (rejection sampling)."""
        points: list[np.ndarray] = []
        while len(points) < count:
            point = self.np_random.uniform(low, high)
            if all(np.linalg.norm(point - p) >= separation for p in points):
                points.append(point)
        return np.array(points)

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        try:
            values = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            values = np.full(1, np.nan)  # not numbers: refused below
        if values.shape != (4,) or not np.isfinite(values).all():
            raise ValueError(f"action must be 4 finite numbers (Box(-1, 1, (4,)): dx, dy, dz, gripper), got {action!r}")
        self.world.step(np.clip(values, -1.0, 1.0))
        return self._result()

    def idle_action(self) -> np.ndarray:
        """The action of doing nothing: the gripper holds still, its command unchanged."""
        return np.array([0.0, 0.0, 0.0, self.world.gripper_command], dtype=np.float32)

    def instant_step(self, outcome: None) -> tuple[dict, float, bool, bool, dict]:
        """One step of doing nothing (:meth:`idle_action`).

        The world grants nothing at once: its option templates are controllers.
        """
        if outcome is not None:
            raise ValueError(f"the stacking world cannot grant {outcome!r}: its templates are closed-loop controllers")
        return self.step(self.idle_action())

    def _result(self) -> tuple[dict, float, bool, bool, dict]:
        observation = self._observe()
        info = {"is_success": self._success()}
        if self.place is not None and self.reward_type == "sparse":  # a placement pays once the gripper lets go
            reward = float(info["is_success"])
        else:
            reward = float(self.compute_reward(observation["achieved_goal"], observation["desired_goal"], info))
        return observation, reward, False, self.world.steps >= self.max_steps, info

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        distances = self._distances(achieved_goal, desired_goal)
        if self.reward_type == "sparse":
            return np.all(distances < self.success_distance, axis=-1).astype(np.float32)
        return -distances.mean(axis=-1)

    def _distances(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """Distances of the scored blocks to their goals: all, or with ``place=k`` blocks 0 to k."""
        shape = (*np.shape(achieved_goal)[:-1], self.n_blocks, 3)
        distances = np.linalg.norm(np.reshape(achieved_goal, shape) - np.reshape(desired_goal, shape), axis=-1)
        return distances[..., : self._scored]

    def _success(self) -> bool:
        distances = self._distances(self.world.block_positions.ravel(), self.goal.ravel())
        in_place = bool(np.all(distances < self.success_distance))
        # A placement (place=k) is done once the gripper has let go: the next placement starts from there.
        return in_place and (self.place is None or self.released)

    @property
    def released(self) -> bool:
        """Both fingers open (within 5 mm): the gripper holds nothing."""
        return bool(self.world.fingers.min() > self.world.finger_open - 0.005)

    def _observe(self) -> dict:
        world = self.world
        gripper = world.gripper_position
        blocks = world.block_positions
        per_block = np.concatenate(
            [blocks, blocks - gripper, world.block_quaternions, world.block_velocities()], axis=1
        )
        observation = np.concatenate([gripper, world.fingers, world.gripper_velocity, per_block.ravel()])
        return {"observation": observation, "achieved_goal": blocks.ravel(), "desired_goal": self.goal.ravel().copy()}

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.world.model, self.height, self.width)
            except Exception as error:  # no GL context: say what to try
                raise RuntimeError(
                    f"MuJoCo could not create an OpenGL context for rendering ({error}); "
                    f"set MUJOCO_GL to one of {', '.join(GL_BACKENDS)} (egl or osmesa for headless machines)"
                ) from error
        camera = mujoco.MjvCamera()
        camera.lookat[:] = (*SPEC["table"]["centre"], SPEC["table"]["height"])
        camera.distance, camera.azimuth, camera.elevation = 1.4, 150.0, -30.0
        self._renderer.update_scene(self.world.data, camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
