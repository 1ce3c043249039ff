"""ot-bench: benchmark environments and learners for hierarchical RL with option templates.

Importing the package registers every environment id with Gymnasium
(``ot_bench/Craft-GetGold-v0``, ...) and every world with :mod:`ot_bench.registry`.
"""

__version__ = "0.1.0"
__url__ = "https://github.com/ot-bench/ot-bench"  # the project's home: records link the code they ran

from . import envs
from .learners import register_learner
from .options import ClosedLoopTemplate, InstantTemplate, LearnedOption, OptionTemplate
from .registry import make, resolve, task_ids
from .wrappers import OptionPolicy, OptionTemplateWrapper, compose

__all__ = [
    "ClosedLoopTemplate",
    "InstantTemplate",
    "LearnedOption",
    "OptionPolicy",
    "OptionTemplate",
    "OptionTemplateWrapper",
    "compose",
    "envs",
    "make",
    "register_learner",
    "resolve",
    "task_ids",
]
