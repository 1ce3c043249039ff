"""The one checkpoint format of the reference learners: a learner's state as tensors, arrays and JSON, never a pickle.

A learner's ``state_dict()`` is a nested dict whose leaves are tensors, numpy
arrays or JSON values (numbers, strings, lists, the state of a random
generator).  :func:`write` puts the tensors and arrays in ``tensors.pt`` (read
back with ``torch.load(weights_only=True)``) and everything else in
``state.json`` (tables keyed by numbers, an optimizer's state, go whole to
``tensors.pt``), in one atomically replaced directory; :func:`read` returns the
same nested dict.  The helpers turn what the learners hold (stable-baselines3's
replay buffers, numpy and torch generators) into such state and back, and
:class:`EpisodeLog` keeps a training episode in progress so that a resumed run
can play it again to where it was.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ot_bench.io import atomic_directory, restore_directory, write_json

STATE, TENSORS = "state.json", "tensors.pt"


def write(path: str | Path, state: dict[str, Any]) -> None:
    """Write ``state`` into the directory ``path``, replacing what was there only once all of it is written."""
    tensors: dict[str, Any] = {}
    with atomic_directory(Path(path)) as folder:
        write_json(folder / STATE, _split(state, tensors))
        torch.save(tensors, folder / TENSORS)


def read(path: str | Path) -> dict[str, Any]:
    """The state :func:`write` wrote into ``path``."""
    path = Path(path)
    restore_directory(path)  # a write killed halfway leaves the checkpoint before it
    if not (path / STATE).exists() and (path / "learner.json").exists():
        raise ValueError(
            f"{path} holds a checkpoint of an older ot-bench (learner.json, before {STATE} and {TENSORS}): "
            "it cannot be resumed or loaded; train the run again"
        )
    if not (path / STATE).exists():
        raise FileNotFoundError(f"{path} holds no checkpoint ({STATE} is missing)")
    tensors = torch.load(path / TENSORS, weights_only=True)
    return _joined(json.loads((path / STATE).read_text()), tensors)


def _split(value: Any, tensors: dict[str, Any]) -> Any:
    """``value`` with each tensor and array replaced by a reference into ``tensors``."""
    if isinstance(value, torch.Tensor):
        tensors[key := str(len(tensors))] = value.detach()
        return {"__tensor__": key}
    if isinstance(value, np.ndarray):
        tensors[key := str(len(tensors))] = torch.from_numpy(np.ascontiguousarray(value))
        return {"__array__": key}
    if isinstance(value, dict) and not all(isinstance(k, str) for k in value):
        tensors[key := str(len(tensors))] = value  # an optimizer's state, keyed by parameter number: torch keeps it
        return {"__torch__": key}
    if isinstance(value, dict):
        return {k: _split(v, tensors) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_split(v, tensors) for v in value]
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    if isinstance(value, np.floating):
        return float(value)
    return value


def _joined(value: Any, tensors: dict[str, Any]) -> Any:
    if isinstance(value, dict):
        if "__tensor__" in value:
            return tensors[value["__tensor__"]]
        if "__torch__" in value:
            return tensors[value["__torch__"]]
        if "__array__" in value:
            return tensors[value["__array__"]].numpy()
        return {k: _joined(v, tensors) for k, v in value.items()}
    if isinstance(value, list):
        return [_joined(v, tensors) for v in value]
    return value


# -- random generators ---------------------------------------------------------------------------


def global_numpy_state() -> list[Any]:
    """numpy's global generator (stable-baselines3's buffers sample from it)."""
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return [name, keys.tolist(), pos, has_gauss, cached]


def set_global_numpy_state(state: list[Any]) -> None:
    name, keys, pos, has_gauss, cached = state
    np.random.set_state((name, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached))


def generator_state(rng: np.random.Generator) -> dict[str, Any]:
    return rng.bit_generator.state


def set_generator_state(rng: np.random.Generator, state: dict[str, Any]) -> None:
    rng.bit_generator.state = state


# -- stable-baselines3's replay buffers -------------------------------------------------------------


def buffer_state(buffer: Any) -> dict[str, Any]:
    """A stable-baselines3 replay buffer's numeric arrays (dict-valued ones as a table) and counters.

    Only the rows stored so far are kept (a buffer of a million transitions
    allocates them all at once).  Object arrays (HER's per-transition
    ``infos``) are left out: the worlds' ``compute_reward`` does not read them.
    """
    size = buffer.buffer_size
    stored = size if buffer.full else buffer.pos

    def filled(array: np.ndarray) -> np.ndarray:
        return array[:stored] if array.ndim and array.shape[0] == size else array

    arrays: dict[str, Any] = {}
    counters: dict[str, Any] = {}
    for name, value in vars(buffer).items():
        if isinstance(value, np.ndarray) and value.dtype != object:
            arrays[name] = filled(value)
        elif isinstance(value, dict) and value and all(isinstance(v, np.ndarray) for v in value.values()):
            arrays[name] = {key: filled(array) for key, array in value.items()}
        elif isinstance(value, (bool, int, np.integer, np.bool_)):
            counters[name] = value
    return {"arrays": arrays, "counters": counters}


def set_buffer_state(buffer: Any, state: dict[str, Any]) -> None:
    for name, value in state["arrays"].items():
        target = getattr(buffer, name)
        if isinstance(value, dict):
            for key, array in value.items():
                _restore(target[key], array)
        else:
            _restore(target, value)
    for name, value in state["counters"].items():
        setattr(buffer, name, value)


def _restore(target: np.ndarray, rows: np.ndarray) -> None:
    """Write ``rows`` into ``target``: all of it, or its first rows (a buffer saved while filling)."""
    if rows.shape == target.shape:
        target[...] = rows
    else:
        target[: len(rows)] = rows


# -- episodes in progress --------------------------------------------------------------------------


class EpisodeLog:
    """A training episode in progress, kept as what started it and the actions taken since.

    An env's state cannot be copied in general, but the worlds are deterministic
    given the reset's seed (or, for a reset without one, the env's generator as
    it was) and the actions.  So a checkpoint keeps this log, and a resumed run
    plays the episode again (:meth:`replay`) to where it was and goes on as the
    uninterrupted run would have.
    """

    def __init__(self) -> None:
        self.running = False
        self.seed: int | None = None
        self.generator: dict[str, Any] | None = None  # the env's np_random before a reset without a seed
        self.actions: list[Any] = []

    def start(self, seed: int | None, generator: dict[str, Any] | None = None) -> None:
        """A new episode, reset with ``seed`` (where that is None, from the env's generator in state ``generator``)."""
        self.running, self.seed, self.generator, self.actions = True, seed, generator, []

    def add(self, action: Any) -> None:
        self.actions.append(action)

    def end(self) -> None:
        self.running, self.seed, self.generator, self.actions = False, None, None, []

    def replay(self, env: Any) -> tuple[Any, Any]:
        """Play the logged episode again on ``env`` (a Gymnasium env or a PettingZoo parallel one): the last
        observation and info it gave, those of its reset where no action was taken yet."""
        if not self.running:
            raise ValueError("no episode in progress to replay")
        # Copied first: an env that keeps this log as it plays (flat-dqn's) starts it afresh on the reset.
        seed, generator, actions = self.seed, self.generator, list(self.actions)
        if seed is None and generator is not None:
            env.unwrapped.np_random.bit_generator.state = generator
        observation, info = env.reset(seed=seed)
        for action in actions:
            observation, _, _, _, info = env.step(action)
        return observation, info

    def state_dict(self) -> dict[str, Any]:
        return {"running": self.running, "seed": self.seed, "generator": self.generator, "actions": self.actions}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.running, self.seed, self.generator = state["running"], state["seed"], state["generator"]
        self.actions = list(state["actions"])
