"""Stacking's option templates: state-feedback controllers on the true state (the paper's A.3), and the hierarchy.

Level 2 ("learn one placement") offers five motions per block ``i``, each
timing out after 30 steps:

========================  ==============================  =====================================
template                  precondition                    terminates when
========================  ==============================  =====================================
move above block i        always                          the gripper hovers above block i
descend and grasp i       gripper above block i, free     block i is held
lift block i              block i is held                 block i is at carrying height
move block i above goal   block i is held, lifted         block i is above its goal
lower and release i       block i held above its goal,    block i rests at its goal, released
                          or at it and not yet let go
========================  ==============================  =====================================

Level 1 ("learn the order of the tower") offers "place block i", one per
block, timing out after 80 steps: the five motions composed by a state
machine (which motion the state calls for), ending when block ``i`` rests at
its goal and the gripper is open.  Carrying height clears the full tower,
so every motion is safe for any order.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ot_bench.data import load_toml
from ot_bench.hierarchy import Hierarchy, Node
from ot_bench.options import ClosedLoopTemplate

from .env import SPEC, StackEnv, task_name

HYPERPARAMETERS = load_toml(Path(__file__).with_name("hyperparameters.toml"))

_C, _HALF = SPEC["controllers"], SPEC["blocks"]["half_size"]


def _toward(env: StackEnv, target: np.ndarray, grip: float) -> np.ndarray:
    step = _C["gain"] * (target - env.world.gripper_position) / env.world.max_move
    return np.concatenate([np.clip(step, -1.0, 1.0), [grip]]).astype(np.float32)


def _carry_z(env: StackEnv) -> float:
    """Gripper height at which a held block clears a full tower."""
    top = SPEC["table"]["height"] + 2 * _HALF * env.n_blocks
    return top + _C["clearance"] + _HALF + _C["grasp_offset"]


def _block(env: StackEnv, i: int) -> np.ndarray:
    return env.world.block_position(i)


def _near(a: np.ndarray, b: np.ndarray, distance: float) -> bool:
    return bool(np.linalg.norm(a - b) < distance)


def _grasp_point(env: StackEnv, i: int) -> np.ndarray:
    """Where the gripper centre sits when it holds block ``i``."""
    return _block(env, i) + np.array([0.0, 0.0, _C["grasp_offset"]])


def _goal_xy_error(env: StackEnv, i: int) -> float:
    return float(np.linalg.norm(_block(env, i)[:2] - env.goal[i][:2]))


def holding(env: StackEnv, i: int) -> bool:
    """Fingers closed on block ``i``, which sits between them."""
    opening = env.world.fingers.mean()
    offset = env.world.gripper_position - _grasp_point(env, i)
    return _HALF - 0.008 <= opening <= _HALF + 0.004 and np.abs(offset).max() < 0.02


def in_place(env: StackEnv, i: int) -> bool:
    """Block ``i`` is at its goal, not held."""
    return _near(_block(env, i), env.goal[i], _C["place_tolerance"]) and not holding(env, i)


def placed(env: StackEnv, i: int) -> bool:
    """Block ``i`` rests at its goal and the gripper has opened (the end of "place block i")."""
    return in_place(env, i) and env.world.fingers.min() > env.world.finger_open - 0.005


def _hover_point(env: StackEnv, i: int) -> np.ndarray:
    return _block(env, i) + np.array([0.0, 0.0, _C["hover"]])


def _above(env: StackEnv, i: int) -> bool:
    """The gripper in the column above block ``i``, no higher than its hover point."""
    gripper, block = env.world.gripper_position, _block(env, i)
    return bool(np.linalg.norm(gripper[:2] - block[:2]) < 0.015 and gripper[2] < block[2] + _C["hover"] + 0.015)


def _free(env: StackEnv, i: int) -> bool:
    return not any(holding(env, j) for j in range(env.n_blocks))


def _lifted(env: StackEnv, i: int) -> bool:
    return holding(env, i) and _block(env, i)[2] > _carry_z(env) - _C["grasp_offset"] - 0.02


def _over_goal(env: StackEnv, i: int) -> bool:
    return holding(env, i) and _goal_xy_error(env, i) < _C["reach"]


def _releasable(env: StackEnv, i: int) -> bool:
    """Block ``i`` held above its goal (or lowered onto it, a little off), or at its goal and not yet let go."""
    if holding(env, i):
        return _over_goal(env, i) or (_goal_xy_error(env, i) < _C["place_tolerance"] and not _lifted(env, i))
    return in_place(env, i) and not placed(env, i)


def _hovering(env: StackEnv, i: int) -> bool:
    return _near(env.world.gripper_position, _hover_point(env, i), _C["reach"])


# The five motions' controllers: (env, block) -> action.


def _move_above(env: StackEnv, i: int) -> np.ndarray:
    gripper, target = env.world.gripper_position, _hover_point(env, i)
    if np.linalg.norm(gripper[:2] - target[:2]) > 0.02:  # rise first, then travel at carrying height
        high = _carry_z(env)
        target = np.array([gripper[0], gripper[1], high]) if gripper[2] < high - 0.02 else np.array([*target[:2], high])
    return _toward(env, target, 1.0)


def _grasp(env: StackEnv, i: int) -> np.ndarray:
    target = _grasp_point(env, i)
    if env.world.fingers.mean() > _HALF + 0.006 and not _near(env.world.gripper_position, target, 0.006):
        return _toward(env, target, 1.0)
    return _toward(env, target, -1.0)


def _lift(env: StackEnv, i: int) -> np.ndarray:
    gripper = env.world.gripper_position
    return _toward(env, np.array([gripper[0], gripper[1], _carry_z(env)]), -1.0)


def _carry(env: StackEnv, i: int) -> np.ndarray:
    offset = env.world.gripper_position - _block(env, i)  # keep the block where it sits in the hand
    return _toward(env, np.array([*(env.goal[i][:2] + offset[:2]), _carry_z(env)]), -1.0)


def _release(env: StackEnv, i: int) -> np.ndarray:
    block, goal, gripper = _block(env, i), env.goal[i], env.world.gripper_position
    can_descend = gripper[2] > env.world.low[2] + 0.002  # at the workspace floor: let go from where it is
    if block[2] > goal[2] + 0.004 and holding(env, i) and can_descend:
        offset = env.world.gripper_position - block
        return _toward(env, goal + offset, -1.0)
    return _toward(env, env.world.gripper_position, 1.0)


@dataclass(frozen=True)
class Motion:
    key: str
    name: str  # with {i} for the block
    controller: Callable[[StackEnv, int], np.ndarray]
    precondition: Callable[[StackEnv, int], bool]
    termination: Callable[[StackEnv, int], bool]


MOTIONS = (
    Motion("move-above", "move above block {i}", _move_above, lambda env, i: True, _hovering),
    Motion("grasp", "descend and grasp block {i}", _grasp, lambda env, i: _above(env, i) and _free(env, i), holding),
    Motion("lift", "lift block {i}", _lift, holding, _lifted),
    Motion("carry", "move block {i} above its goal", _carry, _lifted, _over_goal),
    Motion("release", "lower and release block {i}", _release, _releasable, placed),
)
_MOTION = {m.key: m for m in MOTIONS}


def phase(env: StackEnv, i: int) -> str:
    """The motion that placing block ``i`` calls for in this state: the first whose precondition holds, from the end."""
    if _releasable(env, i):
        return "release"
    if holding(env, i):
        return "carry" if _lifted(env, i) else "lift"
    return "grasp" if _above(env, i) else "move-above"


def first_unplaced(env: StackEnv) -> int | None:
    return next((i for i in range(env.n_blocks) if not in_place(env, i)), None)


def _place(env: StackEnv, i: int) -> np.ndarray:
    return _MOTION[phase(env, i)].controller(env, i)


def _stack(env: StackEnv, n: int) -> np.ndarray:
    i = first_unplaced(env)
    return _toward(env, env.world.gripper_position, 1.0) if i is None else _place(env, i)


def _success(env: StackEnv, n: int) -> bool:
    return first_unplaced(env) is None


@dataclass(frozen=True)
class _Bound:
    """A function of (env, index) with the index fixed: the form templates take."""

    function: Callable[[StackEnv, int], Any]
    index: int

    def __call__(self, env: StackEnv) -> Any:
        return self.function(env, self.index)


def template(name: str) -> ClosedLoopTemplate:
    """The template standing for ``name``: ``stack-3``, ``stack-3-place-1`` or a motion such as ``grasp-1``."""
    if match := re.fullmatch(r"stack-(\d+)", name):
        n = int(match[1])
        return ClosedLoopTemplate(f"stack {n} blocks", _Bound(_success, n), SPEC.max_steps(n), _Bound(_stack, n))
    if match := re.fullmatch(r"stack-\d+-place-(\d+)", name):
        i = int(match[1])
        return ClosedLoopTemplate(f"place block {i}", _Bound(placed, i), _C["level1_timeout"], _Bound(_place, i))
    key, _, index = name.rpartition("-")
    if key in _MOTION and index.isdigit():
        motion, i = _MOTION[key], int(index)
        return ClosedLoopTemplate(
            motion.name.format(i=i),
            _Bound(motion.termination, i),
            _C["level2_timeout"],
            _Bound(motion.controller, i),
            can_start=_Bound(motion.precondition, i),
        )
    raise ValueError(
        f"unknown stacking template {name!r}; valid: stack-N, stack-N-place-I, or one of "
        f"{', '.join(m.key for m in MOTIONS)} followed by -I"
    )


def node(task: str) -> Node | None:
    """Level 1 ``stack-N`` over "place block i"; level 2 ``stack-N-place-i`` over the five motions.

    The motions themselves are fixed controllers here (no task of their own): ``None``.
    """
    discount = HYPERPARAMETERS["discount"]
    if match := re.fullmatch(r"stack-(\d+)", task):
        n = int(match[1])
        subtasks = tuple(task_name(n, i) for i in range(n))
        return Node(task, subtasks, primitives=False, horizon=None, gamma=discount["level1"])
    if match := re.fullmatch(r"stack-\d+-place-(\d+)", task):
        i = int(match[1])
        motions = tuple(f"{m.key}-{i}" for m in MOTIONS)
        return Node(task, motions, primitives=False, horizon=None, gamma=discount["level2"])
    return None


def hierarchy(task: str) -> Hierarchy:
    return Hierarchy.build("stacking", task, node)
