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

from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples, ReplayBufferSamples
from stable_baselines3.common.vec_env import DummyVecEnv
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
    train_window: int = 100  # training episodes behind ``training_success``

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> DQNConfig:
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown DQN settings {unknown}; valid settings: {sorted(known)}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class _SMDPFields:
    """Keeps each transition's discount and the actions available after it beside a stable-baselines3 buffer.

    ``infos`` carry ``discount`` and, optionally, ``next_mask`` (which options
    can start in the next state; all by default).  After :meth:`sample`,
    ``next_masks`` holds the sampled transitions' masks, in the batch's order.
    """

    buffer_size: int
    n_envs: int
    pos: int
    action_space: spaces.Discrete

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.discounts = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.masks = np.ones((self.buffer_size, self.n_envs, int(self.action_space.n)), dtype=bool)
        self.next_masks = torch.ones(0, int(self.action_space.n), dtype=torch.bool)

    def add(self, obs: Any, next_obs: Any, action: Any, reward: Any, done: Any, infos: list[dict[str, Any]]) -> None:
        self.discounts[self.pos] = [info["discount"] for info in infos]
        self.masks[self.pos] = [info.get("next_mask", True) for info in infos]
        super().add(obs, next_obs, action, reward, done, infos)

    def _with_fields(self, samples: Any, parts: list[tuple[np.ndarray, np.ndarray]]) -> Any:
        discounts = np.concatenate([self.discounts[rows, envs] for rows, envs in parts])
        self.next_masks = torch.as_tensor(np.concatenate([self.masks[rows, envs] for rows, envs in parts]))
        return samples._replace(discounts=self.to_torch(discounts.reshape(-1, 1)))


class SMDPReplayBuffer(_SMDPFields, ReplayBuffer):
    """stable-baselines3's replay buffer, with each transition's discount and next action mask."""

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> ReplayBufferSamples:
        samples = super()._get_samples(batch_inds, env)
        return self._with_fields(samples, [(batch_inds, np.zeros_like(batch_inds))])


class SMDPHerReplayBuffer(_SMDPFields, HerReplayBuffer):
    """stable-baselines3's hindsight replay buffer, with each transition's discount and next action mask.

    A relabelled transition keeps both (they depend on the option and the
    state, not on the goal) and is rewarded by the env's ``compute_reward`` at
    the state where the option ended.
    """

    def sample(self, batch_size: int, env: Any = None) -> DictReplayBufferSamples:
        self._parts: list[tuple[np.ndarray, np.ndarray]] = []  # the real, then the virtual part, as sample() joins them
        return self._with_fields(super().sample(batch_size, env), self._parts)

    def _get_real_samples(self, batch_indices: np.ndarray, env_indices: np.ndarray, env: Any = None) -> Any:
        self._parts.append((batch_indices, env_indices))
        return super()._get_real_samples(batch_indices, env_indices, env)

    def _get_virtual_samples(self, batch_indices: np.ndarray, env_indices: np.ndarray, env: Any = None) -> Any:
        self._parts.append((batch_indices, env_indices))
        return super()._get_virtual_samples(batch_indices, env_indices, env)


def q_network(n_inputs: int, n_actions: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(n_inputs, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, n_actions)
    )


class SMDPDQN:
    """One level's learner: ``act`` while exploring, ``observe`` each transition, ``greedy`` to evaluate."""

    def __init__(
        self,
        observation_space: spaces.Space,
        n_actions: int,
        config: DQNConfig,
        seed: int,
        view: Callable[[Any], Any] | None = None,
        hindsight: tuple[gym.Env, dict[str, Any]] | None = None,
    ) -> None:
        """``view`` maps an observation to what this level sees (default: all of it); Dict observations are flattened.

        ``hindsight``: a goal-conditioned env (its ``compute_reward``) and
        ``HerReplayBuffer``'s arguments, to relabel goals in the memory.
        """
        self.config, self.n_actions = config, n_actions
        self.observation_space, self.view = observation_space, view
        self.rng = np.random.default_rng(seed)
        torch.manual_seed(seed)
        n_inputs = self.features(observation_space.sample()).size
        self.q = q_network(n_inputs, n_actions, config.hidden)
        self.optimizer = torch.optim.Adam(self.q.parameters(), lr=config.learning_rate)
        self.hindsight = hindsight is not None
        if hindsight is not None:
            env, arguments = hindsight
            self.memory = SMDPHerReplayBuffer(
                config.memory_size, observation_space, spaces.Discrete(n_actions), env=DummyVecEnv([lambda: env]),
                device="cpu", handle_timeout_termination=True, **arguments,
            )  # fmt: skip
        else:
            self.memory = SMDPReplayBuffer(
                config.memory_size, spaces.Box(-np.inf, np.inf, (n_inputs,), np.float32), spaces.Discrete(n_actions),
                device="cpu", handle_timeout_termination=False,
            )  # fmt: skip
        self.target = q_network(n_inputs, n_actions, config.hidden)
        self.target.load_state_dict(self.q.state_dict())
        self.episodes = 0
        self.recent: deque[bool] = deque(maxlen=config.train_window)  # the last training episodes' successes
        self.steps = 0  # primitive steps observed
        self.steps_since_learning = 0
        self.steps_since_target = 0

    def features(self, observation: Any) -> np.ndarray:
        """The network's input: the level's view of ``observation``, flattened, as float32."""
        if self.view is not None:
            observation = self.view(observation)
        elif isinstance(self.observation_space, spaces.Dict):
            observation = spaces.flatten(self.observation_space, observation)
        return np.asarray(observation, dtype=np.float32).ravel()

    @property
    def epsilon(self) -> float:
        c = self.config
        return max(c.epsilon_end, c.epsilon_start * c.epsilon_decay**self.episodes)

    def greedy(self, observation: Any, mask: np.ndarray | None = None) -> int:
        """The best action; with ``mask``, the best of those it allows (the options that can start)."""
        with torch.no_grad():
            values = self.q(torch.as_tensor(self.features(observation))[None])[0]
        if mask is not None and np.any(mask):
            values = values.masked_fill(~torch.as_tensor(mask), -torch.inf)
        return int(values.argmax())

    def act(self, observation: Any, mask: np.ndarray | None = None) -> int:
        """The exploring policy: epsilon-greedy with the decayed epsilon."""
        return self.choose(observation, mask, self.epsilon, self.rng)

    def choose(self, observation: Any, mask: Any, epsilon: float, rng: np.random.Generator) -> int:
        """With probability ``epsilon`` an action ``mask`` allows, drawn from ``rng``; else the greedy one."""
        if epsilon and rng.random() < epsilon:
            allowed = np.flatnonzero(mask) if mask is not None and np.any(mask) else np.arange(self.n_actions)
            return int(rng.choice(allowed))
        return self.greedy(observation, mask)

    def observe(
        self, observation: Any, action: int, reward: float, next_observation: Any,
        terminated: bool, discount: float, duration: int, truncated: bool = False,
        next_mask: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """Store one SMDP transition (``duration`` primitive steps); learn when a phase is due.

        ``next_mask``: the actions that can start in ``next_observation`` (the
        target maximises over those only); all, when not given.
        """
        info = {"discount": discount, "next_mask": True if next_mask is None else next_mask}
        if self.hindsight:  # whole observations, goals included, and episode ends for the relabelling
            info["TimeLimit.truncated"] = truncated and not terminated
            self.memory.add(
                {k: v[None] for k, v in observation.items()}, {k: v[None] for k, v in next_observation.items()},
                np.array([[action]]), np.array([reward]), np.array([terminated or truncated]), [info],
            )  # fmt: skip
        else:
            self.memory.add(
                self.features(observation)[None], self.features(next_observation)[None], np.array([[action]]),
                np.array([reward]), np.array([terminated]), [info],
            )  # fmt: skip
        self.steps += duration
        self.steps_since_learning += duration
        self.steps_since_target += duration
        if self.steps_since_learning >= self.config.learn_every:
            self.steps_since_learning = 0
            if self.steps_since_target >= self.config.target_every:
                self.steps_since_target = 0
                self.target.load_state_dict(self.q.state_dict())
            self.learn()

    def _inputs(self, observations: Any) -> torch.Tensor:
        """A batch's network inputs: hindsight memories hold Dict observations, flattened here in the space's order."""
        if isinstance(observations, dict):
            return torch.cat([observations[key].float() for key in self.observation_space.spaces], dim=1)
        return observations

    def end_episode(self, success: bool = False) -> None:
        self.episodes += 1
        self.recent.append(success)

    @property
    def training_success(self) -> float:
        """The success rate of the last ``train_window`` training episodes (exploring): the seed's "average reward"."""
        return sum(self.recent) / len(self.recent) if self.recent else 0.0

    def learn(self) -> None:
        stored = self.memory.size()
        if stored == 0 or (self.hindsight and not self.memory.ep_length.any()):  # HER samples whole episodes
            return
        target = self.target
        for _ in range(self.config.gradient_steps):
            batch = self.memory.sample(min(self.config.batch_size, stored))
            observations, next_observations = self._inputs(batch.observations), self._inputs(batch.next_observations)
            allowed = self.memory.next_masks
            with torch.no_grad():  # double DQN: the online network picks (among allowed actions), the copy values
                pick = self.q(next_observations).masked_fill(~allowed, -torch.inf).argmax(dim=1, keepdim=True)
                best_next = target(next_observations).gather(1, pick)
                goal = batch.rewards + batch.discounts * (1.0 - batch.dones) * best_next
            value = self.q(observations).gather(1, batch.actions.long())
            loss = nn.functional.smooth_l1_loss(value, goal)
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
