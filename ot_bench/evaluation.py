"""The evaluation protocol: a policy plays a fixed set of world seeds, greedily, and is scored."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym

# World seeds no training run uses: training episodes are seeded from the run's seed, below 2**31.
EVALUATION_SEEDS: tuple[int, ...] = tuple(range(2**31, 2**31 + 100))


@dataclass(frozen=True)
class Score:
    episodes: int
    success_rate: float
    mean_return: float
    mean_steps: float  # primitive steps per episode

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def evaluate(policy: Callable[[Any], Any], env: gym.Env, seeds: Sequence[int] = EVALUATION_SEEDS) -> Score:
    """Play one episode per seed with ``policy`` (observation -> action) and score them.

    An episode succeeds when its last step's ``info["is_success"]`` is true;
    goal-conditioned worlds, which never terminate, stop at the first success.
    """
    successes, returns, steps = 0, 0.0, 0
    for seed in seeds:
        observation, info = env.reset(seed=seed)
        terminated = truncated = False
        while not (terminated or truncated or info.get("is_success")):
            observation, reward, terminated, truncated, info = env.step(policy(observation))
            returns += float(reward)
        successes += bool(info.get("is_success"))
        steps += env.unwrapped.elapsed_steps
    n = len(seeds)
    return Score(n, successes / n, returns / n, steps / n)
