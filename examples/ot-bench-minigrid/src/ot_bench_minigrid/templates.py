"""DoorKey's option templates, scripted skills on the true state, and its two-level hierarchy (as data).

=================  =====================================  ================================
template           precondition                           terminates when
=================  =====================================  ================================
go to the key      the key lies on the grid, not ahead    the key is right ahead
pick up the key    the key is right ahead, hands free     the agent carries the key
go to the door     the door is shut, not ahead            the door is right ahead
open the door      the door is ahead, shut; the agent     the door is open
                   carries the key
go to the goal     the door is open                       the agent stands on the goal
=================  =====================================  ================================

Each is a :class:`~ot_bench.ClosedLoopTemplate`: a controller that plans the
shortest path on the grid (breadth first) and turns, steps, picks up or toggles
along it, with the timeout of ``doorkey.toml``.  The hierarchy of ``doorkey-NxN``
is ``doorkey.toml``'s ``[hierarchy]`` tables: level 1 over the five templates,
level 2 each subtask ``doorkey-NxN-SUBTASK`` with the primitive actions.
"""

from __future__ import annotations

import re
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomllib

from ot_bench import ClosedLoopTemplate, Hierarchy

from .env import DIRECTIONS, FORWARD, LEFT, PICKUP, RIGHT, SUBTASKS, TOGGLE, DoorKeyTask, task_name

DATA_FILE = Path(__file__).with_name("doorkey.toml")
DATA: dict[str, Any] = tomllib.loads(DATA_FILE.read_text())
SIZES: tuple[int, ...] = tuple(DATA["world"]["sizes"])


def timeout(subtask: str, size: int) -> int:
    return int(DATA["templates"][subtask]["timeout"][str(size)])


# -- the controllers: (env) -> primitive action -----------------------------------------------------------------


def _path_step(env: DoorKeyTask, targets: set[tuple[int, int]]) -> int | None:
    """The action that takes the agent one step along a shortest path to any of ``targets``: None where it stands
    on one; a turn on the spot where none can be reached (the key may wall off a narrow room)."""
    world = env.minigrid
    start = tuple(world.agent_pos)
    if start in targets:
        return None
    previous: dict[tuple[int, int], tuple[int, int]] = {start: start}
    frontier = deque([start])
    while frontier:
        cell = frontier.popleft()
        if cell in targets:
            while previous[cell] != start:
                cell = previous[cell]
            return _turn_or_go(env, cell)
        for dx, dy in DIRECTIONS:
            nxt = (cell[0] + dx, cell[1] + dy)
            if nxt not in previous and env.passable(nxt):
                previous[nxt] = cell
                frontier.append(nxt)
    return LEFT


def _turn_or_go(env: DoorKeyTask, cell: tuple[int, int]) -> int:
    """Forward where the agent faces ``cell`` (a neighbour), else the turn towards it."""
    world = env.minigrid
    wanted = DIRECTIONS.index((cell[0] - world.agent_pos[0], cell[1] - world.agent_pos[1]))
    if wanted == world.agent_dir:
        return FORWARD
    return RIGHT if (wanted - world.agent_dir) % 4 == 1 else LEFT


def _next_to(env: DoorKeyTask, cell: tuple[int, int]) -> set[tuple[int, int]]:
    return {(cell[0] - dx, cell[1] - dy) for dx, dy in DIRECTIONS if env.passable((cell[0] - dx, cell[1] - dy))}


def _face(env: DoorKeyTask, cell: tuple[int, int]) -> int:
    """Step towards a cell next to ``cell``, then turn to face it."""
    step = _path_step(env, _next_to(env, cell))
    return step if step is not None else _turn_or_go(env, cell)


def go_to_key(env: DoorKeyTask) -> int:
    key = env.key_pos
    return LEFT if key is None else _face(env, key)


def pick_up_key(env: DoorKeyTask) -> int:
    return PICKUP if env.key_in_front() else go_to_key(env)


def go_to_door(env: DoorKeyTask) -> int:
    return _face(env, env.door_pos)


def open_door(env: DoorKeyTask) -> int:
    return TOGGLE if env.door_in_front() else go_to_door(env)


def go_to_goal(env: DoorKeyTask) -> int:
    step = _path_step(env, {env.goal_pos})
    return FORWARD if step is None else step


# -- the templates -------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Skill:
    """A subtask's scripted skill: its controller and precondition (its termination is the env's ``subtask_done``)."""

    controller: Callable[[DoorKeyTask], int]
    precondition: Callable[[DoorKeyTask], bool]


SKILLS = {
    "go-to-key": Skill(go_to_key, lambda env: env.key_pos is not None and not env.key_in_front()),
    "pick-up-key": Skill(pick_up_key, lambda env: env.key_in_front() and env.minigrid.carrying is None),
    "go-to-door": Skill(go_to_door, lambda env: not env.door_open() and not env.door_in_front()),
    "open-door": Skill(open_door, lambda env: env.door_in_front() and env.carrying_key() and not env.door_open()),
    "go-to-goal": Skill(go_to_goal, lambda env: env.door_open()),
}


@dataclass(frozen=True)
class Done:
    """Termination: ``subtask`` is done in the world (picklable, unlike a lambda)."""

    subtask: str

    def __call__(self, env: DoorKeyTask) -> bool:
        return env.subtask_done(self.subtask)


NODE = re.compile(r"doorkey-(\d+)x\1(?:-(" + "|".join(SUBTASKS) + "))?")


def parse(task: str) -> tuple[int, str | None]:
    """``"doorkey-16x16-go-to-key"`` -> ``(16, "go-to-key")``; ``"doorkey-8x8"`` -> ``(8, None)``."""
    match = NODE.fullmatch(task)
    if match is None or int(match[1]) not in SIZES:
        valid = ", ".join(task_name(size, sub) for size in SIZES for sub in (None, *SUBTASKS))
        raise ValueError(f"unknown DoorKey task {task!r}; valid: {valid}")
    return int(match[1]), match[2]


def template(task: str) -> ClosedLoopTemplate:
    """The template standing in for ``doorkey-NxN-SUBTASK`` (or, for ``doorkey-NxN``, the whole scripted task)."""
    size, subtask = parse(task)
    if subtask is None:
        return ClosedLoopTemplate(
            f"solve DoorKey {size}x{size}", Done("go-to-goal"), 10 * size**2, _scripted, can_start=lambda env: True
        )
    skill = SKILLS[subtask]
    name = DATA["templates"][subtask]["name"]
    return ClosedLoopTemplate(
        name, Done(subtask), timeout(subtask, size), skill.controller, can_start=skill.precondition
    )


def available(env: DoorKeyTask) -> str:
    """The subtask the state calls for: the goal once the door is open; with the key, the door (go to it, then
    open it); else the key (go to it, then pick it up)."""
    if env.door_open():
        return "go-to-goal"
    if env.carrying_key():
        return "open-door" if env.door_in_front() else "go-to-door"
    return "pick-up-key" if env.key_in_front() else "go-to-key"


def _scripted(env: DoorKeyTask) -> int:
    return SKILLS[available(env)].controller(env)


def hierarchy(task: str) -> Hierarchy:
    """``doorkey-NxN``: level 1 over the five templates, level 2 each subtask with primitives (``[hierarchy]``)."""
    size, subtask = parse(task)
    if subtask is not None:
        raise ValueError(f"{task!r} is a subtask, not a task of the world: its hierarchy is that of doorkey-NxN")
    nodes = {task: {**DATA["hierarchy"]["task"], "templates": []}}
    nodes[task]["templates"] = [task_name(size, sub) for sub in DATA["hierarchy"]["task"]["templates"]]
    nodes |= {name: dict(DATA["hierarchy"]["subtask"]) for name in nodes[task]["templates"]}
    return Hierarchy.from_data("minigrid", task, nodes)
