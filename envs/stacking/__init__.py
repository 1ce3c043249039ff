"""The MuJoCo Fetch-and-Stack world: a gripper stacks 1 to 4 blocks, with controller option templates.

Folder map: ``world.toml`` (geometry, physics, controller settings),
``hyperparameters.toml`` (the paper's Table 8), ``engine.py`` (the MuJoCo
scene and its stepping), ``env.py`` (the goal-conditioned Gymnasium adapter),
``templates.py`` (the controllers as option templates, and the hierarchy),
``expert.py`` (the scripted composition).  Importing :mod:`ot_bench` registers
``ot_bench/Stack-{1,2,3,4}-v0`` and the placement envs ``ot_bench/Stack-N-PlaceI-v0``.
"""

import gymnasium as gym

from ot_bench.evaluation import Protocol
from ot_bench.registry import World, register_world

from .engine import MAX_BLOCKS, WORLD_FILE, Spec, StackingWorld
from .env import SPEC, StackEnv, task_name
from .expert import StackingExpert
from .templates import HYPERPARAMETERS, hierarchy, template

__all__ = ["HYPERPARAMETERS", "SPEC", "Spec", "StackEnv", "StackingExpert", "StackingWorld", "env_id"]

TASKS = tuple(task_name(n) for n in range(1, MAX_BLOCKS + 1))
_KWARGS = {task_name(n): {"n_blocks": n} for n in range(1, MAX_BLOCKS + 1)}
_KWARGS |= {task_name(n, i): {"n_blocks": n, "place": i} for n in range(1, MAX_BLOCKS + 1) for i in range(n)}


def env_id(task: str) -> str:
    """``"stack-3"`` -> ``"ot_bench/Stack-3-v0"``; ``"stack-3-place-1"`` -> ``"ot_bench/Stack-3-Place1-v0"``."""
    if task not in _KWARGS:
        raise ValueError(f"unknown stacking task {task!r}; valid tasks: {', '.join(_KWARGS)}")
    kwargs = _KWARGS[task]
    place = f"-Place{kwargs['place']}" if "place" in kwargs else ""
    return f"ot_bench/Stack-{kwargs['n_blocks']}{place}-v0"


WORLD = World(
    name="stacking",
    description="Fetch-and-Stack in MuJoCo: a gripper stacks 1 to 4 blocks into a tower (goal-conditioned)",
    tasks=TASKS,
    env_id=env_id,
    hierarchy=hierarchy,
    template=template,
    max_steps=lambda task: SPEC.max_steps(_KWARGS[task]["n_blocks"]),
    expert=StackingExpert,
    protocol=Protocol.from_file(WORLD_FILE),
)

for _task, _kwargs in _KWARGS.items():
    if env_id(_task) not in gym.registry:
        gym.register(id=env_id(_task), entry_point="ot_bench.envs.stacking.env:StackEnv", kwargs=_kwargs)
register_world(WORLD)
