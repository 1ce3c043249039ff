"""What ours' composed Craft agents do in the protocol's evaluation worlds, beside the scripted expert.

    python bench/craft_composition.py [--runs runs/reproduce/craft] [--tasks make-axe get-gold get-gem]

Every level of ours passes 0.9 in its own template world, yet the composed agent scores less
(leaderboard/RESULTS.md).  For each finished ``ours`` run under RUNS (``ot-bench reproduce craft``
leaves them there, checkpoints included), the composed agent, every level acting as the protocol
evaluates it (its epsilon draws are not the recorded evaluation's, so success may differ from the
entry's by a few worlds), plays the protocol's evaluation worlds, and so does the scripted expert.  Per run:

- success and timeouts, of the worlds played;
- stray crafts: worlds where a USE at a workshop crafted an item the task does not need (Craft's
  rule: one USE crafts every recipe of the workshop whose inputs are held, so a stick made while
  iron is held becomes shears);
- the median steps before the top level first calls a subtask (a template costs the same wherever
  it is called, so the top level had no reason to call it early) and before the first item is
  picked up.
"""

from __future__ import annotations

import argparse
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ot_bench.baselines import LEARNERS
from ot_bench.envs.craft import CraftExpert
from ot_bench.envs.craft.env import RULES
from ot_bench.evaluation import EVALUATION_SEEDS
from ot_bench.rollout import Step, rollout
from ot_bench.wrappers import OptionPolicy, compose


def needed_items(task: str) -> set[int]:
    """The task's goal item and everything it is made from, with the tool that opens a treasure's walls."""
    spec = RULES.task(task)
    needed, todo = set(), [RULES.item[spec.goal]]
    if spec.treasure:
        todo.append(RULES.clear_tool[RULES.treasure_walls[spec.treasure]])
    while todo:
        item = todo.pop()
        needed.add(item)
        todo += [i for recipe in RULES.recipes if recipe.output == item for i in recipe.inputs]
    return needed


def play(act: Callable[[Any], Any], env: gym.Env, seed: int, stray: set[int]) -> dict[str, Any]:
    """One episode; what the world saw of it."""
    world, seen = env.unwrapped, {"first_item": None, "stray": False}

    def watch(step: Step) -> None:
        if world.last_gained and seen["first_item"] is None:
            seen["first_item"] = world.elapsed_steps
        seen["stray"] |= bool(stray & set(world.last_gained))

    episode = next(rollout([env], lambda episode, env: act, [seed], watch))
    success = episode.total > 0
    end = episode.steps
    return {"success": success, "timeout": episode.truncated and not success, "stray": seen["stray"],
            "first_item": end if seen["first_item"] is None else seen["first_item"], "end": end}  # fmt: skip


def composed_agent(checkpoint: Path) -> tuple[gym.Env, Callable[[Any], Any], list[int | None]]:
    """The run's task env and composed agent (every level as evaluated), and a cell that holds the step of the
    top level's first subtask call in the current episode (clear it before each one)."""
    learner = LEARNERS["ours"].load(checkpoint)
    root = learner.hierarchy.root
    env = gym.make(learner.world.env_id(root), **learner.config["env"])
    policies = learner.level_policies(env, rng=np.random.default_rng(learner.seed))
    n_subtasks, top, first_call = len(learner.hierarchy.node(root).subtasks), policies[root], [None]

    def watched(observation: Any) -> int:
        action = int(top(observation))
        if action < n_subtasks and first_call[0] is None:
            first_call[0] = env.unwrapped.elapsed_steps
        return action

    agent = OptionPolicy(compose(learner.task, {**policies, root: watched}, env), env)
    return env, agent.act, first_call


def row(name: str, episodes: list[dict[str, Any]], first_calls: list[int] | None = None) -> str:
    n = len(episodes)
    count = {key: sum(e[key] for e in episodes) for key in ("success", "timeout", "stray")}
    call = f"{statistics.median(first_calls):>10.0f}" if first_calls else f"{'-':>10}"
    item = statistics.median(e["first_item"] for e in episodes)
    return (f"  {name:<16} {count['success']:>4}/{n} {count['timeout']:>5}/{n} {count['stray']:>5}/{n} "
            f"{call} {item:>10.0f}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/reproduce/craft"), help="the craft suite's runs")
    parser.add_argument("--tasks", nargs="+", default=["make-axe", "get-gold", "get-gem"])
    parser.add_argument("--worlds", type=int, default=30, help="evaluation worlds per run (the protocol's 30)")
    args = parser.parse_args()
    seeds = EVALUATION_SEEDS[: args.worlds]
    for task in args.tasks:
        stray = {recipe.output for recipe in RULES.recipes} - needed_items(task)
        runs = sorted(args.runs.glob(f"craft-{task}/ours/seed*/metrics.json"))
        if not runs:
            raise SystemExit(f"no finished ours runs of craft/{task} under {args.runs}")
        print(f"craft/{task}: {len(seeds)} evaluation worlds per run; stray crafts: "
              f"{', '.join(sorted(RULES.item_names[i] for i in stray))}")  # fmt: skip
        print(f"  {'agent':<16} {'success':>7} {'timeout':>7} {'stray':>7} {'1st call':>10} {'1st item':>10}")
        for metrics in runs:
            env, act, first_call = composed_agent(metrics.parent / "checkpoint")
            episodes, calls = [], []
            for seed in seeds:
                first_call[0] = None
                episodes.append(play(act, env, seed, stray))
                calls.append(episodes[-1]["end"] if first_call[0] is None else first_call[0])
            print(row(f"ours {metrics.parent.name}", episodes, calls))
        expert = CraftExpert(env)
        print(row("scripted expert", [play(expert.act, env, seed, stray) for seed in seeds]))


if __name__ == "__main__":
    main()
