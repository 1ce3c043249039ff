"""Checks on what users hand to environments: one place, so every world words errors alike."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces


class InvalidActionError(ValueError):
    """An action outside the environment's action space (never clipped or wrapped)."""


def check_render_mode(render_mode: str | None, metadata: dict) -> None:
    """A ``render_mode`` the env does not support is refused, naming the ones it does."""
    if render_mode is not None and render_mode not in metadata["render_modes"]:
        raise ValueError(f"render_mode {render_mode!r} is not supported; use one of {metadata['render_modes']}")


def is_action_id(action: object) -> bool:
    """A Python or numpy integer, or a 0-d integer array; bools and floats are not action ids."""
    integer = isinstance(action, (int, np.integer)) and not isinstance(action, (bool, np.bool_))
    return integer or (
        isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer)
    )


def discrete_action(action: object, space: spaces.Discrete, names: Sequence[str] = ()) -> int:
    """``action`` as a Python int if ``space`` contains it, else :class:`InvalidActionError` naming the space.

    Accepts Python and numpy integers and 0-d integer arrays; bools, floats and
    anything else are refused rather than converted.
    """
    start, n = int(space.start), int(space.n)
    if is_action_id(action) and start <= int(action) < start + n:
        return int(action)
    legend = f" ({', '.join(f'{i + start}={name}' for i, name in enumerate(names))})" if names else ""
    raise InvalidActionError(f"action {action!r} is outside the action space {space}{legend}")
