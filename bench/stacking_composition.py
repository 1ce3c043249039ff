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
from ot_bench.wrappers import OptionPolicy, compose

TIMEOUT, SUCCESS_DISTANCE = SPEC["controllers"]["level1_timeout"], SPEC["episode"]["success_distance"]


def play(learner: Any, env: Any, seed: int, node: str | None = None) -> tuple[bool, int]:
    """One greedy episode of the composed agent (or of ``node``'s placement in its own env), ended at its success
    as the protocol ends it (a stacking world never terminates): whether it succeeded, and its steps."""
    agent = OptionPolicy(compose(learner.task, learner.level_policies(env), env, node=node), env)
    observation, _ = env.reset(seed=int(seed))
    steps, info, over = 0, {}, False
    while not over:
        observation, _, terminated, truncated, info = env.step(agent.act(observation))
        steps += 1
        over = terminated or truncated or bool(info.get("is_success"))
    return bool(info.get("is_success")), steps


def placements(learner: Any, env: Any, seed: int) -> tuple[list[bool], list[tuple[bool, bool]]]:
    """The composed agent on one world: for each top-level choice whether it picked the lowest unplaced block;
    for each placement whether it ran to its timeout without ending, and if so whether its block lay within the
    env's success distance."""
    world = env.unwrapped
    in_order: list[bool] = []
    ends: list[tuple[bool, bool]] = []
    running: dict[str, int] = {}  # the placement running: its block and the step it began

    def ended(step: int) -> None:
        if running:
            block = running["block"]
            ran_out = step - running["step"] >= TIMEOUT and not templates.placed(world, block)
            distance = float(np.linalg.norm(world.world.block_positions[block] - world.goal[block]))
            ends.append((ran_out, ran_out and distance < SUCCESS_DISTANCE))

    def chose(batch: Sequence[Choice], actions: list[int]) -> None:
        ended(world.elapsed_steps)
        for action in actions:
            lowest = next((i for i in range(world.n_blocks) if not templates.placed(world, i)), None)
            in_order.append(int(action) == lowest)
            running.update(block=int(action), step=world.elapsed_steps)

    policies = learner.level_policies(env)
    policies[learner.hierarchy.root].on_choices = chose
    agent = OptionPolicy(compose(learner.task, policies, env), env)
    observation, _ = env.reset(seed=int(seed))
    over = False
    while not over:
        observation, _, terminated, truncated, info = env.step(agent.act(observation))
        over = terminated or truncated or bool(info.get("is_success"))
    ended(world.elapsed_steps)
    return in_order, ends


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
            root = learner.world.make_many(learner.hierarchy.root, 1, **learner.config["env"])[0]
            composed = [play(learner, root, seed)[0] for seed in seeds]
            columns = []
            for i in range(n):
                node = f"{task}-place-{i}"
                if node not in learner.agents:  # not learned yet: the composed agent runs its template
                    columns.append("not learned".rjust(17))
                    continue
                env = learner.world.make_many(node, 1, **learner.config["env"])[0]
                results = [play(learner, env, seed, node)[:2] for seed in seeds]
                won = [steps for success, steps in results if success]
                median = f"{statistics.median(won):.0f}" if won else "-"
                columns.append(f"{len(won) / len(seeds):.2f} ({median})".rjust(17))
            order, ends = [], []
            for seed in seeds:
                in_order, timed_out = placements(learner, root, seed)
                order += in_order
                ends += timed_out
            timeouts = [near for ran_out, near in ends if ran_out]
            print(f"{run.name.removeprefix('seed'):>4}  {learner.env_steps:>9,}  {np.mean(composed):8.2f}  "
                  + "  ".join(columns) + f"  {np.mean(order):8.2f}  {len(timeouts) / max(len(ends), 1):8.2f}  "
                  + (f"{np.mean(timeouts):12.2f}" if timeouts else f"{'-':>12}"))  # fmt: skip
        print()


if __name__ == "__main__":
    main()
