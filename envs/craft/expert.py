"""A scripted expert for every Craft task: it plans over the true state, one action per call.

It follows the task's policy sketch against the current inventory: the first
subtask whose goal item is not held is worked on (through its template, where
the env offers one, else by its own sketch); once every subtask's item is held,
the sketch's last instruction ("collect X" or "use W") is carried out.
Reaching a cell is a shortest-path search that may pass through a resource
(picked up on the way, at a detour cost, since a stray item can be crafted
away at a workshop), through water while a bridge is held (one crossing per
bridge) and through stone with an axe.  It replans at every step, so it needs
no memory and recovers when a stray item was crafted away.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from typing import Any

import gymnasium as gym

from ot_bench.wrappers import OptionTemplateWrapper

from .engine import EMPTY, USE
from .env import RULES, CraftEnv

DETOUR = 8  # extra cost of passing through a resource, water or stone


class CraftExpert:
    """The expert for ``task`` (default: the env's), using ``templates`` (tasks whose templates lead the action list).

    On an :class:`OptionTemplateWrapper` the templates default to the ones it
    offers, so the actions index its action space; on a raw env, to none.
    """

    def __init__(self, env: gym.Env, task: str | None = None, templates: Sequence[str] | None = None) -> None:
        self.env: CraftEnv = env.unwrapped
        if templates is None:
            templates = env.node.subtasks if isinstance(env, OptionTemplateWrapper) else ()
        self.task = RULES.task(task or self.env.task_name).name
        self.templates, self.offset = tuple(templates), len(templates)
        size = RULES.size
        self._delta = (size, -size, -1, 1)

    def act(self, observation: Any = None) -> int:
        return self._next(self.task)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        return self.act(observation), None

    def _next(self, task: str) -> int:
        """The next action for ``task``: a template index, or ``offset`` + a primitive action."""
        spec, inventory = RULES.tasks[task], self.env.world.inventory
        verb, target = spec.instruction
        if verb == "collect":  # reachable already (say, the water bridged): no need for the subtasks' tools
            action = self._approach(RULES.kind[target])
            if action is not None:
                return self.offset + action
        for subtask in spec.subtasks:
            if inventory[RULES.item[RULES.tasks[subtask].goal]] > 0:
                continue
            if subtask in self.templates:
                return self.templates.index(subtask)
            return self._next(subtask)
        action = self._approach(RULES.kind[target])
        return self.offset + (USE if action is None else action)  # unreachable: wait (the episode will fail)

    def _approach(self, target: int) -> int | None:
        """The primitive action that brings the agent closer to USE on a ``target`` cell; None if out of reach."""
        world = self.env.world
        cells, position, inventory = world.cells, world.position, world.inventory
        for direction, delta in enumerate(self._delta):
            if cells[position + delta] == target:
                return USE if world.facing == direction else direction

        # Dijkstra over (cell, consumable tools spent); the first move of a cheapest path is taken.
        start = (position, 0)
        best = {start: 0}
        first: dict[tuple[int, int], int] = {start: -1}
        frontier = [(0, position, 0)]
        while frontier:
            cost, cell, spent = heapq.heappop(frontier)
            if cost > best[(cell, spent)]:
                continue
            if cell != position and any(cells[cell + d] == target for d in self._delta):
                return self._move(first[(cell, spent)])
            for direction, delta in enumerate(self._delta):
                neighbour = cell + delta
                step = self._step_cost(cells[neighbour], inventory, spent)
                if step is None:
                    continue
                state = (neighbour, spent + (step[1]))
                if cost + step[0] < best.get(state, 1 << 30):
                    best[state] = cost + step[0]
                    first[state] = direction if cell == position else first[(cell, spent)]
                    heapq.heappush(frontier, (cost + step[0], neighbour, state[1]))
        return None

    @staticmethod
    def _step_cost(kind: int, inventory: Any, spent: int) -> tuple[int, int] | None:
        """(cost, consumable tools used) of entering a ``kind`` cell, or None where it cannot be entered."""
        if kind == EMPTY:
            return 1, 0
        if RULES.pickup_item[kind] >= 0:
            return 2 + DETOUR, 0
        tool = RULES.clear_tool[kind]
        if tool >= 0:
            consumed = RULES.tool_consumed[kind]
            if inventory[tool] > (spent if consumed else 0):
                return 2 + DETOUR, int(consumed)
        return None

    def _move(self, direction: int) -> int:
        """Towards ``direction``: move if the cell is free, else face it, then USE to clear it."""
        world = self.env.world
        if world.cells[world.position + self._delta[direction]] == EMPTY or world.facing != direction:
            return direction
        return USE
