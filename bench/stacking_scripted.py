"""How often the scripted composition of stacking's option templates builds the tower.

    python bench/stacking_scripted.py [--seeds 200]   # a few minutes

For each tower size, the share of world seeds (0 to seeds-1) from which the
scripted expert (place block 0, 1, ... with the level-1 templates, each run by
its state machine over the five motions) has every block in place within the
episode's step limit, and the mean steps it took.  The target: at least 95%
with 3 and 4 blocks.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import ot_bench  # noqa: F401  (registers the ids)
from ot_bench.envs.stacking import StackingExpert
from ot_bench.rollout import rollout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=200)
    args = parser.parse_args()
    print(f"{'blocks':>6} {'success':>8} {'mean steps':>11} {'limit':>6} {'seconds':>8}  failed seeds")
    for n in range(1, 5):
        env = gym.make(f"ot_bench/Stack-{n}-v0")
        start, steps, failed = time.perf_counter(), [], []
        for episode in rollout([env], lambda episode, env: StackingExpert(env), range(args.seeds)):
            (steps.append(episode.steps) if episode.success else failed.append(episode.seed))
        rate = 1 - len(failed) / args.seeds
        print(
            f"{n:>6} {rate:>8.1%} {np.mean(steps):>11.1f} {env.unwrapped.max_steps:>6} "
            f"{time.perf_counter() - start:>8.1f}  {failed}"
        )


if __name__ == "__main__":
    main()
