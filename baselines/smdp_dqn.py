"""DQN over an SMDP: one network choosing among options, each transition with its own discount.

A template transition is discounted by ``gamma ** d`` (the expected horizon,
the paper's A.2.3) and a primitive by ``gamma``, or, for option-value iteration, by
``gamma ** duration`` (the exact horizon): the caller passes the discount of
each transition.  As in the paper: Adam, a replay memory, learning every fixed
number of environment steps, and an exponentially decayed epsilon.  Each learning phase takes
``gradient_steps`` steps towards the double-DQN target ``r + discount * Q_target(s', argmax_a' Q(s', a'))`` (zero past a
terminal state), ``Q_target`` being a copy of the network refreshed every
``target_every`` steps (by default at every phase).

Speed: the memory of an ordinary level is a block of preallocated arrays
(:class:`~.memory.TransitionMemory`) sampled by the level's own generator, and
:meth:`SMDPDQN.choose_many` makes the choices of many worlds in one forward
pass.  The update is written out (:meth:`SMDPDQN.step`, with :mod:`.flatnet`):
the forward passes, the Huber loss's gradient back through the three layers,
and Adam on the network's parameters held in one flat tensor; it takes two
thirds of the time of autograd's and ``torch.optim``'s step.

``state_dict`` / ``load_state_dict`` hold all of a level's state (networks,
optimizer, memory, generator, counters).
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

from . import checkpoint
from .flatnet import Adam, activations, backward, flatten, gradient_views, linear_layers, mlp
from .memory import TransitionMemory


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
        self.q = mlp(n_inputs, n_actions, config.hidden, 2)
        self.optimizer = Adam(flatten(self.q), lr=config.learning_rate)
        self.hindsight = hindsight is not None
        if hindsight is not None:
            from stable_baselines3.common.vec_env import DummyVecEnv

            from .her import SMDPHerReplayBuffer  # stable-baselines3 (2 s to import) only where hindsight needs it

            env, arguments = hindsight
            self.memory: Any = SMDPHerReplayBuffer(
                config.memory_size, observation_space, spaces.Discrete(n_actions), env=DummyVecEnv([lambda: env]),
                device="cpu", handle_timeout_termination=True, **arguments,
            )  # fmt: skip
        else:
            self.memory = TransitionMemory(config.memory_size, {
                "observations": ((n_inputs,), np.float32), "actions": ((1,), np.int64),
                "rewards": ((1,), np.float32), "next_observations": ((n_inputs,), np.float32),
                "dones": ((1,), np.float32), "discounts": ((1,), np.float32), "next_masks": ((n_actions,), bool),
            })  # fmt: skip
        self.target = mlp(n_inputs, n_actions, config.hidden, 2)
        self.target_parameters = flatten(self.target)
        self.target_parameters.copy_(self.optimizer.parameters)
        self.layers, self.target_layers = linear_layers(self.q), linear_layers(self.target)
        self._everything = np.ones(n_actions, bool)  # the mask of a choice that has none
        self.gradients = gradient_views(self.optimizer.grad, self.layers)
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
        """The best action; with ``mask`` (a bool array), the best of those it allows (the options that can start)."""
        return self.greedy_many([observation], [mask])[0]

    def greedy_many(self, observations: Sequence[Any], masks: Sequence[Any]) -> list[int]:
        """The best action for each observation (among those its mask allows, where it has one): one forward pass."""
        inputs = torch.from_numpy(np.stack([self.features(observation) for observation in observations]))
        values = activations(self.layers, inputs)[-1]
        if any(mask is not None for mask in masks):
            keep = np.stack([m if m is not None and m.any() else self._everything for m in masks])
            values = values.masked_fill(torch.from_numpy(~keep), -torch.inf)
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
                # rng.integers over the allowed actions draws what rng.choice(allowed) draws, in a sixth of its time
                if mask is not None and mask.any():
                    allowed = mask.nonzero()[0]
                    choices[row] = int(allowed[rng.integers(len(allowed))])
                else:
                    choices[row] = int(rng.integers(self.n_actions))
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
                self.target_parameters.copy_(self.optimizer.parameters)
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
            self.step(self._batch(min(self.config.batch_size, stored)))

    def step(self, batch: tuple[torch.Tensor, ...]) -> None:
        """One gradient step of the Huber loss (mean over ``batch``) towards the double-DQN target, then Adam."""
        observations, actions, rewards, next_observations, dones, discounts, allowed = batch
        # double DQN: the online network picks (among allowed actions), the copy values
        pick = activations(self.layers, next_observations)[-1].masked_fill(~allowed, -torch.inf).argmax(1, keepdim=True)
        best_next = activations(self.target_layers, next_observations)[-1].gather(1, pick)
        goal = rewards + discounts * (1.0 - dones) * best_next
        outputs = activations(self.layers, observations)
        # d loss / d value: smooth_l1_loss's gradient, the error clipped to [-1, 1], over the batch's size
        error = (outputs[-1].gather(1, actions) - goal).clamp_(-1.0, 1.0).div_(len(actions))
        upstream = torch.zeros_like(outputs[-1]).scatter_(1, actions, error)
        backward(self.layers, outputs, upstream, self.gradients)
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
