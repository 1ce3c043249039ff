"""Task hierarchies: which options each level of a task learns with, and how it discounts them.

A hierarchy is a tree of tasks.  Each node learns its task with the option
templates of its subtasks (and, where allowed, the primitive actions);
level 1 is the root, level ``k + 1`` the subtasks of level ``k``.  Learning
top-down goes from level 1 down, each level with templates in place of the
levels below; bottom-up goes the other way.  Discounts follow the paper's
A.2.3: ``gamma`` per primitive step and ``gamma ** horizon`` per template,
``horizon`` being the expected horizon ``d`` of the node's task.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

# What a node's task pays where its option runs inside its parent's episodes (the composed agent's, where the
# node's own env is not there to pay it): "termination", 1 once its termination holds, as its env's sparse goal
# reward (Craft's and stacking's subtasks); "root", the root task's rewards over the option, where its env pays the
# game's own reward (football's attack: the goals scored).
NODE_REWARDS = ("termination", "root")


@dataclass(frozen=True)
class Node:
    """One task of a hierarchy and what it learns with."""

    task: str
    subtasks: tuple[str, ...]  # the tasks its option templates stand in for, in action order
    primitives: bool
    horizon: int | None  # expected horizon d of the node's task, where the world gives one
    gamma: float
    reward: str = "termination"  # what its task pays inside its parent's episodes (NODE_REWARDS)

    def __post_init__(self) -> None:
        if self.reward not in NODE_REWARDS:
            raise ValueError(f"hierarchy node {self.task!r}: unknown reward {self.reward!r}; valid: "
                             f"{', '.join(NODE_REWARDS)}")  # fmt: skip

    @property
    def template_gamma(self) -> float | None:
        """The discount of one template step: ``gamma ** horizon``, or ``gamma`` where no horizon is given.

        None where the node has no templates.  (Craft discounts by the expected
        horizon, the paper's A.2.3; stacking and football give a discount per level.)
        """
        if not self.subtasks:
            return None
        return self.gamma if self.horizon is None else self.gamma**self.horizon

    def to_dict(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "templates": list(self.subtasks),
            "primitives": self.primitives,
            "horizon": self.horizon,
            "gamma": self.gamma,
            "template_gamma": self.template_gamma,
            "reward": self.reward,
        }


@dataclass(frozen=True)
class Hierarchy:
    """The levels of a root task, each a tuple of nodes (level 1 holds the root alone)."""

    world: str
    root: str
    levels: tuple[tuple[Node, ...], ...]

    @classmethod
    def build(cls, world: str, root: str, node: Callable[[str], Node | None]) -> Hierarchy:
        """Read the levels off the tree under ``root``; ``node(task)`` describes one task.

        ``node`` gives None for a template that has no task of its own (a fixed
        controller, below which nothing is learned).  A subtask that recurs is
        learned once, at the deepest level it occurs.
        """
        depth: dict[str, int] = {}

        def visit(task: str, level: int) -> None:
            depth[task] = max(depth.get(task, 0), level)
            for subtask in node(task).subtasks:
                if node(subtask) is not None:
                    visit(subtask, level + 1)

        visit(root, 1)
        levels = tuple(
            tuple(node(task) for task, d in depth.items() if d == level) for level in range(1, max(depth.values()) + 1)
        )
        return cls(world, root, levels)

    @classmethod
    def from_data(cls, world: str, root: str, nodes: Mapping[str, Mapping[str, Any]]) -> Hierarchy:
        """The hierarchy of ``root`` from a table of nodes, as a world's data file holds them (TOML, JSON).

        ``nodes`` maps each task that is learned to what it learns with::

            {"doorkey-8x8": {"templates": ["go-to-key", "open-door"], "gamma": 0.99},
             "go-to-key": {"primitives": True, "gamma": 0.99}, ...}

        ``templates``: the subtasks whose option templates the node chooses among,
        in action order (default none); ``primitives``: whether it may also take the
        primitive actions (default: only where it has no templates); ``gamma``: its
        discount per primitive step (required); ``horizon``: the expected horizon ``d``
        of its task, a template step then discounted by ``gamma ** d`` (default: none,
        a template step discounted by ``gamma``); ``reward``: what the task pays where
        it runs inside its parent's episodes (default ``"termination"``, see
        :data:`NODE_REWARDS`).  A template whose subtask has no table of its own is a
        fixed controller: nothing below it is learned.  Unknown keys and a node that
        learns with nothing are errors naming the node.
        """
        allowed = {"templates", "primitives", "gamma", "horizon", "reward"}
        if root not in nodes:
            raise ValueError(f"{world}/{root}: the hierarchy's nodes have no table for the root task {root!r}")

        def node(task: str) -> Node | None:
            table = nodes.get(task)
            if table is None:
                return None
            unknown = sorted(set(table) - allowed)
            if unknown:
                raise ValueError(f"{world} hierarchy node {task!r}: unknown keys {unknown}; valid: {sorted(allowed)}")
            if "gamma" not in table:
                raise ValueError(f"{world} hierarchy node {task!r} has no gamma (its discount per primitive step)")
            templates = tuple(table.get("templates", ()))
            primitives = bool(table.get("primitives", not templates))
            if not templates and not primitives:
                raise ValueError(f"{world} hierarchy node {task!r} learns with nothing: give templates or primitives")
            reward = table.get("reward", "termination")
            return Node(task, templates, primitives, table.get("horizon"), float(table["gamma"]), reward)

        return cls.build(world, root, node)

    def level(self, number: int) -> tuple[Node, ...]:
        if not isinstance(number, int) or not 1 <= number <= len(self.levels):
            raise ValueError(f"{self.world}/{self.root} has no level {number!r}; valid levels: 1 to {len(self.levels)}")
        return self.levels[number - 1]

    def node(self, task: str) -> Node:
        for nodes in self.levels:
            for node in nodes:
                if node.task == task:
                    return node
        raise ValueError(
            f"{task!r} is not in the hierarchy of {self.world}/{self.root}; it holds {', '.join(self.tasks)}"
        )

    @property
    def tasks(self) -> tuple[str, ...]:
        return tuple(node.task for nodes in self.levels for node in nodes)

    def to_dict(self) -> dict[str, Any]:
        return {
            "world": self.world,
            "root": self.root,
            "levels": [[node.to_dict() for node in nodes] for nodes in self.levels],
        }
