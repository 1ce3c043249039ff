"""An agent of your own, as `ot-bench evaluate` takes it: a factory returning a policy or a learner.

    ot-bench evaluate craft/get-wood --agent examples/my_agent.py:make_policy
    ot-bench evaluate craft/get-wood --agent examples/my_agent.py:make_learner --budget 20000

The factory may take ``env`` (the task's Gymnasium env), ``seed`` and ``task``.
A policy has ``act(observation)`` (or stable-baselines3's ``predict``); a
learner has ``learn(env, budget, callback)`` and calls ``callback(policy)`` at
least once per episode, stopping when it returns False.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class TabularQ:
    """Q-learning over the observation vector's bytes: small enough to read, and it learns get wood."""

    def __init__(self, n_actions: int, seed: int, epsilon: float = 0.1, alpha: float = 0.5, gamma: float = 0.9):
        self.q: dict[bytes, np.ndarray] = {}
        self.n_actions, self.epsilon, self.alpha, self.gamma = n_actions, epsilon, alpha, gamma
        self.rng = np.random.default_rng(seed)

    def values(self, observation: Any) -> np.ndarray:
        return self.q.setdefault(np.asarray(observation).tobytes(), np.zeros(self.n_actions))

    def act(self, observation: Any) -> int:
        values = self.values(observation)
        return int(self.rng.choice(np.flatnonzero(values == values.max())))

    def learn(self, env: gym.Env, budget: int, callback: Any) -> None:
        observation, _ = env.reset(seed=int(self.rng.integers(2**31)))
        while callback(self):
            explore = self.rng.random() < self.epsilon
            action = int(self.rng.integers(self.n_actions)) if explore else self.act(observation)
            following, reward, terminated, truncated, _ = env.step(action)
            target = reward + (0.0 if terminated else self.gamma * self.values(following).max())
            self.values(observation)[action] += self.alpha * (target - self.values(observation)[action])
            observation = following
            if terminated or truncated:
                observation, _ = env.reset()


def make_policy(env: gym.Env, seed: int = 0) -> Any:
    """A trained policy would be loaded here (``stable_baselines3.DQN.load(path)`` is one); this one acts at random."""
    rng = np.random.default_rng(seed)
    return lambda observation: int(rng.integers(env.action_space.n))


def make_learner(env: gym.Env, seed: int = 0) -> TabularQ:
    return TabularQ(env.action_space.n, seed)
