"""The reference learners' replay memory: named fields in preallocated arrays, sampled by the learner's generator."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


class TransitionMemory:
    """A circular replay memory, one preallocated numpy array per field, sampled uniformly by a given generator.

    ``fields`` names each field with its shape per transition and its dtype, in
    the order :meth:`add` takes them and :meth:`sample` returns them.  A row is
    written in a few microseconds; a sampled batch is handed to torch without
    a copy.
    """

    def __init__(self, capacity: int, fields: dict[str, tuple[tuple[int, ...], Any]]) -> None:
        self.capacity, self.pos, self.full = capacity, 0, False
        self.fields = tuple(fields)
        self.arrays = [np.zeros((capacity, *shape), dtype=dtype) for shape, dtype in fields.values()]

    def size(self) -> int:
        return self.capacity if self.full else self.pos

    def add(self, *row: Any) -> None:
        """One transition, a value for each field in ``fields``' order."""
        i = self.pos
        for array, value in zip(self.arrays, row, strict=True):
            array[i] = value
        self.pos = (i + 1) % self.capacity
        self.full = self.full or self.pos == 0

    def sample(self, batch_size: int, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
        """A uniform batch: one tensor per field, in ``fields``' order."""
        rows = rng.integers(0, self.size(), size=batch_size)
        return tuple(torch.from_numpy(array[rows]) for array in self.arrays)

    def state_dict(self) -> dict[str, Any]:
        """The stored rows only (a memory still filling saves what it holds)."""
        rows = self.size()
        arrays = {name: array[:rows] for name, array in zip(self.fields, self.arrays, strict=True)}
        return {"arrays": arrays, "pos": self.pos, "full": self.full}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if set(state["arrays"]) != set(self.fields):
            saved = list(state["arrays"])
            raise ValueError(f"this memory's fields are {list(self.fields)}; the checkpoint's are {saved}")
        for name, array in zip(self.fields, self.arrays, strict=True):
            rows = state["arrays"][name]
            array[: len(rows)] = rows
        self.pos, self.full = state["pos"], state["full"]
