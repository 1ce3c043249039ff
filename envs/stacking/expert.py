"""The scripted composition for stacking: the state machines of the templates, at any level."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ot_bench.wrappers import OptionTemplateWrapper

from .env import StackEnv
from .templates import MOTIONS, first_unplaced, phase, template


class StackingExpert:
    """Stacks block 0, 1, ... in order; on an :class:`OptionTemplateWrapper` it picks that level's templates.

    Raw env: continuous actions of the full composition.  Level 1: the index
    of the first block not yet in place.  Level 2 (``stack-N-place-i``): the
    index of the motion that placing block ``i`` calls for.
    """

    def __init__(self, env: gym.Env) -> None:
        self.env: StackEnv = env.unwrapped
        self.node = env.node if isinstance(env, OptionTemplateWrapper) else None
        self._stack = template(f"stack-{self.env.n_blocks}")

    def act(self, observation: Any = None) -> Any:
        if self.node is None:
            return self._stack.controller(self.env)
        if self.node.task == f"stack-{self.env.n_blocks}":
            return first_unplaced(self.env) or 0
        block = int(self.node.task.rsplit("-", 1)[1])
        return [m.key for m in MOTIONS].index(phase(self.env, block))

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        return np.asarray(self.act(observation)), None
