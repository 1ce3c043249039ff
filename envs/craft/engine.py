"""The Craft world as a pure game engine: rules, world generation and state transitions.

Nothing here knows about Gymnasium or learning.  The rules (cells, items,
recipes, generation and tasks) are read from ``rules.toml`` beside this file;
:class:`CraftWorld` steps one world with plain Python for low latency, and
:func:`generate` lays out any number of worlds at once with numpy (the single
env and the vector env share it, so the same draws give the same world).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from ot_bench.data import load_toml

RULES_FILE = Path(__file__).with_name("rules.toml")

DOWN, UP, LEFT, RIGHT, USE = range(5)
ACTION_NAMES = ("DOWN", "UP", "LEFT", "RIGHT", "USE")
EMPTY = 0  # cell kind 0 is a free cell; kinds 1.. are the rules' cells in order


@dataclass(frozen=True)
class Recipe:
    output: int  # item id
    workshop: int  # cell kind
    inputs: tuple[int, ...]  # item ids, one unit each


@dataclass(frozen=True)
class Task:
    """One Craft task: collect or craft ``goal`` within ``max_steps``."""

    name: str
    goal: str
    sketch: tuple[str, ...]
    instructions: tuple[str, ...]  # the sketch with every subtask expanded
    max_steps: int
    horizon: int | None
    treasure: str | None  # "gold" or "gem" when the world holds an enclosed treasure

    @property
    def subtasks(self) -> tuple[str, ...]:
        """The tasks this task's sketch calls: the ones an option template may stand in for."""
        return self.sketch[:-1]

    @property
    def instruction(self) -> tuple[str, str]:
        """The last step of the sketch, which yields the goal: ("collect", cell) or ("use", workshop)."""
        verb, _, target = self.sketch[-1].partition(" ")
        return verb, target


@dataclass(frozen=True)
class Rules:
    """Everything ``rules.toml`` says, resolved to integer ids."""

    size: int
    gamma: float
    primitives_with_templates: bool
    cell_names: tuple[str, ...]  # index = cell kind; 0 is "empty"
    symbols: tuple[str, ...]
    colours: np.ndarray  # (kinds, 3) uint8
    item_names: tuple[str, ...]
    item_colours: np.ndarray  # (items, 3) uint8
    pickup_item: tuple[int, ...]  # per kind: item gained by USE, or -1
    clear_tool: tuple[int, ...]  # per kind: item that removes the cell, or -1
    tool_consumed: tuple[bool, ...]  # per kind: whether clearing uses the tool up
    recipes: tuple[Recipe, ...]
    recipes_at: tuple[tuple[Recipe, ...], ...]  # per kind: its recipes in order
    resources: tuple[int, ...]  # cell kinds placed by generation, in order
    per_resource: int
    workshops: tuple[int, ...]
    treasure_walls: dict[str, int]  # treasure name -> wall kind
    tasks: dict[str, Task] = field(repr=False)

    @classmethod
    def load(cls, path: Path = RULES_FILE) -> Rules:
        data = load_toml(path)
        cells = data["cells"]
        cell_names = ("empty", *(c["name"] for c in cells))
        kind = {name: i for i, name in enumerate(cell_names)}
        item_names = tuple(data["items"]["names"])
        item = {name: i for i, name in enumerate(item_names)}

        cell_colour = {c["name"]: c["colour"] for c in cells}
        item_colours = np.array(
            [data["items"]["colours"].get(name) or cell_colour[name] for name in item_names], dtype=np.uint8
        )
        recipes = tuple(
            Recipe(item[r["output"]], kind[r["workshop"]], tuple(item[i] for i in r["inputs"])) for r in data["recipes"]
        )
        world = data["world"]
        generation = data["generation"]
        treasure_walls = {name: kind[t["wall"]] for name, t in data["treasures"].items()}
        tasks = _resolve_tasks(data["tasks"], world["steps_per_instruction"], treasure_walls, kind)
        return cls(
            size=world["size"],
            gamma=world["gamma"],
            primitives_with_templates=world["primitives_with_templates"],
            cell_names=cell_names,
            symbols=(".", *(c["symbol"] for c in cells)),
            colours=np.array([[0, 0, 0], *(c["colour"] for c in cells)], dtype=np.uint8),
            item_names=item_names,
            item_colours=item_colours,
            pickup_item=(-1, *(item[c["name"]] if c.get("pickup") else -1 for c in cells)),
            clear_tool=(-1, *(item[c["clear_with"]] if "clear_with" in c else -1 for c in cells)),
            tool_consumed=(False, *(bool(c.get("consume", False)) for c in cells)),
            recipes=recipes,
            recipes_at=tuple(tuple(r for r in recipes if r.workshop == k) for k in range(len(cell_names))),
            resources=tuple(kind[name] for name in generation["resources"]),
            per_resource=generation["per_resource"],
            workshops=tuple(kind[name] for name in generation["workshops"]),
            treasure_walls=treasure_walls,
            tasks=tasks,
        )

    @cached_property
    def kind(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.cell_names)}

    @cached_property
    def item(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.item_names)}

    @property
    def n_kinds(self) -> int:
        return len(self.cell_names)

    @property
    def draws_per_world(self) -> int:
        """Uniform draws that :func:`generate` consumes per world."""
        return self.size * self.size + 2

    def task(self, name: str) -> Task:
        try:
            return self.tasks[name]
        except KeyError:
            raise ValueError(f"unknown Craft task {name!r}; valid tasks: {', '.join(self.tasks)}") from None


def _resolve_tasks(
    raw: dict, steps_per_instruction: int, treasures: dict[str, int], cells: dict[str, int]
) -> dict[str, Task]:
    def expand(name: str, seen: tuple[str, ...]) -> tuple[str, ...]:
        if name in seen:
            raise ValueError(f"rules.toml: task {name!r} calls itself through {' -> '.join(seen)}")
        if name not in raw:
            raise ValueError(f"rules.toml: sketch of {seen[-1]!r} names unknown task {name!r}")
        steps: list[str] = []
        for step in raw[name]["sketch"]:
            steps.extend((step,) if " " in step else expand(step, (*seen, name)))
        return tuple(steps)

    tasks = {}
    for name, spec in raw.items():
        *subtasks, instruction = spec["sketch"]
        verb, _, target = instruction.partition(" ")
        if verb not in ("collect", "use") or target not in cells or any(" " in step for step in subtasks):
            raise ValueError(
                f"rules.toml: the sketch of {name!r} must be subtasks then one 'collect <cell>' or "
                f"'use <workshop>' instruction, got {spec['sketch']}"
            )
        instructions = expand(name, ())
        tasks[name] = Task(
            name=name,
            goal=spec["goal"],
            sketch=tuple(spec["sketch"]),
            instructions=instructions,
            max_steps=spec.get("max_steps", steps_per_instruction * len(instructions)),
            horizon=spec.get("horizon"),
            treasure=spec["goal"] if spec["goal"] in treasures else None,
        )
    return tasks


def craft(recipes: tuple[Recipe, ...], inventory: np.ndarray) -> tuple[int, ...]:
    """Craft, in order, every recipe of ``recipes`` whose inputs ``inventory`` holds; return the outputs."""
    crafted: tuple[int, ...] = ()
    for recipe in recipes:
        if all(inventory[i] > 0 for i in recipe.inputs):
            for i in recipe.inputs:
                inventory[i] -= 1
            inventory[recipe.output] += 1
            crafted += (recipe.output,)
    return crafted


def generate(rules: Rules, task: Task, uniforms: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lay out ``len(uniforms)`` worlds for ``task``.

    ``uniforms`` is ``(n, rules.draws_per_world)`` in [0, 1): one per cell to
    order the free cells (a uniform random permutation, so every object lands
    on a uniformly random free cell, as in the original sequential placement),
    one for the treasure's column and one for the facing.  Returns flat grids
    ``(n, size*size)`` uint8, agent cells ``(n,)`` and facings ``(n,)``.
    """
    n, size = len(uniforms), rules.size
    grid = np.zeros((n, size, size), dtype=np.uint8)
    boundary = rules.kind["boundary"]
    grid[:, 0, :] = grid[:, -1, :] = grid[:, :, 0] = grid[:, :, -1] = boundary

    if task.treasure is not None:
        column = 1 + (uniforms[:, size * size] * (size - 2)).astype(np.intp)
        rows = np.arange(n)
        wall = rules.treasure_walls[task.treasure]
        for dy in (0, 1, 2):
            for dx in (-1, 0, 1):
                cell = grid[rows, dy, column + dx]
                grid[rows, dy, column + dx] = np.where(cell == EMPTY, wall, cell)
        grid[rows, 1, column] = rules.kind[task.treasure]

    grid = grid.reshape(n, size * size)
    placed = np.repeat(np.array(rules.resources, dtype=np.uint8), rules.per_resource)
    placed = np.concatenate([placed, np.array(rules.workshops, dtype=np.uint8)])
    priority = np.where(grid == EMPTY, uniforms[:, : size * size], 2.0)
    cells = np.argsort(priority, axis=1, kind="stable")[:, : len(placed) + 1]
    np.put_along_axis(grid, cells[:, : len(placed)], placed[None, :], axis=1)
    agent = cells[:, len(placed)]
    facing = (uniforms[:, size * size + 1] * 4).astype(np.intp)
    return grid, agent, facing


class CraftWorld:
    """One Craft world: the grid, the agent and its inventory, stepped one action at a time.

    ``cells`` is a flat ``bytearray`` of cell kinds (row-major, ``size*size``);
    ``grid`` (square) and ``flat`` are numpy views of the same memory, so the
    hot path indexes Python objects while observers read numpy arrays without
    a copy.  Change cells through the engine: ``version`` counts the changes.
    """

    def __init__(self, rules: Rules) -> None:
        self.rules = rules
        size = rules.size
        self.cells = bytearray(size * size)
        self._view_cells()
        self.inventory = np.zeros(len(rules.item_names), dtype=np.int64)
        self.position = 0  # flat cell index of the agent
        self.facing = DOWN
        self.steps = 0
        self.version = 0  # counts grid changes, so that observers can cache what they derive from the grid
        self._delta = (size, -size, -1, 1)  # DOWN, UP, LEFT, RIGHT on the flat grid

    def _view_cells(self) -> None:
        self.grid = np.frombuffer(self.cells, dtype=np.uint8).reshape(self.rules.size, self.rules.size)
        self.flat = self.grid.reshape(-1)

    def __getstate__(self) -> dict:
        # The numpy views would be copied as separate arrays: rebuild them on the copy's own cells.
        return {k: v for k, v in self.__dict__.items() if k not in ("grid", "flat")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._view_cells()

    def reset(self, grid: np.ndarray, position: int, facing: int) -> None:
        self.cells[:] = grid.tobytes()
        self.version += 1
        self.inventory[:] = 0
        self.position = int(position)
        self.facing = int(facing)
        self.steps = 0

    def snapshot(self) -> dict[str, np.ndarray]:
        """The state an episode can restart from: the grid, the agent's cell and facing, the inventory."""
        return {
            "cells": np.frombuffer(bytes(self.cells), dtype=np.uint8).copy(),
            "agent": np.array([self.position, self.facing], dtype=np.int64),
            "inventory": self.inventory.copy(),
        }

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Start from ``state`` (a :meth:`snapshot`), its step count at 0."""
        cells, agent, inventory = state["cells"], state["agent"], state["inventory"]
        if cells.shape != (len(self.cells),) or inventory.shape != self.inventory.shape or agent.shape != (2,):
            raise ValueError(
                f"not a snapshot of a {self.rules.size}x{self.rules.size} Craft world: cells {cells.shape}, "
                f"agent {agent.shape}, inventory {inventory.shape} (expected {(len(self.cells),)}, (2,), "
                f"{self.inventory.shape})"
            )
        self.reset(np.asarray(cells, dtype=np.uint8), int(agent[0]), int(agent[1]))
        self.inventory[:] = inventory

    def step(self, action: int) -> tuple[int, ...]:
        """Apply one primitive action; return the items that entered the inventory."""
        self.steps += 1
        if action != USE:
            self.facing = action
            target = self.position + self._delta[action]
            if self.cells[target] == EMPTY:
                self.position = target
            return ()
        return self._use(self.position + self._delta[self.facing])

    def _use(self, target: int) -> tuple[int, ...]:
        rules, kind, inventory = self.rules, self.cells[target], self.inventory
        gained = rules.pickup_item[kind]
        if gained >= 0:
            inventory[gained] += 1
            self.cells[target] = EMPTY
            self.version += 1
            return (gained,)
        crafted = craft(rules.recipes_at[kind], inventory)
        if not crafted:
            tool = rules.clear_tool[kind]
            if tool >= 0 and inventory[tool] > 0:
                self.cells[target] = EMPTY
                self.version += 1
                if rules.tool_consumed[kind]:
                    inventory[tool] -= 1
        return crafted

    def grant(self, item: int | None) -> tuple[int, ...]:
        """Spend one step putting ``item`` in the inventory (``None``: spend it doing nothing)."""
        self.steps += 1
        if item is None:
            return ()
        self.inventory[item] += 1
        return (item,)

    @property
    def row_col(self) -> tuple[int, int]:
        return divmod(self.position, self.rules.size)

    def faced_cell(self) -> int:
        return self.position + self._delta[self.facing]
