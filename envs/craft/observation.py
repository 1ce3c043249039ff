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
coarse view           ``25*C``     the 25x25 region around the agent in
(optional)                         5x5 blocks of 5x5 cells, each the max of
                                   its cells' one-hot kinds (outside the
                                   grid reads as boundary): the original
                                   Craft features beside the window
full map (optional)   ``s*s*C``    one-hot cell kinds of the whole grid
agent (optional)      ``s*s``      one-hot agent cell
====================  ===========  =========================================
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces

from .engine import Rules

COARSE_REGION, COARSE_BLOCK = 25, 5  # the original Craft's coarse view
COARSE_BLOCKS = (COARSE_REGION // COARSE_BLOCK) ** 2


@functools.cache
def _coarse_blocks(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Per agent cell: which grid cells fall in each block of the coarse view, and which blocks leave the grid.

    Built once per grid size and shared, read-only, by every observer (40 ms each: a learner makes dozens of envs).
    """
    cells = size * size
    blocks = np.zeros((cells, COARSE_BLOCKS, cells), dtype=np.float32)
    outside = np.zeros((cells, COARSE_BLOCKS), dtype=np.float32)
    half, per_side = COARSE_REGION // 2, COARSE_REGION // COARSE_BLOCK
    for position in range(cells):
        row, col = divmod(position, size)
        for b in range(COARSE_BLOCKS):
            rows = row - half + COARSE_BLOCK * (b // per_side) + np.arange(COARSE_BLOCK)
            cols = col - half + COARSE_BLOCK * (b % per_side) + np.arange(COARSE_BLOCK)
            inside_rows, inside_cols = rows[(rows >= 0) & (rows < size)], cols[(cols >= 0) & (cols < size)]
            blocks[position, b, (inside_rows[:, None] * size + inside_cols[None, :]).ravel()] = 1.0
            outside[position, b] = float(len(inside_rows) < COARSE_BLOCK or len(inside_cols) < COARSE_BLOCK)
    blocks.setflags(write=False)
    outside.setflags(write=False)
    return blocks, outside


class Observer:
    """Encodes world states into observation vectors (see the module docstring)."""

    def __init__(
        self, rules: Rules, window: int = 5, full_map: bool = False, coarse: bool = False, max_count: int = 500
    ) -> None:
        if window < 1 or window % 2 == 0:
            raise ValueError(f"window must be an odd positive size (1, 3, 5, ...), got {window!r}")
        size, channels = rules.size, rules.n_kinds - 1
        self.full_map, self.coarse = full_map, coarse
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
        self.coarse_end = self.facing_end + (COARSE_BLOCKS * channels if coarse else 0)
        self.map_end = self.coarse_end + (size * size * channels if full_map else 0)
        self.size = self.map_end + (size * size if full_map else 0)
        self._window_offsets = np.arange(0, self.window_end, channels, dtype=np.int32)
        self._version = -1  # of the grid that _grid_onehot and _around encode
        self._around: dict[int, np.ndarray] = {}  # agent cell -> its observation's grid parts
        self._map_offsets = np.arange(self.coarse_end, self.map_end, channels, dtype=np.int32)
        self._blocks, self._outside = _coarse_blocks(size)
        self._boundary = rules.kind["boundary"] - 1  # its channel

        high = np.ones(self.size, dtype=np.float32)
        high[self.window_end : self.inventory_end] = max_count
        self.space = spaces.Box(0.0, high, dtype=np.float32)

    def encode_one(
        self, grid: np.ndarray, position: int, facing: int, inventory: np.ndarray, version: int
    ) -> np.ndarray:
        """The observation of one world (flat grid ``(cells,)``): :meth:`encode` without the batch axis.

        A separate path because a single env steps in a few microseconds, where
        each numpy call of the batched path would cost a tenth of the step.  What
        depends only on the grid and the agent's cell (the window, the coarse
        view, the map) is kept per cell until ``version`` (the engine's count of
        grid changes) moves on: an agent mostly walks among cells it has seen.
        """
        if version != self._version:
            self._grid_onehot = self.onehot.take(grid, axis=0)
            self._version = version
            self._around.clear()
        around = self._around.get(position)
        if around is None:
            around = self._around[position] = self._around_cell(position)
        out = around.copy()
        out[self.window_end : self.inventory_end] = inventory
        out[self.inventory_end + facing] = 1.0
        return out

    def _around_cell(self, position: int) -> np.ndarray:
        """An observation of the grid from cell ``position`` with an empty inventory and no facing."""
        out = np.zeros(self.size, dtype=np.float32)
        out[: self.window_end] = self._grid_onehot.take(self.window_cells[position], axis=0).ravel()
        if self.coarse:
            pooled = np.minimum(self._blocks[position] @ self._grid_onehot, 1.0)
            pooled[:, self._boundary] = np.maximum(pooled[:, self._boundary], self._outside[position])
            out[self.facing_end : self.coarse_end] = pooled.ravel()
        if self.full_map:
            out[self.coarse_end : self.map_end] = self._grid_onehot.ravel()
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
        if self.coarse:
            pooled = np.minimum(np.matmul(self._blocks[positions], self.onehot.take(grids, axis=0)), 1.0)
            pooled[:, :, self._boundary] = np.maximum(pooled[:, :, self._boundary], self._outside[positions])
            out[:, self.facing_end : self.coarse_end] = pooled.reshape(n, -1)
        if self.full_map:
            self._scatter(flat, row + self._map_offsets, grids)
            flat[row[:, 0] + self.map_end + positions] = 1.0
        return out

    def _scatter(self, flat: np.ndarray, offsets: np.ndarray, kinds: np.ndarray) -> None:
        # A free cell writes 0 into its cell's first channel, which no other kind of that cell writes.
        flat[offsets + self._channel.take(kinds)] = self._present.take(kinds)
