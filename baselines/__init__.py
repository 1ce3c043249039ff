"""Reference learners of ot-bench (imported as ``ot_bench.baselines``).

Each learner is built from a task id and a config (hyperparameters from
``configs/<world>.toml``, overridden by the dict given) and has
``learn(budget, callback)``, ``policy(env)``, ``save(path)`` and ``load(path)``.

Being built (issue 5): the machinery is tested (SMDP discounting,
determinism, save/load, resume), the learning settings are not yet tuned to
reproduce the seed's figures, and there is no ``ot-bench train`` yet.
"""

from __future__ import annotations

from typing import Any

from .hierarchical import HierarchicalLearner
from .ours import OptionTemplates
from .ovi import OptionValueIteration

LEARNERS: dict[str, type[HierarchicalLearner]] = {cls.name: cls for cls in (OptionTemplates, OptionValueIteration)}

__all__ = ["LEARNERS", "HierarchicalLearner", "OptionTemplates", "OptionValueIteration", "make_learner"]


def make_learner(name: str, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> HierarchicalLearner:
    if name not in LEARNERS:
        raise ValueError(f"unknown learner {name!r}; valid learners: {', '.join(LEARNERS)}")
    return LEARNERS[name](task, config, seed)
