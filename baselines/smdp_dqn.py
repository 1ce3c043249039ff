"""DQN over an SMDP: one network choosing among options, each transition with its own discount.

A template transition is discounted by ``gamma ** d`` (the expected horizon,
seed A.2.3) and a primitive by ``gamma``, or, for option-value iteration, by
``gamma ** duration`` (the exact horizon): the caller passes the discount of
each transition.  As in the seed: Adam, a replay memory, learning every fixed
number of environment steps, and an exponentially decayed epsilon.  Each learning phase takes
``gradient_steps`` steps towards the double-DQN target ``r + discount * Q_target(s', argmax_a' Q(s', a'))`` (zero past a
terminal state), ``Q_target`` being a copy of the network refreshed every
``target_every`` steps (by default at every phase).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from torch import nn


@dataclass(frozen=True)
class DQNConfig:
    memory_size: int  # transitions
    batch_size: int
    learn_every: int  # environment (primitive) steps between learning phases
    learning_rate: float
    target_every: int = 0  # environment steps between copies of the target network (0: at every phase)
    gradient_steps: int = 20  # per learning phase
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay: float = 0.999  # per episode: epsilon = max(end, start * decay ** episodes)
    hidden: int = 128

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> DQNConfig:
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown DQN settings {unknown}; valid settings: {sorted(known)}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class SMDPReplayBuffer(ReplayBuffer):
    """stable-baselines3's replay buffer, keeping each transition's discount (``info["discount"]``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.discounts = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        self.discounts[self.pos] = [info["discount"] for info in infos]
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> ReplayBufferSamples:
        samples = super()._get_samples(batch_inds, env)
        discounts = self.to_torch(self.discounts[batch_inds, 0].reshape(-1, 1))
        return samples._replace(discounts=discounts)


def q_network(n_inputs: int, n_actions: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(n_inputs, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, n_actions)
    )


class SMDPDQN:
    """One level's learner: ``act`` while exploring, ``observe`` each transition, ``greedy`` to evaluate."""

    def __init__(
        self,
        observation_space: spaces.Box,
        n_actions: int,
        config: DQNConfig,
        seed: int,
    ) -> None:
        self.config, self.n_actions = config, n_actions
        self.rng = np.random.default_rng(seed)
        torch.manual_seed(seed)
        self.q = q_network(int(np.prod(observation_space.shape)), n_actions, config.hidden)
        self.optimizer = torch.optim.Adam(self.q.parameters(), lr=config.learning_rate)
        self.memory = SMDPReplayBuffer(
            config.memory_size, observation_space, spaces.Discrete(n_actions), device="cpu",
            handle_timeout_termination=False,
        )  # fmt: skip
        self.target = q_network(int(np.prod(observation_space.shape)), n_actions, config.hidden)
        self.target.load_state_dict(self.q.state_dict())
        self.episodes = 0
        self.steps_since_learning = 0
        self.steps_since_target = 0

    @property
    def epsilon(self) -> float:
        c = self.config
        return max(c.epsilon_end, c.epsilon_start * c.epsilon_decay**self.episodes)

    def greedy(self, observation: np.ndarray) -> int:
        with torch.no_grad():
            return int(self.q(torch.as_tensor(observation, dtype=torch.float32)[None]).argmax())

    def act(self, observation: np.ndarray) -> int:
        if self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.n_actions))
        return self.greedy(observation)

    def observe(
        self, observation: np.ndarray, action: int, reward: float, next_observation: np.ndarray,
        terminated: bool, discount: float, duration: int,
    ) -> None:  # fmt: skip
        """Store one SMDP transition (``duration`` primitive steps); learn when a phase is due."""
        self.memory.add(
            observation[None], next_observation[None], np.array([[action]]), np.array([reward]),
            np.array([terminated]), [{"discount": discount}],
        )  # fmt: skip
        self.steps_since_learning += duration
        self.steps_since_target += duration
        if self.steps_since_learning >= self.config.learn_every:
            self.steps_since_learning = 0
            if self.steps_since_target >= self.config.target_every:
                self.steps_since_target = 0
                self.target.load_state_dict(self.q.state_dict())
            self.learn()

    def end_episode(self) -> None:
        self.episodes += 1

    def learn(self) -> None:
        stored = self.memory.size()
        if stored == 0:
            return
        target = self.target
        for _ in range(self.config.gradient_steps):
            batch = self.memory.sample(min(self.config.batch_size, stored))
            with torch.no_grad():  # double DQN: the online network picks, the frozen copy values
                pick = self.q(batch.next_observations).argmax(dim=1, keepdim=True)
                best_next = target(batch.next_observations).gather(1, pick)
                goal = batch.rewards + batch.discounts * (1.0 - batch.dones) * best_next
            value = self.q(batch.observations).gather(1, batch.actions.long())
            loss = nn.functional.smooth_l1_loss(value, goal)
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
