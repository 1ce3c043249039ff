"""The Craft gridworld (Andreas et al. 2017) with option templates.

Folder map: ``rules.toml`` (the rules as data), ``engine.py`` (the pure game
engine), ``env.py`` (the Gymnasium adapter), ``observation.py`` (the
observation layout), ``render.py``, ``templates.py`` (option templates and
hierarchies), ``expert.py`` (the scripted expert), ``vector.py`` (many worlds
in numpy).  Importing :mod:`ot_bench` registers ``ot_bench/Craft-<Task>-v0``
for every task (``gymnasium.make_vec`` gives :class:`CraftVectorEnv`).
"""

import gymnasium as gym

from ot_bench.evaluation import Protocol
from ot_bench.registry import World, register_world

from .engine import ACTION_NAMES, RULES_FILE, CraftWorld, Rules
from .env import RULES, CraftEnv
from .expert import CraftExpert
from .templates import hierarchy, template
from .vector import CraftVectorEnv

__all__ = ["ACTION_NAMES", "RULES", "CraftEnv", "CraftExpert", "CraftVectorEnv", "CraftWorld", "Rules", "env_id"]


def env_id(task: str) -> str:
    """``"get-gold"`` -> ``"ot_bench/Craft-GetGold-v0"``."""
    return "ot_bench/Craft-" + "".join(part.capitalize() for part in RULES.task(task).name.split("-")) + "-v0"


WORLD = World(
    name="craft",
    description="Craft gridworld (Andreas et al. 2017): collect resources, craft tools, reach gold and gems",
    tasks=tuple(RULES.tasks),
    env_id=env_id,
    hierarchy=hierarchy,
    template=template,
    max_steps=lambda task: RULES.task(task).max_steps,
    expert=CraftExpert,
    protocol=Protocol.from_file(RULES_FILE),
)

for _task in RULES.tasks:
    if env_id(_task) not in gym.registry:
        gym.register(
            id=env_id(_task),
            entry_point="ot_bench.envs.craft.env:CraftEnv",
            vector_entry_point="ot_bench.envs.craft.vector:CraftVectorEnv",
            kwargs={"task": _task},
        )
register_world(WORLD)
