"""hac: Hierarchical Actor-Critic (Levy, Konidaris, Platt, Saenko, ICLR 2019) for Fetch and Stack.

``levels`` DDPG actor-critics, one above the other.  The top level's goal is
the task's (every block at its tower spot); each level above the bottom
proposes a subgoal for the level below, a point of the *subgoal space*: the
gripper position and every block position (what the bottom level can be
asked to bring about).  Every level acts at most ``horizon`` times per goal it
is given; the bottom level's actions are the env's.  A goal is reached when
every point (gripper, blocks) is within ``goal_distance`` of its target.

The three kinds of transition that make HAC learn in parallel at all levels:

* **hindsight action**: a level's action is stored as the subgoal the level
  below actually reached, so higher levels learn as if the lower ones were
  already good;
* **hindsight goal**: after a level's ``horizon`` attempts, its transitions
  are stored again with goals that were reached later in the same attempts
  (the HER idea), each rewarded 0 when it reaches that goal, else -1;
* **subgoal testing**: with probability ``subgoal_test``, a subgoal is tried
  with every level below acting greedily; a missed one is stored with reward
  ``-horizon`` and no future, so levels propose subgoals the levels below can reach.

Rewards are -1 per attempt, 0 at the goal (which ends the value's future);
the critics output ``-horizon * sigmoid(x)``, so values stay in HAC's
``[-horizon, 0]``.  Each level has a replay memory of (state + goal, action)
transitions, sampled by its own generator, and learns by ``gradient_steps``
DDPG steps after every episode (written out: :class:`Level`).  Defaults: Levy et al. (2019) and their code;
values: ``configs/hac/stacking.toml``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from ot_bench.evaluation import evaluate

from . import checkpoint
from .flatnet import Adam, Layers, activations, backward, flatten, gradient_views, linear_layers, mlp
from .learner import Callback, SinglePolicyLearner
from .memory import TransitionMemory


class Level:
    """One level's actor, critic (bounded to [-horizon, 0]), their target copies, optimizers and memory.

    The DDPG update is written out (:mod:`.flatnet`): each network's parameters
    in one flat tensor, the critic's and the actor's gradients by hand, Adam
    on each, and a soft target update in one op a network.
    """

    def __init__(self, n_state: int, n_goal: int, action_low: np.ndarray, action_high: np.ndarray, config: dict,
                 seed: int) -> None:  # fmt: skip
        self.low, self.high = action_low.astype(np.float32), action_high.astype(np.float32)
        self.centre, self.scale = (self.high + self.low) / 2, (self.high - self.low) / 2
        self.n_inputs, n_action, hidden = n_state + n_goal, len(action_low), config["hidden"]
        self.bound = float(config["horizon"])
        n_in = self.n_inputs
        self.actor, self.critic = mlp(n_in, n_action, hidden, 3), mlp(n_in + n_action, 1, hidden, 3)
        self.actor_target, self.critic_target = mlp(n_in, n_action, hidden, 3), mlp(n_in + n_action, 1, hidden, 3)
        self.actor_optimizer = Adam(flatten(self.actor), lr=config["actor_learning_rate"])
        self.critic_optimizer = Adam(flatten(self.critic), lr=config["critic_learning_rate"])
        self.targets = (
            (flatten(self.actor_target), self.actor_optimizer.parameters),
            (flatten(self.critic_target), self.critic_optimizer.parameters),
        )
        for target, online in self.targets:
            target.copy_(online)
        self.actor_layers, self.critic_layers = linear_layers(self.actor), linear_layers(self.critic)
        self.actor_target_layers = linear_layers(self.actor_target)
        self.critic_target_layers = linear_layers(self.critic_target)
        self.actor_gradients = gradient_views(self.actor_optimizer.grad, self.actor_layers)
        self.critic_gradients = gradient_views(self.critic_optimizer.grad, self.critic_layers)
        self._centre, self._scale = torch.as_tensor(self.centre), torch.as_tensor(self.scale)
        self.memory = TransitionMemory(config["memory_size"], {
            "observations": ((n_in,), np.float32), "actions": ((n_action,), np.float32),
            "rewards": ((1,), np.float32), "next_observations": ((n_in,), np.float32), "dones": ((1,), np.float32),
        })  # fmt: skip
        self.rng = np.random.default_rng(seed)  # the memory's sampling

    def policy(self, layers: Layers, inputs: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor, torch.Tensor]:
        """The actor's layer outputs, ``tanh(output)`` and its action, ``centre + scale * tanh(output)``."""
        outputs = activations(layers, inputs)
        squashed = torch.tanh(outputs[-1])
        return outputs, squashed, squashed * self._scale + self._centre

    def value(
        self, layers: Layers, inputs: torch.Tensor, action: torch.Tensor
    ) -> tuple[list[torch.Tensor], torch.Tensor, torch.Tensor]:
        """The critic's layer outputs, ``sigmoid(output)`` and the value ``-horizon * sigmoid(output)``."""
        outputs = activations(layers, torch.cat([inputs, action], dim=1))
        squashed = torch.sigmoid(outputs[-1])
        return outputs, squashed, squashed * -self.bound

    def act(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        inputs = torch.from_numpy(np.concatenate([state, goal]).astype(np.float32, copy=False))[None]
        return self.policy(self.actor_layers, inputs)[2][0].numpy()

    def store(self, state, goal, action, reward: float, next_state, done: bool) -> None:
        self.memory.add(np.concatenate([state, goal]), action, reward, np.concatenate([next_state, goal]), done)

    def update(self, steps: int, batch_size: int, gamma: float, tau: float) -> None:
        if self.memory.size() < batch_size:
            return
        for _ in range(steps):
            self.step(self.memory.sample(batch_size, self.rng), gamma)
            for target, online in self.targets:  # soft target updates
                target.lerp_(online, tau)

    def step(self, batch: tuple[torch.Tensor, ...], gamma: float) -> None:
        """One DDPG step: the critic's (mean squared error to the bootstrapped goal), then the actor's, each Adam."""
        observations, actions, rewards, next_observations, dones = batch
        n = len(observations)
        next_action = self.policy(self.actor_target_layers, next_observations)[2]
        next_value = self.value(self.critic_target_layers, next_observations, next_action)[2]
        goal = rewards + gamma * (1.0 - dones) * next_value
        # the critic: d loss / d output = 2 (value - goal) / n * d value / d output, and that is value * (1 - sigmoid)
        outputs, squashed, value = self.value(self.critic_layers, observations, actions)
        upstream = (value - goal).mul_(2.0 / n).mul_(value * (1.0 - squashed))
        backward(self.critic_layers, outputs, upstream, self.critic_gradients)
        self.critic_optimizer.step()
        # the actor, against the critic just stepped: loss -mean(value), back through the critic to the action
        actor_outputs, tanh, action = self.policy(self.actor_layers, observations)
        outputs, squashed, value = self.value(self.critic_layers, observations, action)
        upstream = value.mul_(1.0 - squashed).mul_(-1.0 / n)
        to_action = backward(self.critic_layers, outputs, upstream, None, to_inputs=True)[:, self.n_inputs :]
        upstream = to_action.mul_(self._scale).mul_(1.0 - tanh * tanh)  # back through centre + scale * tanh
        backward(self.actor_layers, actor_outputs, upstream, self.actor_gradients)
        self.actor_optimizer.step()

    def state_dict(self) -> dict[str, Any]:
        networks = {name: getattr(self, name).state_dict() for name in _LEVEL_PARTS}
        return {**networks, "memory": self.memory.state_dict(), "rng": checkpoint.generator_state(self.rng)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "rng" not in state:
            raise ValueError("this checkpoint's HAC levels are an older ot-bench's (torch.optim): train the run again")
        for name in _LEVEL_PARTS:
            getattr(self, name).load_state_dict(state[name])
        self.memory.load_state_dict(state["memory"])
        checkpoint.set_generator_state(self.rng, state["rng"])


_LEVEL_PARTS = ("actor", "critic", "actor_target", "critic_target", "actor_optimizer", "critic_optimizer")


class HAC(SinglePolicyLearner):
    """Hierarchical Actor-Critic on a stacking task (the module docstring has the method)."""

    name = "hac"
    families = ("hac",)

    def __init__(self, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> None:
        super().__init__(task, config, seed)
        self.env = gym.make(self.world.env_id(self.root), **self.config["env"])
        self.eval_env = gym.make(self.world.env_id(self.root), **self.config["env"])
        self.rng = np.random.default_rng(seed)
        world = self.env.unwrapped
        n_blocks = world.n_blocks
        subgoals = getattr(world, "subgoal_space", None)
        if not isinstance(subgoals, spaces.Box):
            raise ValueError(
                f"hac needs an env whose unwrapped world has subgoal_space (a Box of the gripper's and the blocks' "
                f"positions); {type(world).__name__} of {self.task} has none"
            )
        self.subgoal_low, self.subgoal_high = subgoals.low, subgoals.high
        n_state = world.observation_space["observation"].shape[0]
        n_subgoal, n_goal = 3 * (n_blocks + 1), 3 * n_blocks
        c = self.config
        if c["levels"] < 2:
            raise ValueError(f"hac needs at least 2 levels, got levels={c['levels']}")
        action = self.env.action_space
        self.levels = [Level(n_state, n_subgoal, action.low, action.high, c, seed * 1_000 + 1)]
        for number in range(1, c["levels"]):
            n_level_goal = n_goal if number == c["levels"] - 1 else n_subgoal
            level = Level(n_state, n_level_goal, self.subgoal_low, self.subgoal_high, c, seed * 1_000 + 1 + number)
            self.levels.append(level)
        self._observation: dict[str, np.ndarray] | None = None
        self._done = False
        self._plan: list[list[Any]] = []  # acting: per level, its current goal and the attempts it has left

    # -- the goal spaces ---------------------------------------------------------------------

    @staticmethod
    def state(observation: dict[str, np.ndarray]) -> np.ndarray:
        return np.clip(observation["observation"], -10.0, 10.0).astype(np.float32)

    def achieved(self, observation: dict[str, np.ndarray], level: int) -> np.ndarray:
        """What a level's goal is compared with: the task's goal at the top, gripper + blocks below it."""
        if level == len(self.levels) - 1:
            return observation["achieved_goal"].astype(np.float32)
        return np.concatenate([observation["observation"][:3], observation["achieved_goal"]]).astype(np.float32)

    def reached(self, achieved: np.ndarray, goal: np.ndarray) -> bool:
        points = np.abs(achieved - goal).reshape(-1, 3)
        return bool(np.linalg.norm(points, axis=1).max() < self.config["goal_distance"])

    # -- learning ----------------------------------------------------------------------------

    def learn(self, budget: int, callback: Callback | None = None) -> HAC:
        c = self.config
        while self.env_steps < budget:
            observation, _ = self.env.reset(seed=self.seed * 1_000_003 + self.episodes)
            self._observation = observation
            self._done = False
            self._run(len(self.levels) - 1, observation["desired_goal"].astype(np.float32), False, budget)
            self.episodes += 1
            for level in self.levels:
                level.update(c["gradient_steps"], c["batch_size"], c["gamma"], c["tau"])
            if self.env_steps >= self._next_eval:
                self._next_eval += c["eval_every"]
                self._record_score(evaluate(self.act, self.eval_env, self._eval_seeds), callback)
        return self

    def _run(self, number: int, goal: np.ndarray, testing: bool, budget: int) -> None:
        """Level ``number`` pursues ``goal`` for at most ``horizon`` attempts (the top level: to the episode's end)."""
        c, level = self.config, self.levels[number]
        top = number == len(self.levels) - 1
        trajectory: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        attempts = 0
        while not self._done and (top or attempts < c["horizon"]):
            attempts += 1
            observation = self._observation
            state = self.state(observation)
            action = level.act(state, goal)
            if not testing:
                action = self._explore(action, level)
            if number == 0:
                observation, _, terminated, truncated, info = self.env.step(action)
                self.env_steps += 1
                self._observation = observation
                self._done = terminated or truncated or bool(info.get("is_success")) or self.env_steps >= budget
                stored_action = action
            else:
                test = testing or self.rng.random() < c["subgoal_test"]
                self._run(number - 1, action, test, budget)
                observation = self._observation
                reached_below = self.achieved(observation, number - 1)
                if test and not self.reached(reached_below, action):  # subgoal testing: a missed subgoal
                    level.store(state, goal, action, -float(c["horizon"]), self.state(observation), True)
                stored_action = reached_below  # hindsight action: what the level below did reach
            achieved = self.achieved(observation, number)
            hit = self.reached(achieved, goal)
            level.store(state, goal, stored_action, 0.0 if hit else -1.0, self.state(observation), hit)
            trajectory.append((state, stored_action, self.state(observation), achieved))
            if hit:
                break
        self._hindsight_goals(level, trajectory)

    def _hindsight_goals(self, level: Level, trajectory: list) -> None:
        """HER at every level: each transition again, with goals reached later in the same attempts."""
        for index, (state, action, next_state, _) in enumerate(trajectory):
            for later in self.rng.integers(index, len(trajectory), size=self.config["hindsight_goals"]):
                goal = trajectory[later][3]
                hit = self.reached(trajectory[index][3], goal)
                level.store(state, goal, action, 0.0 if hit else -1.0, next_state, hit)

    def _explore(self, action: np.ndarray, level: Level) -> np.ndarray:
        """Gaussian noise of ``noise`` x the action range, or, with ``random_action``, a uniform action."""
        if self.rng.random() < self.config["random_action"]:
            return self.rng.uniform(level.low, level.high).astype(np.float32)
        noisy = action + self.rng.normal(0.0, self.config["noise"], action.shape) * level.scale
        return np.clip(noisy, level.low, level.high).astype(np.float32)

    # -- acting ------------------------------------------------------------------------------

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The greedy hierarchy, one primitive action per call: subgoals are kept until reached or spent."""
        top = len(self.levels) - 1
        if self.eval_env.unwrapped.elapsed_steps == 0 or not self._plan:
            self._plan = [[None, 0] for _ in self.levels]
        self._plan[top] = [observation["desired_goal"].astype(np.float32), np.inf]
        state = self.state(observation)
        # From the top down, a level sets a new subgoal below once the last is reached or its attempts are spent.
        for number in range(top, 0, -1):
            goal, attempts = self._plan[number - 1]
            if goal is None or attempts <= 0 or self.reached(self.achieved(observation, number - 1), goal):
                self._plan[number - 1] = [self.levels[number].act(state, self._plan[number][0]), self.config["horizon"]]
                self._plan[number][1] -= 1
                for lower in range(number - 1):
                    self._plan[lower] = [None, 0]
        self._plan[0][1] -= 1
        return self.levels[0].act(state, self._plan[0][0])

    def policy(self, env: gym.Env) -> HAC:
        self.eval_env = env
        return self

    # -- checkpoints -------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Each level's networks, optimizers and memory, and the exploration generator."""
        return {
            **super().state_dict(),
            "levels": [level.state_dict() for level in self.levels],
            "rng": checkpoint.generator_state(self.rng),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        for level, saved in zip(self.levels, state["levels"], strict=True):
            level.load_state_dict(saved)
        checkpoint.set_generator_state(self.rng, state["rng"])
