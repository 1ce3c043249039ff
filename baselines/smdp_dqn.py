"""DQN over an SMDP: one network choosing among options, each transition with its own discount.

A template transition is discounted by ``gamma ** d`` (the expected horizon,
the paper's A.2.3) and a primitive by ``gamma``, or, for option-value iteration, by
``gamma ** duration`` (the exact horizon): the caller passes the discount of
each transition.  As in the paper: Adam, a replay memory, learning every fixed
number of environment steps, and an exponentially decayed epsilon.  Each learning phase takes
``gradient_steps`` steps towards the double-DQN target ``r + discount * Q_target(s', argmax_a' Q(s', a'))`` (zero past a
terminal state), ``Q_target`` being a copy of the network refreshed every
``target_every`` steps (by default at every phase).

Speed: the memory of an ordinary level is a block of preallocated tensors
(:class:`TransitionMemory`) sampled by the level's own generator, Adam is
torch's fused kernel, and :meth:`SMDPDQN.choose_many` makes the choices of many
worlds in one forward pass.  ``state_dict`` / ``load_state_dict`` hold all of
a level's state (networks, optimizer, memory, generator, counters).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

from . import checkpoint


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


class TransitionMemory:
    """A circular replay memory of SMDP transitions in preallocated arrays, sampled uniformly by a given generator.

    Each transition is (features, action, reward, next features, terminated,
    discount, next mask): what the double-DQN target needs.  The arrays are
    numpy's (a row is written in a few microseconds); a sampled batch is handed
    to torch without a copy.
    """

    def __init__(self, capacity: int, n_inputs: int, n_actions: int) -> None:
        self.capacity, self.pos, self.full = capacity, 0, False
        self.observations = np.zeros((capacity, n_inputs), dtype=np.float32)
        self.next_observations = np.zeros((capacity, n_inputs), dtype=np.float32)
        self.actions = np.zeros((capacity, 1), dtype=np.int64)
        self.rewards = np.zeros((capacity, 1), dtype=np.float32)
        self.dones = np.zeros((capacity, 1), dtype=np.float32)
        self.discounts = np.zeros((capacity, 1), dtype=np.float32)
        self.next_masks = np.ones((capacity, n_actions), dtype=bool)

    def size(self) -> int:
        return self.capacity if self.full else self.pos

    def add(
        self, features: np.ndarray, action: int, reward: float, next_features: np.ndarray, done: bool,
        discount: float, next_mask: Any,
    ) -> None:  # fmt: skip
        i = self.pos
        self.observations[i], self.next_observations[i] = features, next_features
        self.actions[i, 0], self.rewards[i, 0], self.dones[i, 0], self.discounts[i, 0] = action, reward, done, discount
        self.next_masks[i] = next_mask
        self.pos = (i + 1) % self.capacity
        self.full = self.full or self.pos == 0

    def sample(self, batch_size: int, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
        """(observations, actions, rewards, next observations, dones, discounts, next masks) of a uniform batch."""
        rows = rng.integers(0, self.size(), size=batch_size)
        return tuple(torch.from_numpy(getattr(self, name)[rows]) for name in _BATCH)

    def state_dict(self) -> dict[str, Any]:
        """The stored rows only (a memory still filling saves what it holds)."""
        rows = self.size()
        return {"arrays": {name: getattr(self, name)[:rows] for name in _BATCH}, "pos": self.pos, "full": self.full}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name, rows in state["arrays"].items():
            getattr(self, name)[: len(rows)] = rows
        self.pos, self.full = state["pos"], state["full"]


_BATCH = ("observations", "actions", "rewards", "next_observations", "dones", "discounts", "next_masks")


def q_network(n_inputs: int, n_actions: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(n_inputs, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, n_actions)
    )


class SMDPDQN:
    """One level's learner: ``choose_many`` to act (exploring, or as evaluated), ``observe`` each transition,
    ``greedy`` for the best action."""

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
        self.optimizer = torch.optim.Adam(self.q.parameters(), lr=config.learning_rate, fused=True)
        self.hindsight = hindsight is not None
        if hindsight is not None:
            env, arguments = hindsight
            self.memory: Any = SMDPHerReplayBuffer(
                config.memory_size, observation_space, spaces.Discrete(n_actions), env=DummyVecEnv([lambda: env]),
                device="cpu", handle_timeout_termination=True, **arguments,
            )  # fmt: skip
        else:
            self.memory = TransitionMemory(config.memory_size, n_inputs, n_actions)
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
        return self.greedy_many([observation], [mask])[0]

    def greedy_many(self, observations: Sequence[Any], masks: Sequence[Any]) -> list[int]:
        """The best action for each observation (among those its mask allows, where it has one): one forward pass."""
        inputs = torch.from_numpy(np.stack([self.features(observation) for observation in observations]))
        with torch.no_grad():
            values = self.q(inputs)
        if any(mask is not None for mask in masks):
            keep = np.stack([np.ones(self.n_actions, bool) if m is None or not np.any(m) else m for m in masks])
            values = values.masked_fill(~torch.from_numpy(keep), -torch.inf)
        return values.argmax(dim=1).tolist()

    def choose_many(
        self, observations: Sequence[Any], masks: Sequence[Any], epsilon: float, rngs: Sequence[np.random.Generator]
    ) -> list[int]:
        """For each observation, with probability ``epsilon`` an action its mask allows, drawn from its own
        generator (the same one may recur; drawn in order), else the greedy one; the greedy ones in one forward
        pass."""
        choices: list[int | None] = [None] * len(observations)
        for row, (mask, rng) in enumerate(zip(masks, rngs, strict=True)):
            if epsilon and rng.random() < epsilon:
                allowed = np.flatnonzero(mask) if mask is not None and np.any(mask) else np.arange(self.n_actions)
                choices[row] = int(rng.choice(allowed))
        greedy = [row for row, choice in enumerate(choices) if choice is None]
        if greedy:
            best = self.greedy_many([observations[row] for row in greedy], [masks[row] for row in greedy])
            for row, action in zip(greedy, best, strict=True):
                choices[row] = action
        return choices  # type: ignore[return-value]

    def observe(
        self, observation: Any, action: int, reward: float, next_observation: Any,
        terminated: bool, discount: float, duration: int, truncated: bool = False,
        next_mask: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """Store one SMDP transition (``duration`` primitive steps); learn when a phase is due.

        ``next_mask``: the actions that can start in ``next_observation`` (the
        target maximises over those only); all, when not given.
        """
        next_mask = True if next_mask is None else next_mask
        if self.hindsight:  # whole observations, goals included, and episode ends for the relabelling
            info = {"discount": discount, "next_mask": next_mask, "TimeLimit.truncated": truncated and not terminated}
            self.memory.add(
                {k: v[None] for k, v in observation.items()}, {k: v[None] for k, v in next_observation.items()},
                np.array([[action]]), np.array([reward]), np.array([terminated or truncated]), [info],
            )  # fmt: skip
        else:
            self.memory.add(
                self.features(observation), action, reward, self.features(next_observation), terminated, discount,
                next_mask,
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

    def _batch(self, size: int) -> tuple[torch.Tensor, ...]:
        """(observations, actions, rewards, next observations, dones, discounts, next masks) of a sampled batch."""
        if not self.hindsight:
            return self.memory.sample(size, self.rng)
        batch = self.memory.sample(size)
        return (
            self._inputs(batch.observations), batch.actions.long(), batch.rewards,
            self._inputs(batch.next_observations), batch.dones, batch.discounts, self.memory.next_masks,
        )  # fmt: skip

    def _inputs(self, observations: Any) -> torch.Tensor:
        """A batch's network inputs: hindsight memories hold Dict observations, flattened here in the space's order."""
        return torch.cat([observations[key].float() for key in self.observation_space.spaces], dim=1)

    def end_episode(self, success: bool = False) -> None:
        self.episodes += 1
        self.recent.append(success)

    @property
    def training_success(self) -> float:
        """The success rate of the last ``train_window`` training episodes (exploring): the paper's "average reward"."""
        return sum(self.recent) / len(self.recent) if self.recent else 0.0

    def learn(self) -> None:
        stored = self.memory.size()
        if stored == 0 or (self.hindsight and not self.memory.ep_length.any()):  # HER samples whole episodes
            return
        for _ in range(self.config.gradient_steps):
            observations, actions, rewards, next_observations, dones, discounts, allowed = self._batch(
                min(self.config.batch_size, stored)
            )
            with torch.no_grad():  # double DQN: the online network picks (among allowed actions), the copy values
                pick = self.q(next_observations).masked_fill(~allowed, -torch.inf).argmax(dim=1, keepdim=True)
                best_next = self.target(next_observations).gather(1, pick)
                goal = rewards + discounts * (1.0 - dones) * best_next
            value = self.q(observations).gather(1, actions)
            loss = nn.functional.smooth_l1_loss(value, goal)
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()

    # -- checkpoints -------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Everything the level needs to go on learning exactly as it would have (see :mod:`.checkpoint`)."""
        memory = checkpoint.buffer_state(self.memory) if self.hindsight else self.memory.state_dict()
        return {
            "q": self.q.state_dict(), "target": self.target.state_dict(), "optimizer": self.optimizer.state_dict(),
            "memory": memory, "rng": checkpoint.generator_state(self.rng), "episodes": self.episodes,
            "steps": self.steps, "steps_since_learning": self.steps_since_learning,
            "steps_since_target": self.steps_since_target, "recent": list(self.recent),
        }  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.q.load_state_dict(state["q"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        if self.hindsight:
            checkpoint.set_buffer_state(self.memory, state["memory"])
        else:
            self.memory.load_state_dict(state["memory"])
        checkpoint.set_generator_state(self.rng, state["rng"])
        self.episodes, self.steps = state["episodes"], state["steps"]
        self.steps_since_learning, self.steps_since_target = state["steps_since_learning"], state["steps_since_target"]
        self.recent.clear()
        self.recent.extend(state["recent"])
