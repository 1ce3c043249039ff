"""What every reference learner shares: its hyperparameters as data, the evaluation schedule, the curve.

A learner is built from a task id, a config (overrides of the defaults in
``configs/<family>/<world>.toml``; a world without such a file is one the
learner does not apply to) and a seed.  It has stable-baselines3's shape:
``learn(budget, callback)``, ``predict(observation)`` (through ``policy(env)``),
``save(path)`` and the class method ``load(path)``; checkpoints are JSON,
numpy arrays and tensors, and loading never unpickles objects.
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
from ot_bench.evaluation import EVALUATION_SEEDS, Score
from ot_bench.registry import resolve

CONFIGS = Path(__file__).with_name("configs")
Callback = Callable[["Learner", dict[str, Any]], None]


def default_config(families: tuple[str, ...], world: str, learner: str) -> dict[str, Any]:
    """The hyperparameters of a world from each family's file, later ones adding to earlier ones.

    A world missing from any family is one the learner does not apply to; the error lists those it does.
    """
    config: dict[str, Any] = {}
    for family in families:
        file = CONFIGS / family / f"{world}.toml"
        if not file.exists():
            known = set.intersection(*({f.stem for f in (CONFIGS / f).glob("*.toml")} for f in families))
            raise ValueError(
                f"learner {learner!r} does not apply to the {world} world; it learns in: {', '.join(sorted(known))}"
            )
        config.update(load_toml(file))
    return config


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

    def __init__(self, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> None:
        self.task, self.seed = task, seed
        self.world, self.root = resolve(task)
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
        raise NotImplementedError

    @classmethod
    def load(cls, path: str | Path) -> Learner:
        raise NotImplementedError

    def metrics(self) -> dict[str, Any]:
        raise NotImplementedError

    def _state(self) -> dict[str, Any]:
        """What every checkpoint's ``learner.json`` holds; subclasses add their own."""
        return {
            "learner": self.name, "task": self.task, "seed": self.seed, "config": self.config,
            "overrides": self.overrides, "curve": self.curve, "next_eval": self._next_eval,
            "env_steps": self.env_steps, "episodes": self.episodes, "numpy_rng": global_rng_state(),
        }  # fmt: skip

    @classmethod
    def _restored(cls, path: Path) -> tuple[Any, dict[str, Any]]:
        """A learner rebuilt from ``path/learner.json`` with the shared state restored, and that state.

        The caller restores ``state["numpy_rng"]`` last, once building its parts cannot draw from it.
        """
        state = json.loads((path / "learner.json").read_text())
        if state["learner"] != cls.name:
            raise ValueError(f"{path} holds a {state['learner']!r} learner, not {cls.name!r}")
        # Rebuilt from what the user set (so per-node values still win over the file's), on the config it ran with.
        learner = cls(state["task"], state["overrides"], state["seed"])
        learner.config = state["config"]
        learner.curve, learner._next_eval = state["curve"], state["next_eval"]
        learner.env_steps, learner.episodes = state["env_steps"], state["episodes"]
        return learner, state

    def _evaluation_rng(self) -> np.random.Generator:
        """Fixed per evaluation point (the run's seed and how many points came before): resumable, reproducible."""
        return np.random.default_rng([self.seed, len(self.curve)])

    def _record(self, point: dict[str, Any], callback: Callback | None) -> None:
        self.curve.append(point)
        if callback is not None:
            callback(self, point)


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


def global_rng_state() -> list[Any]:
    """numpy's global generator state as JSON (stable-baselines3's buffers sample from it)."""
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return [name, keys.tolist(), pos, has_gauss, cached]


def set_global_rng_state(state: list[Any]) -> None:
    name, keys, pos, has_gauss, cached = state
    np.random.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))


def jsonable(value: Any) -> Any:
    """numpy integers inside generator states and the like, as plain JSON values."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def buffer_state(buffer: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A replay buffer's numeric arrays (dict-valued ones as ``name.key``) and its integer/bool counters.

    Object arrays (HER's per-transition ``infos``) are left out: the worlds'
    ``compute_reward`` does not read them.
    """
    arrays: dict[str, np.ndarray] = {}
    scalars: dict[str, Any] = {}
    for name, value in vars(buffer).items():
        if isinstance(value, np.ndarray) and value.dtype != object:
            arrays[name] = value
        elif isinstance(value, dict) and all(isinstance(v, np.ndarray) for v in value.values()):
            arrays.update({f"{name}.{key}": v for key, v in value.items()})
        elif isinstance(value, (bool, int, np.integer, np.bool_)):
            scalars[name] = jsonable(value)
    return arrays, scalars


def set_buffer_state(buffer: Any, arrays: Any, scalars: dict[str, Any]) -> None:
    for key in arrays.files:
        name, _, field = key.partition(".")
        target = getattr(buffer, name)[field] if field else getattr(buffer, name)
        target[...] = arrays[key]
    for name, value in scalars.items():
        setattr(buffer, name, value)
