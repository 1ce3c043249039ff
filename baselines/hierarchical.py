"""Learning a task's hierarchy level by level with SMDP DQN, top-down or bottom-up.

Top-down (ours, option templates): level 1 first, every lower level still a
template, then each lower level with the templates of the level below it;
template transitions are discounted by ``gamma ** d``.  Bottom-up
(option-value iteration): the lowest level first with primitive actions,
then each higher level over the options already learned below it (composed
by :func:`ot_bench.compose`), discounted by the exact ``gamma ** duration``.
Either way a level is learned once its greedy success on the evaluation seeds
reaches ``promote_at``; the final agent is the composition of every level's
policy and acts with primitive actions only.  Episodes and steps are counted
over all levels, as the seed's Table 6 does.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from ot_bench.data import load_toml
from ot_bench.evaluation import EVALUATION_SEEDS, evaluate
from ot_bench.hierarchy import Node
from ot_bench.io import atomic_directory, write_json
from ot_bench.registry import resolve
from ot_bench.wrappers import OptionPolicy, OptionTemplateWrapper, compose

from .smdp_dqn import SMDPDQN, DQNConfig

CONFIGS = Path(__file__).with_name("configs")
CURVE_COLUMNS = (
    "env_steps", "episodes", "level", "task", "success", "mean_return", "composed_success", "composed_return",
)  # fmt: skip
MEMORY_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "discounts")
Callback = Callable[["HierarchicalLearner", dict[str, Any]], None]


def default_config(world: str) -> dict[str, Any]:
    file = CONFIGS / f"{world}.toml"
    if not file.exists():
        raise ValueError(f"no SMDP DQN hyperparameters for world {world!r} (looked for {file})")
    return load_toml(file)


class HierarchicalLearner:
    """The shared machinery of ``ours`` and ``ovi``; subclasses set ``name`` and ``top_down``."""

    name = "hierarchical"
    top_down = True
    curve_columns = CURVE_COLUMNS

    def __init__(self, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> None:
        self.task, self.seed = task, seed
        self.world, root = resolve(task)
        self.hierarchy = self.world.hierarchy(root)
        defaults = default_config(self.world.name)
        unknown = sorted(set(config or {}) - set(defaults))
        if unknown:
            raise ValueError(f"unknown settings {unknown} for {self.name}; valid settings: {sorted(defaults)}")
        self.config = {**defaults, **(config or {})}
        levels = list(enumerate(self.hierarchy.levels, start=1))
        self.order = [(number, node) for number, nodes in (levels if self.top_down else levels[::-1]) for node in nodes]
        self.agents: dict[str, SMDPDQN] = {}
        self.learned: list[str] = []
        self.env_steps = self.episodes = 0
        self.curve: list[dict[str, Any]] = []
        self._envs: dict[str, OptionTemplateWrapper] = {}
        self._eval_seeds = EVALUATION_SEEDS[: self.config["eval_episodes"]]
        self._next_eval = self.config["eval_every"]
        np.random.seed(seed)  # stable-baselines3's replay buffer samples from numpy's global generator
        torch.manual_seed(seed)

    # -- learning ---------------------------------------------------------------------------

    def learn(self, budget: int, callback: Callback | None = None) -> HierarchicalLearner:
        """Learn until every level is learned or ``budget`` environment steps are spent (over all levels)."""
        for index, (level, node) in enumerate(self.order):
            if node.task not in self.learned and self.env_steps < budget:
                self._learn_node(index, level, node, budget, callback)
        return self

    def _learn_node(self, index: int, level: int, node: Node, budget: int, callback: Callback | None) -> None:
        env = self._node_env(level, node, "train")
        agent = self.agents.get(node.task) or self._new_agent(index, node, env)
        self.agents[node.task] = agent
        while self.env_steps < budget:
            observation, _ = env.reset(seed=self._level_seed(index) if agent.episodes == 0 else None)
            done = False
            while not done:
                action = agent.act(observation)
                next_observation, reward, terminated, truncated, info = env.step(action)
                duration = info["duration"]
                discount = info["discount"] if self.top_down else node.gamma**duration
                agent.observe(observation, action, reward, next_observation, terminated, discount, duration)
                self.env_steps += duration
                observation, done = next_observation, terminated or truncated
            agent.end_episode()
            self.episodes += 1
            if self.env_steps >= self._next_eval:
                self._next_eval += self.config["eval_every"]
                if self._evaluate(level, node, callback) >= self.config["promote_at"]:
                    return

    def _level_seed(self, index: int) -> int:
        """Seeds a level's agent and its first training world: distinct per level, below EVALUATION_SEEDS."""
        return self.seed * 1_000 + index

    def _new_agent(self, index: int, node: Node, env: gym.Env) -> SMDPDQN:
        dqn = DQNConfig.from_dict({key: self.config[key] for key in DQNConfig.__dataclass_fields__})
        return SMDPDQN(env.observation_space, env.action_space.n, dqn, seed=self._level_seed(index))

    def _node_env(self, level: int, node: Node, purpose: str) -> OptionTemplateWrapper:
        """The node's SMDP; bottom-up, the templates give way to the options already learned below."""
        key = f"{purpose}/{node.task}"
        if key not in self._envs:
            env = OptionTemplateWrapper(self._make_env(node.task), self.task, level)
            if not self.top_down:
                for subtask in node.subtasks:
                    env.replace(subtask, self._composed(subtask, env.env))
            self._envs[key] = env
        return self._envs[key]

    def _make_env(self, task: str) -> gym.Env:
        return gym.make(self.world.env_id(task), **self.config["env"])

    def _composed(self, task: str, env: gym.Env) -> Any:
        return compose(f"{self.world.name}/{task}", {t: a.greedy for t, a in self.agents.items()}, env)

    def _evaluate(self, level: int, node: Node, callback: Callback | None) -> float:
        score = evaluate(self.agents[node.task].greedy, self._node_env(level, node, "eval"), self._eval_seeds)
        if score.success_rate >= self.config["promote_at"] and node.task not in self.learned:
            self.learned.append(node.task)
        composed = self._composed_score() if len(self.learned) == len(self.order) else None
        point = {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "level": level,
            "task": node.task,
            "success": score.success_rate,
            "mean_return": score.mean_return,
            "composed_success": "" if composed is None else composed.success_rate,
            "composed_return": "" if composed is None else composed.mean_return,
        }
        self.curve.append(point)
        if callback is not None:
            callback(self, point)
        return score.success_rate

    def _composed_score(self) -> Any:
        raw = self._make_env(self.hierarchy.root)
        agent = OptionPolicy(self._composed(self.hierarchy.root, raw), raw)
        return evaluate(agent.act, raw, self._eval_seeds)

    # -- acting ------------------------------------------------------------------------------

    def policy(self, env: gym.Env) -> OptionPolicy:
        """The composed agent acting on ``env`` (the root task's raw env), with ``act`` and ``predict``."""
        return OptionPolicy(self._composed(self.hierarchy.root, env), env)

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
                memory = agent.memory
                np.savez(folder / f"memory{i}.npz", **{name: getattr(memory, name) for name in MEMORY_FIELDS})
                agents[task] = {
                    "file": i, "episodes": agent.episodes, "steps_since_learning": agent.steps_since_learning,
                    "steps_since_target": agent.steps_since_target,
                    "memory_pos": memory.pos, "memory_full": memory.full, "rng": agent.rng.bit_generator.state,
                }  # fmt: skip
            envs = {key: _jsonable(env.unwrapped.np_random.bit_generator.state) for key, env in self._envs.items()}
            global_rng = np.random.get_state()
            write_json(
                folder / "learner.json",
                {
                    "learner": self.name, "task": self.task, "seed": self.seed, "config": self.config,
                    "learned": self.learned, "env_steps": self.env_steps, "episodes": self.episodes,
                    "next_eval": self._next_eval, "curve": self.curve, "agents": _jsonable(agents), "envs": envs,
                    "numpy_rng": [global_rng[0], global_rng[1].tolist(), *global_rng[2:]],
                },
            )  # fmt: skip
            torch.save({"torch_rng": torch.get_rng_state()}, folder / "torch_rng.pt")

    @classmethod
    def load(cls, path: str | Path) -> HierarchicalLearner:
        path = Path(path)
        state = json.loads((path / "learner.json").read_text())
        if state["learner"] != cls.name:
            raise ValueError(f"{path} holds a {state['learner']!r} learner, not {cls.name!r}")
        learner = cls(state["task"], state["config"], state["seed"])
        learner.learned, learner.curve = state["learned"], state["curve"]
        learner.env_steps, learner.episodes, learner._next_eval = (
            state["env_steps"],
            state["episodes"],
            state["next_eval"],
        )
        for index, (level, node) in enumerate(learner.order):
            saved = state["agents"].get(node.task)
            if saved is None:
                continue
            env = learner._node_env(level, node, "train")
            agent = learner._new_agent(index, node, env)
            tensors = torch.load(path / f"agent{saved['file']}.pt", weights_only=True)
            agent.q.load_state_dict(tensors["q"])
            agent.target.load_state_dict(tensors["target"])
            agent.optimizer.load_state_dict(tensors["optimizer"])
            with np.load(path / f"memory{saved['file']}.npz", allow_pickle=False) as memory:
                for name in MEMORY_FIELDS:
                    getattr(agent.memory, name)[:] = memory[name]
            agent.memory.pos, agent.memory.full = saved["memory_pos"], saved["memory_full"]
            agent.episodes, agent.steps_since_learning = saved["episodes"], saved["steps_since_learning"]
            agent.steps_since_target = saved["steps_since_target"]
            agent.rng.bit_generator.state = saved["rng"]
            learner.agents[node.task] = agent
        for key, rng_state in state["envs"].items():
            purpose, task = key.split("/", 1)
            level, node = next((lv, n) for lv, n in learner.order if n.task == task)
            learner._node_env(level, node, purpose).unwrapped.np_random.bit_generator.state = rng_state
        name, keys, pos, has_gauss, cached = state["numpy_rng"]
        np.random.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))
        torch.set_rng_state(torch.load(path / "torch_rng.pt", weights_only=True)["torch_rng"])
        return learner

    def metrics(self) -> dict[str, Any]:
        """The run's final figures: steps and episodes over all levels, the composed agent's success."""
        composed = self.curve[-1]["composed_success"] if self.curve else ""
        final = None if composed == "" else float(composed)
        return {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "levels_learned": len(self.learned),
            "levels": len(self.order),
            "final_success": final,
            "solved": final is not None and final >= self.config["promote_at"],
        }


def _jsonable(value: Any) -> Any:
    """numpy integers inside generator states and the like, as plain JSON values."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
