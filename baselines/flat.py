"""flat-dqn: a flat learner on primitive actions, no hierarchy (the paper's flat baselines).

stable-baselines3 does the learning: DQN on Craft's primitive actions and on
football's one-player view (the active player, the built-in AI playing his
teammates, as GRF's DQN baseline); SAC with hindsight experience replay
(``HerReplayBuffer``) on stacking, whose actions are continuous.  The
algorithm and its arguments are data (``configs/flat/<world>.toml``).

Every ``eval_every`` environment steps the greedy policy plays the evaluation
seeds (an sb3 callback, so the exploration schedule spans the whole budget).
Checkpoints hold the networks' and optimizers' tensors, the replay buffer's
arrays, the counters and the generators as JSON, never a pickle, and the
training episode in progress (how it was reset and the actions since:
:class:`~ot_bench.baselines.checkpoint.EpisodeLog`).  They are written between
sb3's rollouts, where its state is whole: an evaluation falls within one, and
the callback that checkpoints is called once the rollout is learned from.  A
resumed run plays the episode again to where it was and goes on as the
uninterrupted run.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3 import DQN, SAC, TD3, HerReplayBuffer
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger

from ot_bench.evaluation import PerEpisode, evaluate
from ot_bench.options import Choice
from ot_bench.rollout import Chooser, Episode

from . import checkpoint
from .learner import Callback, SinglePolicyLearner

ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"dqn": DQN, "sac": SAC, "td3": TD3}
COUNTERS = ("num_timesteps", "_n_updates", "_episode_num", "_n_calls", "exploration_rate")


class FlatLearner(SinglePolicyLearner):
    """One stable-baselines3 model on the task's raw env; the config names the algorithm and its arguments."""

    name = "flat-dqn"
    families = ("flat",)

    def __init__(self, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> None:
        super().__init__(task, config, seed)
        algorithm = self.config["algorithm"]
        if algorithm not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {algorithm!r}; valid algorithms: {', '.join(ALGORITHMS)}")
        self._episode = checkpoint.EpisodeLog()  # the training episode in progress, for a checkpoint taken in it
        self.env = _Logged(self._make_env(), self._episode)
        self._eval_envs: Sequence[gym.Env] = []  # the protocol's evaluation episodes, played at once
        arguments = dict(self.config["arguments"])
        if self.config["hindsight"]:
            arguments["replay_buffer_class"] = HerReplayBuffer
            arguments["replay_buffer_kwargs"] = dict(self.config["hindsight_arguments"])
        policy = "MultiInputPolicy" if isinstance(self.env.observation_space, spaces.Dict) else "MlpPolicy"
        self.model = ALGORITHMS[algorithm](policy, self.env, seed=seed, device="cpu", verbose=0, **arguments)
        # a logger of its own: sb3's default one makes an empty SB3-<time> folder in the temp dir at every learn()
        self.model.set_logger(Logger(folder=None, output_formats=[]))
        self._discrete = isinstance(self.env.action_space, spaces.Discrete)

    def _make_env(self) -> gym.Env:
        return gym.make(self.world.env_id(self.root), **self.config["env"])

    def learn(self, budget: int, callback: Callback | None = None) -> FlatLearner:
        """Train until ``budget`` environment steps in all (a resumed learner counts its earlier steps)."""
        remaining = budget - self.model.num_timesteps
        if remaining > 0:
            if self.model._last_obs is None and self._episode.running:  # loaded from a checkpoint taken in it
                self._play_episode_again()
            evaluations = _Evaluations(self, callback)
            self.model.learn(remaining, callback=evaluations, reset_num_timesteps=False)
            evaluations.report()
        self.env_steps, self.episodes = self.model.num_timesteps, self.model._episode_num
        return self

    def act(self, observation: Any) -> Any:
        """The greedy action (the deterministic one for SAC and TD3)."""
        action = self.model.predict(observation, deterministic=True)[0]
        return int(action) if self._discrete else action

    def policy(self, env: gym.Env) -> FlatLearner:
        return self

    def _evaluate(self, callback: Callback | None) -> None:
        """The protocol's episodes played at once on as many envs, each episode's exploration its own."""
        self.env_steps, self.episodes = self.model.num_timesteps, self.model._episode_num
        if not self._eval_envs:  # made once: every episode is reset with an evaluation seed
            self._eval_envs = self.world.make_many(self.root, len(self._eval_seeds), **self.config["env"])
        epsilon = self.config["eval_epsilon"]

        def evaluated(episode: Episode, env: gym.Env) -> Chooser:
            return Chooser(_EvaluationPolicy(self, epsilon, self._episode_rng(episode.number)), env)

        self._record_score(evaluate(PerEpisode(evaluated), self._eval_envs, self._eval_seeds), callback)

    # -- checkpoints -------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """sb3's tensors (networks, optimizers, extra variables), its replay buffer and counters."""
        model = self.model
        return {
            **super().state_dict(),
            "parameters": model.get_parameters(),
            "variables": {name: _attribute(model, name) for name in model._get_torch_save_params()[1]},
            "buffer": checkpoint.buffer_state(model.replay_buffer),
            "counters": {name: getattr(model, name) for name in COUNTERS if hasattr(model, name)},
            "action_space_rng": checkpoint.generator_state(model.action_space.np_random),  # random actions
            "episode": self._episode.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        model = self.model
        model.set_parameters(state["parameters"], exact_match=True, device="cpu")
        for name, value in state["variables"].items():
            _attribute(model, name).data.copy_(value)
        checkpoint.set_buffer_state(model.replay_buffer, state["buffer"])
        for name, value in state["counters"].items():
            setattr(model, name, value)
        if "episode" not in state:  # an older checkpoint kept no episode: it resumes with a fresh one, as then
            model.env.seed(self.seed * 1_000_003 + model.num_timesteps)
            return
        checkpoint.set_generator_state(model.action_space.np_random, state["action_space_rng"])
        self._episode.load_state_dict(state["episode"])

    def _play_episode_again(self) -> None:
        """The checkpoint's episode played again to where it was: sb3 goes on from its last observation."""
        model, vector_env = self.model, self.model.env
        observation, _ = self._episode.replay(vector_env.envs[0])
        vector_env._save_obs(0, observation)
        model._last_obs = vector_env._obs_from_buf()
        model._last_episode_starts = np.array([not self._episode.actions])


class _EvaluationPolicy:
    """The greedy policy, or with ``epsilon`` that often a random action from ``rng`` (one per episode); the
    greedy actions of many worlds in one ``predict`` call."""

    def __init__(self, learner: FlatLearner, epsilon: float, rng: np.random.Generator) -> None:
        self.learner, self.epsilon, self.rng = learner, epsilon, rng
        self.batch_key = (id(learner), epsilon)

    def __call__(self, observation: Any) -> Any:
        return self.choose_many([Choice(self, observation, None)])[0]

    def choose_many(self, choices: Sequence[Choice]) -> list[Any]:
        learner, space = self.learner, self.learner.env.action_space
        actions: list[Any] = [None] * len(choices)
        for row, choice in enumerate(choices):  # each episode draws from its own generator, in its own order
            rng = choice.policy.rng
            if self.epsilon and rng.random() < self.epsilon:
                actions[row] = int(rng.integers(space.n)) if learner._discrete else rng.uniform(space.low, space.high)
        greedy = [row for row, action in enumerate(actions) if action is None]
        if greedy:
            observations = [choices[row].observation for row in greedy]
            if isinstance(observations[0], dict):
                batch: Any = {key: np.stack([o[key] for o in observations]) for key in observations[0]}
            else:
                batch = np.stack(observations)
            for row, action in zip(greedy, learner.model.predict(batch, deterministic=True)[0], strict=True):
                actions[row] = int(action) if learner._discrete else action
        return actions


class _Evaluations(BaseCallback):
    """sb3's hook after every environment step: evaluate when the next evaluation is due.

    The learner's callback (which may checkpoint) hears of an evaluation at the start of the next rollout, once
    sb3 has stored the step's transition and learned from the rollout: there, its state is whole.
    """

    def __init__(self, learner: FlatLearner, callback: Callback | None) -> None:
        super().__init__()
        self.learner, self.user_callback = learner, callback
        self.unreported: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        learner = self.learner
        if self.model.num_timesteps >= learner._next_eval:
            learner._next_eval += learner.config["eval_every"]
            learner._evaluate(None)
            self.unreported.append(learner.curve[-1])
        return True

    def _on_rollout_start(self) -> None:
        self.report()

    def report(self) -> None:
        """The evaluations since the last report, to the learner's callback."""
        points, self.unreported = self.unreported, []
        if self.user_callback is not None:
            for point in points:
                self.user_callback(self.learner, point)


class _Logged(gym.Wrapper):
    """The training env, its episode in progress kept in ``log`` (how it was reset, the actions since)."""

    def __init__(self, env: gym.Env, log: checkpoint.EpisodeLog) -> None:
        super().__init__(env)
        self.log = log

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        if options is not None:
            raise ValueError("flat-dqn's training env is reset without options")
        generator = self.env.unwrapped.np_random.bit_generator.state if seed is None else None
        self.log.start(seed, generator)
        return self.env.reset(seed=seed)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        self.log.add(action.copy() if isinstance(action, np.ndarray) else action)
        return self.env.step(action)


def _attribute(model: BaseAlgorithm, dotted: str) -> Any:
    value: Any = model
    for part in dotted.split("."):
        value = getattr(value, part)
    return value
