"""ot-bench-minigrid: MiniGrid's DoorKey as an ot-bench world, with option templates and a two-level hierarchy.

Installed, the world is found by ot-bench (the ``ot_bench.worlds`` entry point
``minigrid``): ``ot-bench list minigrid``, ``ot-bench train minigrid/doorkey-16x16
--learner ours``.  Importing this package registers it too, for a script that runs
it from a folder that was not installed.

Folder map: ``doorkey.toml`` (the templates' names and timeouts, the hierarchy, the
evaluation protocol), ``env.py`` (the adapter over MiniGrid's ``DoorKeyEnv``),
``templates.py`` (the scripted skills as option templates, the hierarchy),
``expert.py`` (the scripted expert), ``world.py`` (the Gymnasium ids and the
:class:`ot_bench.World`), ``configs/`` (the learners' defaults in this world).
"""

from ot_bench import register_world

from .env import ACTION_NAMES, SUBTASKS, DoorKeyTask, FlatOneHotObservation, observe, one_hot, task_name
from .expert import DoorKeyExpert
from .world import WORLD, env_id

register_world(WORLD)  # the entry point registers this same world; once is enough

__all__ = [
    "ACTION_NAMES", "SUBTASKS", "WORLD", "DoorKeyExpert", "DoorKeyTask", "FlatOneHotObservation", "env_id", "observe",
    "one_hot", "task_name",
]  # fmt: skip
