"""Drawing a Craft world: RGB frames with numpy tiles, and text for terminals."""

from __future__ import annotations

import numpy as np

from .engine import EMPTY, CraftWorld

TILE = 24
FLOOR = np.array([235, 230, 215], dtype=np.uint8)
AGENT = np.array([20, 20, 20], dtype=np.uint8)
ARROWS = ("v", "^", "<", ">")  # DOWN, UP, LEFT, RIGHT


def _tile_masks(tile: int) -> dict[str, np.ndarray]:
    y, x = np.mgrid[0:tile, 0:tile] + 0.5
    c = tile / 2
    inner = (np.abs(y - c) < tile * 0.3) & (np.abs(x - c) < tile * 0.3)
    # Agent triangles, pointing DOWN, UP, LEFT, RIGHT.
    down = (y > tile * 0.2) & (np.abs(x - c) < (tile * 0.8 - y) * 0.5)
    down &= y < tile * 0.8
    return {
        "border": (y < 1) | (x < 1) | (y > tile - 1) | (x > tile - 1),
        "inner": inner,
        "agent": np.stack([down[::-1], down, down.T[:, ::-1], down.T]),
    }


_MASKS = _tile_masks(TILE)


def rgb_frame(world: CraftWorld) -> np.ndarray:
    """A ``(size*TILE + TILE, size*TILE, 3)`` uint8 frame: the grid, then the inventory strip.

    Pickups are drawn as small squares on the floor, every other cell kind as a
    full tile; the agent is a triangle pointing where it faces.  In the strip,
    each held item is a tile of its colour with one white pip per unit (up to 9).
    """
    rules, size = world.rules, world.rules.size
    grid = world.grid
    colours = rules.colours[grid]  # (size, size, 3)
    full = np.array([rules.pickup_item[k] < 0 and k != EMPTY for k in range(rules.n_kinds)])[grid]
    frame = np.empty((size, size, TILE, TILE, 3), dtype=np.uint8)  # cell row, cell column, pixel row, pixel column
    frame[:] = FLOOR
    frame[full] = colours[full][:, None, None, :]
    small = (grid != EMPTY) & ~full
    frame[small] = np.where(_MASKS["inner"][..., None], colours[small][:, None, None, :], FLOOR)
    frame[:, :, _MASKS["border"]] = (frame[:, :, _MASKS["border"]] * 0.8).astype(np.uint8)
    row, col = world.row_col
    frame[row, col][_MASKS["agent"][world.facing]] = AGENT
    board = frame.transpose(0, 2, 1, 3, 4).reshape(size * TILE, size * TILE, 3)

    strip = np.empty((TILE, size * TILE, 3), dtype=np.uint8)
    strip[:] = FLOOR
    slot = size * TILE // len(rules.item_names)
    for item, count in enumerate(world.inventory):
        if count > 0:
            x0 = item * slot
            strip[2:-2, x0 + 1 : x0 + slot - 1] = rules.item_colours[item]
            for pip in range(min(int(count), 9)):
                py, px = 4 + (pip // 3) * 6, x0 + 3 + (pip % 3) * 4
                strip[py : py + 3, px : px + 2] = 255
    return np.concatenate([board, strip])


def ansi_frame(world: CraftWorld, task_name: str, max_steps: int) -> str:
    """The grid as text (legend in ``rules.toml``; the agent is an arrow), then the inventory."""
    rules, size = world.rules, world.rules.size
    symbols = [rules.symbols[k] for k in world.cells]
    symbols[world.position] = ARROWS[world.facing]
    lines = ["".join(symbols[r * size : (r + 1) * size]) for r in range(size)]
    held = ", ".join(f"{rules.item_names[i]} {n}" for i, n in enumerate(world.inventory) if n > 0)
    lines.append(f"{task_name}  step {world.steps}/{max_steps}  inventory: {held or '-'}")
    return "\n".join(lines) + "\n"
