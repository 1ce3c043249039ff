"""ours and ovi on a multi-agent task: every agent chooses among its world's per-agent option templates, one SMDP
DQN shared by all of them (each agent's one-hot after its observation, so the network can play each player's part).

The task's PettingZoo parallel env is wrapped in
:class:`~ot_bench.agent_options.AgentOptionsWrapper` with the templates the
config names (``templates = "module:NAME"``, a sequence of
:class:`~ot_bench.agent_options.AgentTemplate`): each agent's option runs to its
own end, and each of its transitions goes to the shared memory with its own
duration.  As for the team, the two differ in how a transition is discounted:
``ours`` (top-down, templates standing in for what is not learned yet) by the
task's per-decision discount (football gives a discount per level and no
horizon, so ``gamma ** d`` is ``gamma``), ``ovi`` (bottom-up, over options
taken as they are) by the exact ``gamma ** duration``.  Each agent chooses only
among the templates whose precondition holds.  ``learn_every`` counts agent
steps (every agent's primitive steps).

Every ``eval_every`` steps the greedy choice of templates plays the evaluation
seeds on the task's Gymnasium env, with primitive actions
(:class:`~ot_bench.agent_options.AgentOptionsPolicy`, :func:`ot_bench.evaluation.evaluate`).
A checkpoint holds the network, its memory, the generators, the counters and
the training episode in progress (its seed, the choices made, the options
running: :class:`~ot_bench.baselines.checkpoint.EpisodeLog`); a resumed run
plays that episode again to where it was, and goes on as the uninterrupted run.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pettingzoo
from gymnasium import spaces

from ot_bench import plugins
from ot_bench.agent_options import AgentOptionsPolicy, AgentOptionsWrapper, AgentTemplate
from ot_bench.evaluation import PerEpisode, evaluate
from ot_bench.registry import resolve

from . import checkpoint
from .learner import Callback, SinglePolicyLearner, default_config
from .smdp_dqn import SMDPDQN, DQNConfig


def several_agents(task: str) -> bool:
    """Whether ``task`` (``"world/task"``) is one of several agents."""
    world, root = resolve(task)
    return world.agents_of(root) > 1


class AgentOptionsLearner(SinglePolicyLearner):
    """One SMDP DQN shared by every agent of a multi-agent task, over the world's per-agent templates."""

    families = ("agents",)
    multi_agent = True
    top_down = True

    def __init__(self, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> None:
        super().__init__(task, config, seed)
        parallel_id = self.world.pettingzoo_id_of(self.root)
        if parallel_id is None:
            raise ValueError(
                f"{self.name} plays a task's PettingZoo parallel env; {task} has none (World.pettingzoo_id)"
            )
        templates = plugins.load(self.config["templates"])
        if not templates or not all(isinstance(t, AgentTemplate) for t in templates):
            raise ValueError(f"templates = {self.config['templates']!r} names no sequence of AgentTemplate")
        self.templates: tuple[AgentTemplate, ...] = tuple(templates)
        self.gamma = self.world.hierarchy(self.root).levels[0][0].gamma
        self.env = AgentOptionsWrapper(pettingzoo.make("parallel", parallel_id), self.templates, self.gamma)
        self.agents = list(self.env.possible_agents)
        self.identities = np.eye(len(self.agents), dtype=np.float32)
        single = self.env.observation_space(self.agents[0])
        if not isinstance(single, spaces.Box):
            raise ValueError(f"{self.name} needs vector observations per agent; {task} has {single}")
        inputs = spaces.Box(-np.inf, np.inf, (int(np.prod(single.shape)) + len(self.agents),), np.float32)
        dqn = {key: self.config[key] for key in DQNConfig.__dataclass_fields__ if key in self.config}
        self.dqn = SMDPDQN(inputs, len(self.templates), DQNConfig.from_dict(dqn), seed)
        self.rng = np.random.default_rng(seed)  # training episodes' seeds and exploration
        self._episode = checkpoint.EpisodeLog()  # the training episode in progress, for a checkpoint taken in it
        self._started: dict[str, tuple[np.ndarray, int]] = {}  # agent -> (its input, the option it runs)
        self._eval_envs: list[gym.Env] = []

    @classmethod
    def check_task(cls, task: str) -> None:
        super().check_task(task)
        default_config(cls.families, resolve(task)[0].name, cls.name)  # its world has defaults for it

    def _input(self, agent: str, observation: Any) -> np.ndarray:
        row = np.asarray(observation, dtype=np.float32).ravel()
        return np.concatenate([row, self.identities[self.agents.index(agent)]])

    def _greedy(self, agents: list[str], observations: list[Any], masks: list[Any]) -> list[int]:
        inputs = [self._input(a, o) for a, o in zip(agents, observations, strict=True)]
        return self.dqn.greedy_many(inputs, [np.asarray(mask, dtype=bool) for mask in masks])

    def act(self, observation: Any) -> Any:
        raise TypeError(f"{self.name} plays through policy(env): each agent's running option is the episode's")

    def policy(self, env: gym.Env) -> AgentOptionsPolicy:
        """The greedy choice of templates, played with primitive actions on ``env`` (the task's Gymnasium env)."""
        return AgentOptionsPolicy(env.unwrapped, self.templates, self._greedy)

    def learn(self, budget: int, callback: Callback | None = None) -> AgentOptionsLearner:
        """Episodes of the task, each agent's transitions stored as its options end, until ``budget`` steps."""
        env, dqn, log = self.env, self.dqn, self._episode
        while self.env_steps < budget:
            if log.running:  # resumed from a checkpoint taken in this episode: play it again to where it was
                observations, infos = log.replay(env)
            else:
                log.start(int(self.rng.integers(2**31)))
                observations, infos = env.reset(seed=log.seed)
                self._started = {}
            started = self._started
            before = env.elapsed_steps
            while env.agents:
                deciding = [agent for agent in env.agents if infos[agent]["deciding"]]
                inputs = [self._input(agent, observations[agent]) for agent in deciding]
                masks = [infos[agent]["action_mask"].astype(bool) for agent in deciding]
                choices = dqn.choose_many(inputs, masks, dqn.epsilon, [self.rng] * len(deciding))
                started.update(zip(deciding, zip(inputs, choices, strict=True), strict=True))
                log.add(dict(zip(deciding, choices, strict=True)))
                observations, rewards, terminations, truncations, infos = env.step(log.actions[-1])
                for agent, info in infos.items():
                    if not info["deciding"]:
                        continue
                    inputs_before, option = started.pop(agent)
                    discount = self.gamma if self.top_down else info["discount"]
                    dqn.observe(
                        inputs_before, option, rewards[agent], self._input(agent, observations[agent]),
                        bool(terminations[agent]), discount, info["duration"], bool(truncations[agent]),
                        info["action_mask"].astype(bool),
                    )  # fmt: skip
                self.env_steps += env.elapsed_steps - before
                before = env.elapsed_steps
                if self.env_steps >= self._next_eval:
                    self._next_eval += self.config["eval_every"]
                    self._evaluate(callback)
            dqn.end_episode()
            self.episodes += 1
            log.end()
        return self

    def _evaluate(self, callback: Callback | None) -> None:
        if not self._eval_envs:
            self._eval_envs = list(self.world.make_many(self.root, self.config["eval_envs"]))
        agent = PerEpisode(lambda episode, env: self.policy(env))
        self._record_score(evaluate(agent, self._eval_envs, self._eval_seeds), callback)

    def state_dict(self) -> dict[str, Any]:
        return {
            **super().state_dict(), "dqn": self.dqn.state_dict(), "rng": checkpoint.generator_state(self.rng),
            "episode": self._episode.state_dict(),
            "started": {agent: [inputs, option] for agent, (inputs, option) in self._started.items()},
        }  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.dqn.load_state_dict(state["dqn"])
        checkpoint.set_generator_state(self.rng, state["rng"])
        if "episode" in state:  # an older checkpoint kept no episode: it resumes with a fresh one, as then
            self._episode.load_state_dict(state["episode"])
            self._started = {agent: (inputs, option) for agent, (inputs, option) in state["started"].items()}


class OursAgents(AgentOptionsLearner):
    name = "ours"
    top_down = True


class OviAgents(AgentOptionsLearner):
    name = "ovi"
    top_down = False


class SharedWhereSeveral:
    """A learner class that, on a task of several agents, is its per-agent form ``per_agent`` instead (ours and ovi:
    :class:`OursAgents`, :class:`OviAgents`); the mixin goes before the learner's base."""

    per_agent: type[AgentOptionsLearner]

    def __new__(cls, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> Any:
        return cls.per_agent(task, config, seed) if several_agents(task) else super().__new__(cls)

    @classmethod
    def learns_agents(cls, several: bool) -> bool:
        return True

    @classmethod
    def check_task(cls, task: str) -> None:
        (cls.per_agent if several_agents(task) else super()).check_task(task)
