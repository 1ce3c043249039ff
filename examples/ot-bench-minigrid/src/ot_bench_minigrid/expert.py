"""DoorKey's scripted expert: the five skills in the order the state calls for, at any level."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ot_bench import OptionTemplateWrapper

from .templates import SKILLS, available, parse


class DoorKeyExpert:
    """Solves DoorKey with the templates' controllers.

    Raw env: MiniGrid's primitive actions.  Level 1 (an
    :class:`~ot_bench.OptionTemplateWrapper` of ``doorkey-NxN``): the index of the
    template the state calls for.  Level 2 (a subtask's env): that skill's actions.
    """

    def __init__(self, env: gym.Env) -> None:
        self.env = env.unwrapped
        self.node = env.node if isinstance(env, OptionTemplateWrapper) else None

    def act(self, observation: Any = None) -> int:
        subtask = self.env.subtask
        if self.node is not None and self.node.subtasks:  # level 1: choose a template
            return [parse(name)[1] for name in self.node.subtasks].index(available(self.env))
        return SKILLS[subtask or available(self.env)].controller(self.env)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        """stable-baselines3's signature."""
        return np.asarray(self.act(observation)), None
