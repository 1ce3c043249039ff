"""The Craft observation vector, built the same way for one world or a batch.

Layout (float32), for a window of side ``w`` (default 5), ``C`` cell channels
(every cell kind but "empty": boundary, toolshed, workbench, factory, water,
stone, iron, grass, wood, gold, gem, so C = 11), ``I`` inventory items (14)
and a grid of side ``s`` (10):

====================  ===========  =========================================
part                  length       content
====================  ===========  =========================================
egocentric window     ``w*w*C``    one-hot cell kinds, row-major, the agent
                                   at the centre; all zeros for a free cell;
                                   outside the grid reads as boundary
inventory             ``I``        item counts, in ``rules.toml`` order
facing                4            one-hot: DOWN, UP, LEFT, RIGHT
full map (optional)   ``s*s*C``    one-hot cell kinds of the whole grid
agent (optional)      ``s*s``      one-hot agent cell
====================  ===========  =========================================
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from .engine import Rules


class Observer:
    """Encodes world states into observation vectors (see the module docstring)."""

    def __init__(self, rules: Rules, window: int = 5, full_map: bool = False, max_count: int = 500) -> None:
        if window < 1 or window % 2 == 0:
            raise ValueError(f"window must be an odd positive size (1, 3, 5, ...), got {window!r}")
        size, channels = rules.size, rules.n_kinds - 1
        self.full_map = full_map
        self.onehot = np.zeros((rules.n_kinds, channels), dtype=np.float32)
        self.onehot[1:] = np.eye(channels, dtype=np.float32)

        # Flat cell indices of the window around every cell, clipped at the edges:
        # a clipped index lands on the outer ring, which is all boundary.
        radius = window // 2
        rows, cols = np.divmod(np.arange(size * size), size)
        offsets = np.arange(-radius, radius + 1)
        window_rows = np.clip(rows[:, None, None] + offsets[None, :, None], 0, size - 1)
        window_cols = np.clip(cols[:, None, None] + offsets[None, None, :], 0, size - 1)
        self.window_cells = (window_rows * size + window_cols).reshape(size * size, window * window).astype(np.int32)
        self._channel = np.maximum(np.arange(rules.n_kinds, dtype=np.int32) - 1, 0)
        self._present = (np.arange(rules.n_kinds) > 0).astype(np.float32)

        self.window_end = window * window * channels
        self.inventory_end = self.window_end + len(rules.item_names)
        self.facing_end = self.inventory_end + 4
        self.map_end = self.facing_end + (size * size * channels if full_map else 0)
        self.size = self.map_end + (size * size if full_map else 0)
        self._window_offsets = np.arange(0, self.window_end, channels, dtype=np.int32)
        self._facing_rows = np.zeros((4, self.size), dtype=np.float32)
        self._facing_rows[np.arange(4), self.inventory_end + np.arange(4)] = 1.0
        self._version = -1  # of the grid that _grid_onehot encodes
        self._map_offsets = np.arange(self.facing_end, self.map_end, channels, dtype=np.int32)

        high = np.ones(self.size, dtype=np.float32)
        high[self.window_end : self.inventory_end] = max_count
        self.space = spaces.Box(0.0, high, dtype=np.float32)

    def encode_one(
        self, grid: np.ndarray, position: int, facing: int, inventory: np.ndarray, version: int
    ) -> np.ndarray:
        """The observation of one world (flat grid ``(cells,)``): :meth:`encode` without the batch axis.

        A separate path because a single env steps in a few microseconds, where
        each numpy call of the batched path would cost a tenth of the step.  The
        one-hot grid is kept between calls and rebuilt only when ``version``
        (the engine's count of grid changes) moves on.
        """
        if version != self._version:
            self._grid_onehot = self.onehot.take(grid, axis=0)
            self._version = version
        out = self._facing_rows[facing].copy()
        out[: self.window_end] = self._grid_onehot.take(self.window_cells[position], axis=0).ravel()
        out[self.window_end : self.inventory_end] = inventory
        if self.full_map:
            out[self.facing_end : self.map_end] = self._grid_onehot.ravel()
            out[self.map_end + position] = 1.0
        return out

    def encode(
        self, grids: np.ndarray, positions: np.ndarray, facings: np.ndarray, inventories: np.ndarray
    ) -> np.ndarray:
        """Observation vectors ``(n, size)`` of ``n`` worlds: flat grids ``(n, cells)`` and per-world state.

        The one-hot parts are scattered straight into the zeroed output (no
        one-hot temporaries), with int32 indices: at a thousand worlds a step,
        every large temporary costs fresh pages, which cost more than the math.
        """
        n, cells = grids.shape
        out = np.zeros((n, self.size), dtype=np.float32)
        flat = out.reshape(-1)
        row = np.arange(0, n * self.size, self.size, dtype=np.int32)[:, None]
        window = grids.reshape(-1).take(
            np.arange(0, n * cells, cells, dtype=np.int32)[:, None] + self.window_cells.take(positions, axis=0)
        )
        self._scatter(flat, row + self._window_offsets, window)
        out[:, self.window_end : self.inventory_end] = inventories
        flat[row[:, 0] + self.inventory_end + facings] = 1.0
        if self.full_map:
            self._scatter(flat, row + self._map_offsets, grids)
            flat[row[:, 0] + self.map_end + positions] = 1.0
        return out

    def _scatter(self, flat: np.ndarray, offsets: np.ndarray, kinds: np.ndarray) -> None:
        # A free cell writes 0 into its cell's first channel, which no other kind of that cell writes.
        flat[offsets + self._channel.take(kinds)] = self._present.take(kinds)
