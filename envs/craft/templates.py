"""Craft's option templates and task hierarchies (the paper's Table 5), read off the policy sketches.

Every task has one instant template, "give <goal>", that puts exactly one
unit of the task's goal item in the inventory in one step (the world is
otherwise unchanged: no resource is taken from the map).  It may always
start, and as the stand-in for its task it terminates when the goal item
enters the inventory, with the task's ``max_steps`` as timeout (what a learned
policy in its place is held to).  A task's hierarchy node uses the templates
of the subtasks in its sketch, plus the primitive actions.
"""

from __future__ import annotations

from dataclasses import dataclass

from ot_bench.hierarchy import Hierarchy, Node
from ot_bench.options import InstantTemplate

from .env import RULES, CraftEnv


@dataclass(frozen=True)
class Gained:
    """Termination: ``item`` entered the inventory on the world's last step."""

    item: int

    def __call__(self, world: CraftEnv) -> bool:
        return self.item in world.last_gained


def template(task: str) -> InstantTemplate:
    """The instant template "give <goal>" that stands in for ``task``."""
    spec = RULES.task(task)
    return InstantTemplate(f"give {spec.goal}", Gained(RULES.item[spec.goal]), spec.max_steps, outcome=spec.goal)


def node(task: str) -> Node:
    spec = RULES.task(task)
    return Node(
        task=task,
        subtasks=spec.subtasks,
        primitives=RULES.primitives_with_templates or not spec.subtasks,
        horizon=spec.horizon if spec.subtasks else None,
        gamma=RULES.gamma,
    )


def hierarchy(task: str) -> Hierarchy:
    """The levels of ``task``: get-gold is {give bridge} / {give iron, give wood} / {get-iron, get-wood}."""
    RULES.task(task)  # an unknown task names the valid ones
    return Hierarchy.build("craft", task, node)
