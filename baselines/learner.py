"""What every reference learner shares: its hyperparameters as data, the evaluation schedule, the curve.

A learner is built from a task id, a config (overrides of the defaults in
``configs/<family>/<world>.toml``; a world without such a file is one the
learner does not apply to) and a seed.  It has stable-baselines3's shape:
``learn(budget, callback)``, ``predict(observation)`` (through ``policy(env)``),
``save(path)`` and the class method ``load(path)``, written once here over
each learner's ``state_dict()`` / ``load_state_dict()`` (:mod:`.checkpoint`:
tensors, arrays and JSON; loading never unpickles objects).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from ot_bench.data import load_toml
from ot_bench.evaluation import EVALUATION_SEEDS, Score
from ot_bench.learners import learner_class, learner_names
from ot_bench.registry import resolve, worlds

from . import checkpoint

CONFIGS = Path(__file__).with_name("configs")
Callback = Callable[["Learner", dict[str, Any]], None]


def default_config(families: tuple[str, ...], world: str, learner: str) -> dict[str, Any]:
    """The hyperparameters of a world from each family's file, later ones adding to earlier ones.

    A family's file is ``configs/<family>/<world>.toml``; a world with none there (another package's) may ship
    the family's table itself (``World.learner_configs``).  A world with neither for some family is one the
    learner does not apply to; the error lists those it does and says how a world ships its own.  A file's
    ``[learners.NAME]`` table holds one learner's own values over the family's (ours' own schedule where
    ovi keeps the paper's, say), in the family's names.
    """
    config: dict[str, Any] = {}
    for family in families:
        file = CONFIGS / family / f"{world}.toml"
        table = load_toml(file) if file.exists() else _world_config(world, family)
        if table is None:
            known = set.intersection(*(_configured(f) for f in families))
            own = any(CONFIGS.glob(f"*/{world}.toml"))  # one of ot-bench's worlds, or another package's
            hint = "" if own else f" (a world ships its own defaults for it as learner_configs={{{family!r}: ...}})"
            where = ", ".join(sorted(known))
            raise ValueError(f"learner {learner!r} does not apply to the {world} world; it learns in: {where}{hint}")
        by_learner = table.pop("learners", {})
        _check_learner_tables(family, world, by_learner)
        for name, values in by_learner.items():
            unknown = sorted(set(values) - set(table))
            if unknown:
                raise ValueError(
                    f"{family}/{world}: unknown settings {unknown} in [learners.{name}]; valid: {sorted(table)}"
                )
        config.update(_deep_merge(table, by_learner.get(learner, {})))
    return config


def _check_learner_tables(family: str, world: str, by_learner: Any) -> None:
    """``[learners.NAME]`` tables name learners of this family (a misspelt name would be ignored silently).

    Only the learners named are imported: a run of one learner imports no other learner's dependencies.
    """
    names = sorted(learner_names())

    def of_family() -> str:  # for the error only: it imports every learner
        return ", ".join(n for n in names if family in _families(n)) or "none"

    if not isinstance(by_learner, dict) or not all(isinstance(values, dict) for values in by_learner.values()):
        raise ValueError(
            f"{family}/{world}: 'learners' must hold one table per learner, [learners.NAME]; NAME one of: {of_family()}"
        )
    for name in by_learner:
        if name not in names or family not in _families(name):
            raise ValueError(
                f"{family}/{world}: [learners.{name}] names no learner of the {family} family; valid: {of_family()}"
            )


def _families(learner: str) -> tuple[str, ...]:
    try:
        return getattr(learner_class(learner), "families", ())
    except ImportError:  # a learner whose optional dependencies are not installed shares no file here
        return ()


def _world_config(world: str, family: str) -> dict[str, Any] | None:
    """The world's own defaults for ``family``, where the world is registered and ships them."""
    found = {w.name: w for w in worlds()}.get(world)
    return None if found is None else found.learner_config(family)


def _configured(family: str) -> set[str]:
    """The worlds with defaults for ``family``: a file here, or their own."""
    files = {f.stem for f in (CONFIGS / family).glob("*.toml")}
    return files | {w.name for w in worlds() if w.learner_config(family) is not None}


def merged(defaults: dict[str, Any], overrides: dict[str, Any], learner: str) -> dict[str, Any]:
    """``defaults`` with ``overrides`` laid over them, tables merged key by key; unknown top-level keys are refused."""
    unknown = sorted(set(overrides) - set(defaults))
    if unknown:
        raise ValueError(f"unknown settings {unknown} for {learner}; valid settings: {sorted(defaults)}")
    return _deep_merge(defaults, overrides)


def _deep_merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    config = dict(base)
    for key, value in overrides.items():
        both_tables = isinstance(value, dict) and isinstance(base.get(key), dict)
        config[key] = _deep_merge(base[key], value) if both_tables else value
    return config


class Learner:
    """The base of the reference learners; subclasses set ``name``, ``families`` and ``curve_columns``."""

    name = "learner"
    families: tuple[str, ...] = ()  # configs/<family>/<world>.toml, in order
    curve_columns: tuple[str, ...] = ()
    multi_agent = False  # learns tasks of several agents (their envs' dicts of observations and actions)

    @classmethod
    def learns_agents(cls, several: bool) -> bool:
        """Whether it learns tasks of several agents (``several``), or of one."""
        return several == cls.multi_agent

    def __init__(self, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> None:
        self.task, self.seed = task, seed
        self.world, self.root = resolve(task)
        self.check_task(task)
        self.overrides = dict(config or {})  # what the user set: it wins over every default
        self.config = merged(default_config(self.families, self.world.name, self.name), self.overrides, self.name)
        self.env_steps = self.episodes = 0
        self.curve: list[dict[str, Any]] = []
        self._eval_seeds = EVALUATION_SEEDS[: self.config["eval_episodes"]]
        self._next_eval = self.config["eval_every"]
        np.random.seed(seed)  # stable-baselines3's replay buffers sample from numpy's global generator
        torch.manual_seed(seed)

    def learn(self, budget: int, callback: Callback | None = None) -> Learner:
        raise NotImplementedError

    def policy(self, env: gym.Env) -> Any:
        """The trained agent acting on ``env`` (the task's raw env): an object with ``act`` and ``predict``."""
        raise NotImplementedError

    def save(self, path: str | Path) -> None:
        """Everything resuming needs (:meth:`state_dict`), as tensors, arrays and JSON; nothing pickled."""
        checkpoint.write(path, self.state_dict())

    @classmethod
    def load(cls, path: str | Path) -> Learner:
        """The learner :meth:`save` wrote into ``path``, ready to go on learning exactly as it would have."""
        state = checkpoint.read(path)
        if state["learner"] != cls.name:
            raise ValueError(f"{path} holds a {state['learner']!r} learner, not {cls.name!r}")
        # Rebuilt from what the user set (so per-node values still win over the file's), on the config it ran with.
        learner = cls(state["task"], state["overrides"], state["seed"])
        learner.load_state_dict(state)
        # Last: building the learner's parts above draws from the global generators.
        checkpoint.set_global_numpy_state(state["numpy_rng"])
        torch.set_rng_state(state["torch_rng"])
        return learner

    def metrics(self) -> dict[str, Any]:
        raise NotImplementedError

    def state_dict(self) -> dict[str, Any]:
        """The learner's whole state: what every learner keeps (here) and its own parts (subclasses add them)."""
        return {
            "learner": self.name, "task": self.task, "seed": self.seed, "config": self.config,
            "overrides": self.overrides, "curve": self.curve, "next_eval": self._next_eval,
            "env_steps": self.env_steps, "episodes": self.episodes,
            "numpy_rng": checkpoint.global_numpy_state(), "torch_rng": torch.get_rng_state(),
        }  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s values (the global generators are restored by :meth:`load`, last)."""
        self.config = state["config"]
        self.curve, self._next_eval = state["curve"], state["next_eval"]
        self.env_steps, self.episodes = state["env_steps"], state["episodes"]

    def recorded_config(self) -> dict[str, Any]:
        """The hyperparameters a run records (``config.json``): fed back as ``--config``, they replay the run."""
        return self.config

    def _episode_rng(self, episode: int) -> np.random.Generator:
        """An evaluation episode's exploration, fixed by the run's seed, the points before and the episode:
        resumable, and the same however many episodes are played at once."""
        return np.random.default_rng([self.seed, len(self.curve), episode])

    def _record(self, point: dict[str, Any], callback: Callback | None) -> None:
        self.curve.append(point)
        if callback is not None:
            callback(self, point)

    @classmethod
    def check_world(cls, world: str) -> None:
        """Raise a ValueError saying why, where this learner does not learn in ``world`` (it has no config there)."""
        default_config(cls.families, world, cls.name)

    @classmethod
    def check_task(cls, task: str) -> None:
        """Raise a ValueError saying why, where this learner does not learn ``task``: a task of several agents for
        a single-agent learner, a single-agent task for a multi-agent one."""
        world, root = resolve(task)
        agents = world.agents_of(root)
        if cls.learns_agents(agents > 1):
            return
        fitting = ", ".join(sorted(name for name, c in _learner_classes().items() if c.learns_agents(agents > 1)))
        if agents > 1:
            raise ValueError(
                f"{cls.name} learns single-agent tasks; {task} has {agents} agents: learn it with {fitting}"
            )
        several = ", ".join(f"{world.name}/{t}" for t in world.tasks if world.agents_of(t) > 1) or "none"
        raise ValueError(f"{cls.name} learns multi-agent tasks; {task} has one agent. Multi-agent tasks: {several}")


def _learner_classes() -> dict[str, type]:
    from . import LEARNERS  # the package's learners, imported once this module is

    return LEARNERS


class SinglePolicyLearner(Learner):
    """A learner whose curve is one policy's evaluation (no levels to compose): flat-dqn, hac.

    Subclasses provide ``act(observation)``, the trained agent's action.
    """

    curve_columns = ("env_steps", "episodes", "success", "mean_return")

    def act(self, observation: Any) -> Any:
        raise NotImplementedError

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        """stable-baselines3's signature: the action for ``observation`` (and no recurrent state)."""
        return self.act(observation), None

    def _record_score(self, score: Score, callback: Callback | None) -> None:
        point = {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "success": score.success_rate,
            "mean_return": score.mean_return,
        }
        self._record(point, callback)

    def metrics(self) -> dict[str, Any]:
        """Steps, episodes and the last evaluation's success and return."""
        last = self.curve[-1] if self.curve else {"success": None, "mean_return": None}
        return {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "final_success": last["success"],
            "final_return": last["mean_return"],
            "solved": last["success"] is not None and last["success"] >= self.config["promote_at"],
        }
