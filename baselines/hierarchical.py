"""Learning a task's hierarchy level by level with SMDP DQN, top-down or bottom-up.

Top-down (ours, option templates): level 1 first, every lower level still a
template, then each lower level with the templates of the level below it;
template transitions are discounted by ``gamma ** d``.  Bottom-up
(option-value iteration): the lowest level first with primitive actions,
then each higher level over the options already learned below it (composed
by :func:`ot_bench.compose`), discounted by the exact ``gamma ** duration``.
Either way a level is learned once its success on the evaluation seeds (or
over its last training episodes, ``promote_on``) reaches ``promote_at``, or
after ``level_steps`` of its own where the world fixes them; the final agent
is the composition of every level's policy and acts with primitive actions
only, and (``refine``) while it falls short of ``promote_at`` the levels keep
learning in turn.  Each level chooses only among the options whose precondition holds
(``mask_unavailable``: the options framework's initiation sets).  Episodes and
steps are counted over all levels, as the seed's Table 6 does.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from ot_bench.evaluation import Score, evaluate
from ot_bench.hierarchy import Node
from ot_bench.io import atomic_directory, write_json
from ot_bench.wrappers import OptionPolicy, OptionTemplateWrapper, compose

from .learner import (
    Callback,
    Learner,
    buffer_state,
    jsonable,
    set_buffer_state,
    set_global_rng_state,
)  # fmt: skip
from .smdp_dqn import SMDPDQN, DQNConfig

CURVE_COLUMNS = (
    "env_steps", "episodes", "level", "task", "success", "mean_return", "train_success",
    "composed_success", "composed_return",
)  # fmt: skip

# What promotes a level: the greedy evaluation's success, or the recent training episodes' (the seed's curves).
PROMOTE_ON = ("evaluation", "training")


class HierarchicalLearner(Learner):
    """The shared machinery of ``ours``, ``ovi`` and ``her``; subclasses set ``name``, ``top_down``, ``hindsight``."""

    name = "hierarchical"
    families = ("hierarchical",)
    top_down = True
    hindsight = False  # relabel goals in each level's memory (goal-conditioned worlds)
    curve_columns = CURVE_COLUMNS

    def __init__(self, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> None:
        super().__init__(task, config, seed)
        if self.config["promote_on"] not in PROMOTE_ON:
            raise ValueError(f"unknown promote_on {self.config['promote_on']!r}; valid: {', '.join(PROMOTE_ON)}")
        for pattern, values in self.config["nodes"].items():
            unknown = sorted(set(values) - set(self.config) - {"nodes", "env"})
            if unknown:
                raise ValueError(f"unknown settings {unknown} in [nodes.{pattern!r}]; valid: {sorted(self.config)}")
        self.hierarchy = self.world.hierarchy(self.root)
        levels = list(enumerate(self.hierarchy.levels, start=1))
        self.order = [(number, node) for number, nodes in (levels if self.top_down else levels[::-1]) for node in nodes]
        self.agents: dict[str, SMDPDQN] = {}
        self.learned: list[str] = []
        self.refining = 0  # the node that learns next once every node is learned (see learn)
        self._envs: dict[str, OptionTemplateWrapper] = {}
        self._root_env: gym.Env | None = None  # the raw env the composed agent is scored on, made once

    def node_config(self, node: Node) -> dict[str, Any]:
        """The settings for learning ``node``: the config file's, then the world's for the node (the seed's
        tables, e.g. football's Table 10), then the ``[nodes."PATTERN"]`` tables that match it in file order,
        then what the user set."""
        config = {**self.config, **self.world.node_hyperparameters(node.task)}
        for pattern, values in self.config["nodes"].items():
            if fnmatch.fnmatchcase(node.task, pattern):
                config.update(values)
        config.update({key: value for key, value in self.overrides.items() if key != "nodes"})
        return config

    # -- learning ---------------------------------------------------------------------------

    def learn(self, budget: int, callback: Callback | None = None) -> HierarchicalLearner:
        """Learn until the composed agent is solved or ``budget`` environment steps are spent (over all levels).

        The levels are learned in order; once all are, with ``refine``, while the
        composed agent's success is short of ``promote_at``, they keep learning in
        turn, one evaluation interval each (the errors of levels that each pass
        compound).
        """
        for index, (level, node) in enumerate(self.order):
            if node.task not in self.learned and self.env_steps < budget:
                self._learn_node(index, level, node, budget, callback)
        refining = self.config["refine"] and len(self.learned) == len(self.order)
        while refining and self.env_steps < budget and not self.solved:
            index = self.refining
            self.refining = (index + 1) % len(self.order)
            self._learn_node(index, *self.order[index], budget, callback, refine=True)
        return self

    @property
    def solved(self) -> bool:
        """The composed agent's last evaluation reached ``promote_at``."""
        last = self.curve[-1]["composed_success"] if self.curve else ""
        return last != "" and float(last) >= self.config["promote_at"]

    def _learn_node(
        self, index: int, level: int, node: Node, budget: int, callback: Callback | None, refine: bool = False
    ) -> None:
        """Episodes on the node's SMDP until it is promoted, its ``level_steps`` are spent, or the budget is;
        with ``refine``, until the next evaluation."""
        env = self._node_env(level, node, "train")
        agent = self.agents.get(node.task) or self._new_agent(index, level, node, env)
        self.agents[node.task] = agent
        level_steps = self.node_config(node)["level_steps"]
        while self.env_steps < budget:
            observation, _ = env.reset(seed=self._level_seed(index) if agent.episodes == 0 else None)
            mask, done = self._mask(env), False
            while not done:
                action = agent.act(observation, mask)
                next_observation, reward, terminated, truncated, info = env.step(action)
                # A goal-conditioned world never terminates: reaching the goal ends the episode.
                terminated = terminated or bool(info.get("is_success"))
                done = terminated or truncated
                mask = None if done else self._mask(env)
                discount, duration = self._discount(node, action >= env.n_templates, info), info["duration"]
                agent.observe(
                    observation, action, reward, next_observation, terminated, discount, duration, truncated, mask
                )
                self.env_steps += duration
                observation = next_observation
            agent.end_episode(bool(info.get("is_success")))
            self.episodes += 1
            spent = level_steps and agent.steps >= level_steps and node.task not in self.learned
            if self.env_steps >= self._next_eval or spent:
                self._next_eval = (self.env_steps // self.config["eval_every"] + 1) * self.config["eval_every"]
                if self._evaluate(level, node, callback) or refine:
                    return

    def _mask(self, env: OptionTemplateWrapper) -> np.ndarray | None:
        """The options that can start now (the options framework's initiation sets), where the config masks."""
        return env.action_mask() if self.config["mask_unavailable"] else None

    def _discount(self, node: Node, primitive: bool, info: dict[str, Any]) -> float:
        """A primitive step: ``primitive_gamma`` (where the config sets one; else the world's gamma).

        A template top-down: the wrapper's ``gamma ** d`` (seed A.2.3, the world's gamma);
        a learned option bottom-up: the exact ``primitive_gamma ** duration``.  Where a world
        gives discounts per decision (no horizon: stacking, football) both learners discount
        a decision by the level's ``gamma``, as the seed's baselines do.
        """
        gamma = self.config.get("primitive_gamma", node.gamma)
        if primitive:
            return gamma
        if self.top_down or node.horizon is None:
            return info["discount"]
        return gamma ** info["duration"]

    def _level_seed(self, index: int) -> int:
        """Seeds a level's agent and its first training world: distinct per level, below EVALUATION_SEEDS."""
        return self.seed * 1_000 + index

    def _new_agent(self, index: int, level: int, node: Node, env: gym.Env) -> SMDPDQN:
        config = self.node_config(node)
        dqn = DQNConfig.from_dict({key: config[key] for key in DQNConfig.__dataclass_fields__})
        view = self.world.level_view(self.root, level)
        hindsight = (env, config["hindsight_arguments"]) if self.hindsight else None
        return SMDPDQN(env.observation_space, env.action_space.n, dqn, self._level_seed(index), view, hindsight)

    def _node_env(self, level: int, node: Node, purpose: str) -> OptionTemplateWrapper:
        """The node's SMDP; bottom-up, the templates give way to the options already learned below."""
        key = f"{purpose}/{node.task}"
        if key not in self._envs:
            env = OptionTemplateWrapper(self._make_env(node.task), self.task, level)
            if not self.top_down:  # fixed controllers (stacking's motions) are no task of the hierarchy: they stay
                policies = self.level_policies(env.env)
                for subtask in set(node.subtasks) & set(self.hierarchy.tasks):
                    env.replace(subtask, compose(self.task, policies, env.env, node=subtask))
            self._envs[key] = env
        return self._envs[key]

    def _make_env(self, task: str) -> gym.Env:
        """Every level on the task env's default observation, so the levels compose on one env (level views)."""
        return gym.make(self.world.env_id(task), **self.config["env"])

    def _policy(self, task: str, world: Any, rng: np.random.Generator | None = None) -> Callable[[Any], int]:
        """A node's policy on ``world``: greedy (with ``rng``: as evaluated, see :meth:`_evaluation_policy`),
        choosing only among the options that can start there where the config masks."""
        agent, node = self.agents[task], self.hierarchy.node(task)
        templates = [self.world.template(subtask) for subtask in node.subtasks]
        primitives = [True] * (agent.n_actions - len(templates))

        def mask() -> list[bool] | None:
            return [t.precondition(world) for t in templates] + primitives if self.config["mask_unavailable"] else None

        if rng is not None:
            return self._evaluation_policy(agent, mask, rng)
        return lambda observation: agent.greedy(observation, mask())

    def _evaluation_policy(self, agent: SMDPDQN, mask: Callable[[], Any], rng: np.random.Generator) -> Callable:
        """Greedy, or with ``eval_epsilon`` > 0 that often a random allowed action (DQN's evaluation protocol)."""
        epsilon = self.config["eval_epsilon"]
        return lambda observation: agent.choose(observation, mask(), epsilon, rng)

    def _evaluate(self, level: int, node: Node, callback: Callback | None) -> bool:
        """Record a curve point; True when the node is learned: promoted, or its ``level_steps`` spent."""
        agent, env = self.agents[node.task], self._node_env(level, node, "eval")
        policy = self._evaluation_policy(agent, lambda: self._mask(env), self._evaluation_rng())
        score = evaluate(policy, env, self._eval_seeds)
        level_steps = self.node_config(node)["level_steps"]
        measured = score.success_rate if self.config["promote_on"] == "evaluation" else agent.training_success
        finished = agent.steps >= level_steps if level_steps else measured >= self.config["promote_at"]
        if finished and node.task not in self.learned:
            self.learned.append(node.task)
        composed = self._composed_score() if len(self.learned) == len(self.order) else None
        point = {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "level": level,
            "task": node.task,
            "success": score.success_rate,
            "mean_return": score.mean_return,
            "train_success": agent.training_success,
            "composed_success": "" if composed is None else composed.success_rate,
            "composed_return": "" if composed is None else composed.mean_return,
        }
        self._record(point, callback)
        return finished

    def _composed_score(self) -> Score:
        # Every episode is reset with an evaluation seed, so one env serves every evaluation.
        raw = self._root_env = self._root_env or self._make_env(self.hierarchy.root)
        return evaluate(self.policy(raw, evaluation=True).act, raw, self._eval_seeds)

    # -- acting ------------------------------------------------------------------------------

    def policy(self, env: gym.Env, evaluation: bool = False) -> OptionPolicy:
        """The composed agent acting on ``env`` (the root task's raw env), with ``act`` and ``predict``;
        with ``evaluation``, every level acts as the protocol evaluates it (see :meth:`level_policies`)."""
        return OptionPolicy(compose(self.task, self.level_policies(env, evaluation), env), env)

    def level_policies(self, env: gym.Env, evaluation: bool = False) -> dict[str, Callable[[Any], int]]:
        """Each learned level's policy over its node's actions (templates, then primitives) on ``env``'s
        world: greedy, or with ``evaluation`` as the protocol evaluates it (epsilon-greedy with
        ``eval_epsilon``, all levels drawing from one generator seeded for the evaluation)."""
        rng = self._evaluation_rng() if evaluation else None
        return {task: self._policy(task, env.unwrapped, rng) for task in self.agents}

    # -- saving ------------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Everything resuming needs, as JSON, numpy arrays and tensors (nothing pickled)."""
        with atomic_directory(Path(path)) as folder:
            agents = {}
            for i, (task, agent) in enumerate(self.agents.items()):
                torch.save(
                    {
                        "q": agent.q.state_dict(),
                        "target": agent.target.state_dict(),
                        "optimizer": agent.optimizer.state_dict(),
                    },
                    folder / f"agent{i}.pt",
                )
                arrays, scalars = buffer_state(agent.memory)
                np.savez(folder / f"memory{i}.npz", **arrays)
                agents[task] = {
                    "file": i, "episodes": agent.episodes, "steps": agent.steps,
                    "steps_since_learning": agent.steps_since_learning, "steps_since_target": agent.steps_since_target,
                    "recent": list(agent.recent),
                    "memory": scalars, "rng": agent.rng.bit_generator.state,
                }  # fmt: skip
            envs = {key: jsonable(env.unwrapped.np_random.bit_generator.state) for key, env in self._envs.items()}
            write_json(
                folder / "learner.json",
                {
                    **self._state(),
                    "learned": self.learned,
                    "refining": self.refining,
                    "agents": jsonable(agents),
                    "envs": envs,
                },
            )
            torch.save({"torch_rng": torch.get_rng_state()}, folder / "torch_rng.pt")

    @classmethod
    def load(cls, path: str | Path) -> HierarchicalLearner:
        path = Path(path)
        learner, state = cls._restored(path)
        learner.learned, learner.refining = state["learned"], state["refining"]
        for index, (level, node) in enumerate(learner.order):
            saved = state["agents"].get(node.task)
            if saved is None:
                continue
            env = learner._node_env(level, node, "train")
            agent = learner._new_agent(index, level, node, env)
            tensors = torch.load(path / f"agent{saved['file']}.pt", weights_only=True)
            agent.q.load_state_dict(tensors["q"])
            agent.target.load_state_dict(tensors["target"])
            agent.optimizer.load_state_dict(tensors["optimizer"])
            with np.load(path / f"memory{saved['file']}.npz", allow_pickle=False) as memory:
                set_buffer_state(agent.memory, memory, saved["memory"])
            agent.episodes, agent.steps = saved["episodes"], saved["steps"]
            agent.steps_since_learning = saved["steps_since_learning"]
            agent.steps_since_target = saved["steps_since_target"]
            agent.recent.extend(saved["recent"])
            agent.rng.bit_generator.state = saved["rng"]
            learner.agents[node.task] = agent
        for key, rng_state in state["envs"].items():
            purpose, task = key.split("/", 1)
            level, node = next((lv, n) for lv, n in learner.order if n.task == task)
            learner._node_env(level, node, purpose).unwrapped.np_random.bit_generator.state = rng_state
        set_global_rng_state(state["numpy_rng"])
        torch.set_rng_state(torch.load(path / "torch_rng.pt", weights_only=True)["torch_rng"])
        return learner

    def metrics(self) -> dict[str, Any]:
        """The run's final figures: steps and episodes over all levels, the composed agent's success and return."""
        last = self.curve[-1] if self.curve else {"composed_success": "", "composed_return": ""}
        final = None if last["composed_success"] == "" else float(last["composed_success"])
        return {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "levels_learned": len(self.learned),
            "levels": len(self.order),
            "final_success": final,
            "final_return": None if last["composed_return"] == "" else float(last["composed_return"]),
            "solved": self.solved,
        }
