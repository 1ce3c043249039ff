"""What ours' composed stacking agents do in the protocol's evaluation worlds: the order of the tower, and where
each learned placement ends.

    python bench/stacking_composition.py [--runs runs/reproduce/stacking] [--tasks stack-3 stack-4] [--worlds 20]

Ours learns the top level ("the order of the tower") over the scripted "place block i" templates, then each
placement over the five motions in its own env, then (``refine_in = "composed"``) all levels in the composed
agent's episodes.  For each ``ours`` run under RUNS with a checkpoint (``ot-bench reproduce stacking`` leaves
them there; a run still training is read from its last checkpoint, so the table says its steps, and a placement
not learned yet runs its template), the greedy
composed agent plays the first ``--worlds`` evaluation worlds, and each learned placement plays them in its own
env.  Per run:

- success: the composed agent's, and each placement's in its own env, with its median steps there (an episode
  ends at its success, as the protocol's do);
- in order: of the top level's choices, the share that pick the lowest block not yet placed (the tower's order);
- timeouts: of the placements the composed agent ran, the share that ran to "place block i"'s timeout
  (``level1_timeout``, the paper's 80 steps) without ending, and of those the share whose block lay within the
  env's success distance (``success_distance``) but not the template's ``place_tolerance``: a placement's own env
  pays at the first, its template ends at the second.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ot_bench.envs.stacking import templates
from ot_bench.envs.stacking.env import SPEC
from ot_bench.evaluation import EVALUATION_SEEDS
from ot_bench.learners import learner_class
from ot_bench.options import Choice
from ot_bench.rollout import Episode, rollout
from ot_bench.wrappers import OptionPolicy, compose

TIMEOUT, SUCCESS_DISTANCE = SPEC["controllers"]["level1_timeout"], SPEC["episode"]["success_distance"]


def agents(learner: Any, node: str | None = None, on_choices: Any = None) -> Any:
    """The rollout's agent for each episode: the greedy composed agent, or ``node``'s placement; ``on_choices``
    sees the top level's choices."""

    def agent(episode: Episode, env: Any) -> OptionPolicy:
        policies = learner.level_policies(env)
        if on_choices is not None:
            policies[learner.hierarchy.root].on_choices = on_choices
        return OptionPolicy(compose(learner.task, policies, env, node=node), env)

    return agent


class Tower:
    """One composed episode's top-level choices: whether each took the lowest unplaced block, and for each
    placement whether it ran to its timeout without ending and, if so, whether its block lay within the env's
    success distance."""

    def __init__(self, world: Any) -> None:
        self.world, self.in_order, self.ends = world, [], []
        self.running: tuple[int, int] | None = None  # the placement running: its block, the step it began

    def chose(self, action: int) -> None:
        self.ended()
        lowest = next((i for i in range(self.world.n_blocks) if not templates.placed(self.world, i)), None)
        self.in_order.append(action == lowest)
        self.running = (action, self.world.elapsed_steps)

    def ended(self) -> None:
        """The running placement ends here (the top level chose again, or the episode is over)."""
        if self.running is None:
            return
        block, began = self.running
        ran_out = self.world.elapsed_steps - began >= TIMEOUT and not templates.placed(self.world, block)
        distance = float(np.linalg.norm(self.world.world.block_positions[block] - self.world.goal[block]))
        self.ends.append((ran_out, ran_out and distance < SUCCESS_DISTANCE))
        self.running = None


def composed(learner: Any, seeds: Sequence[int]) -> tuple[list[bool], list[Tower]]:
    """The greedy composed agent on one episode per seed, through the one episode loop (an episode ends at its
    success, as the protocol's do): each episode's success and its tower."""
    envs = learner.world.make_many(learner.hierarchy.root, len(seeds), **learner.config["env"])
    towers = {id(env.unwrapped): Tower(env.unwrapped) for env in envs}
    played: list[Tower] = []

    def chose(batch: Sequence[Choice], actions: list[int]) -> None:  # one batch may hold choices of many worlds
        for choice, action in zip(batch, actions, strict=True):
            towers[id(choice.world)].chose(int(action))

    successes = []
    for episode in rollout(envs, agents(learner, on_choices=chose), seeds):  # yielded before the next reset
        world = envs[episode.env].unwrapped
        towers[id(world)].ended()
        played.append(towers[id(world)])
        towers[id(world)] = Tower(world)
        successes.append(episode.success)
    return successes, played


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/reproduce/stacking"))
    parser.add_argument("--tasks", nargs="+", choices=["stack-2", "stack-3", "stack-4"], default=["stack-3", "stack-4"])
    parser.add_argument("--worlds", type=int, default=20, help="evaluation worlds per agent (the protocol's: 20)")
    args = parser.parse_args()
    if args.worlds < 1:
        parser.error(f"--worlds must be at least 1, got {args.worlds}")
    seeds = EVALUATION_SEEDS[: args.worlds]
    for task in args.tasks:
        runs = sorted(path.parent for path in (args.runs / f"stacking-{task}" / "ours").glob("seed*/checkpoint"))
        if not runs:
            raise SystemExit(f"no ours run with a checkpoint under {args.runs / f'stacking-{task}' / 'ours'}")
        n = int(task.split("-")[1])
        print(f"stacking/{task}: ours' greedy composed agent on {args.worlds} evaluation worlds")
        header = "  ".join(f"place-{i} (median)".rjust(17) for i in range(n))
        print(f"{'seed':>4}  {'steps':>9}  {'composed':>8}  {header}  {'in order':>8}  {'timeouts':>8}  of them <5cm")
        for run in runs:
            with tempfile.TemporaryDirectory() as scratch:  # a live run replaces its checkpoint: read a copy
                copy = Path(scratch) / "checkpoint"
                shutil.copytree(run / "checkpoint", copy)
                learner = learner_class("ours").load(copy)
            successes, towers = composed(learner, seeds)
            columns = []
            for i in range(n):
                node = f"{task}-place-{i}"
                if node not in learner.agents:  # not learned yet: the composed agent runs its template
                    columns.append("not learned".rjust(17))
                    continue
                envs = learner.world.make_many(node, len(seeds), **learner.config["env"])
                won = [episode.steps for episode in rollout(envs, agents(learner, node), seeds) if episode.success]
                median = f"{statistics.median(won):.0f}" if won else "-"
                columns.append(f"{len(won) / len(seeds):.2f} ({median})".rjust(17))
            order = [taken for tower in towers for taken in tower.in_order]
            ends = [end for tower in towers for end in tower.ends]
            timeouts = [near for ran_out, near in ends if ran_out]
            print(f"{run.name.removeprefix('seed'):>4}  {learner.env_steps:>9,}  {np.mean(successes):8.2f}  "
                  + "  ".join(columns) + f"  {np.mean(order):8.2f}  {len(timeouts) / max(len(ends), 1):8.2f}  "
                  + (f"{np.mean(timeouts):12.2f}" if timeouts else f"{'-':>12}"))  # fmt: skip
        print()


if __name__ == "__main__":
    main()
