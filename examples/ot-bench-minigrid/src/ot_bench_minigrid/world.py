"""The MiniGrid world: DoorKey 8x8 and 16x16 with option templates, as ot-bench's public API builds a world.

This module is the ``ot_bench.worlds`` entry point of the package
(``minigrid = "ot_bench_minigrid.world:WORLD"`` in its ``pyproject.toml``): it
registers the Gymnasium ids of every task and subtask and holds the
:class:`ot_bench.World` that ot-bench registers on finding it.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym

from ot_bench import Protocol, World

from .env import SUBTASKS, task_name
from .expert import DoorKeyExpert
from .templates import DATA_FILE, SIZES, hierarchy, parse, template, timeout

NAMESPACE = "ot_bench_minigrid"
CONFIGS = Path(__file__).with_name("configs")


def env_id(task: str) -> str:
    """``"doorkey-16x16"`` -> ``"ot_bench_minigrid/DoorKey-16x16-v0"``; a subtask ``"doorkey-16x16-go-to-key"`` ->
    ``"ot_bench_minigrid/DoorKey-16x16-GoToKey-v0"``."""
    size, subtask = parse(task)
    part = "-" + "".join(word.capitalize() for word in subtask.split("-")) if subtask else ""
    return f"{NAMESPACE}/DoorKey-{size}x{size}{part}-v0"


def max_steps(task: str) -> int:
    size, subtask = parse(task)
    return 10 * size**2 if subtask is None else timeout(subtask, size)


for _size in SIZES:
    for _subtask in (None, *SUBTASKS):
        _task = task_name(_size, _subtask)
        if env_id(_task) not in gym.registry:
            gym.register(
                id=env_id(_task),
                entry_point="ot_bench_minigrid.env:DoorKeyTask",
                kwargs={"size": _size, "subtask": _subtask, "max_steps": max_steps(_task)},
            )

WORLD = World(
    name="minigrid",
    description="MiniGrid's DoorKey (Chevalier-Boisvert et al.): pick up the key, unlock the door, reach the goal",
    tasks=tuple(task_name(size) for size in SIZES),
    env_id=env_id,
    hierarchy=hierarchy,
    template=template,
    max_steps=max_steps,
    protocol=Protocol.from_file(DATA_FILE),
    expert=DoorKeyExpert,
    learner_configs={"hierarchical": CONFIGS / "hierarchical.toml", "flat": CONFIGS / "flat.toml"},
)
