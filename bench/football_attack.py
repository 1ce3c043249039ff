"""What the learned football attack (ours', ovi's) had to learn from, and what it chooses in the game.

    python bench/football_attack.py [--runs runs/reproduce/football] [--tasks easy medium hard]

Ours and the bottom-up baseline (ovi) learn level 2 ("attack": charge, maintain possession or shoot)
in the attack task's env, whose episodes start at the team's kickoff and end at a goal or when the
ball is lost; level 1 calls it in full games.  Per difficulty this prints:

- the attack task as the learner meets it: goals in ATTACKS attacks from the kickoff, played by the
  scripted attack (the paper's composition of the three templates) and by uniformly random choices
  among them, and their mean length in steps;
- where the scripted expert's goals come from in full games: for each goal, the steps since the
  team won the ball and the ball's x (the opponents' goal is at x = 1) at that moment;
- for each finished ``ours`` and ``ovi`` run under RUNS (``ot-bench reproduce football`` leaves them
  there, checkpoints included), full games played by its composed agent (greedy, as evaluated): the
  options its learned attack picks whenever the team has the ball, with the ball near the
  opponents' goal (x > 0.75) and elsewhere, and the score.
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np

from ot_bench.baselines import LEARNERS
from ot_bench.envs.football.expert import FootballExpert
from ot_bench.envs.football.team import FootballTeamEnv, task_name
from ot_bench.envs.football.templates import ATTACK_PHASES
from ot_bench.registry import resolve
from ot_bench.rollout import Step, rollout
from ot_bench.wrappers import OptionTemplateWrapper

NEAR_GOAL = 0.75


def attack_goals(difficulty: str, choose: Callable[[OptionTemplateWrapper], int], attacks: int) -> tuple[int, int]:
    """Goals and steps in ``attacks`` attack-task episodes (world seeds 0, 1, ...), each option chosen by
    ``choose``."""
    attack = task_name(difficulty, "attack")
    world, _ = resolve(f"football/{difficulty}")
    env = OptionTemplateWrapper(gym.make(world.env_id(attack)), f"football/{difficulty}", 2)
    episodes = list(rollout([env], lambda episode, env: lambda observation: choose(env), range(attacks)))
    return sum(episode.success for episode in episodes), sum(episode.steps for episode in episodes)


def attacks_from_kickoff(difficulty: str, choose: Callable[[OptionTemplateWrapper], int], attacks: int) -> str:
    """Goals and mean length of ``attacks`` attack-task episodes, each option chosen by ``choose``."""
    goals, steps = attack_goals(difficulty, choose, attacks)
    return f"{goals}/{attacks} goals, {steps / attacks:.0f} steps an attack"


def expert_goals(difficulty: str, games: int) -> list[tuple[int, float]]:
    """(steps since the team won the ball, ball x then) for each goal of the scripted expert in ``games`` games."""
    return [goal for seed in range(games) for goal in _expert_game_goals(difficulty, seed)]


def _expert_game_goals(difficulty: str, seed: int) -> list[tuple[int, float]]:
    env = FootballTeamEnv(difficulty)
    expert, won, goals = FootballExpert(env), {"had_ball": True, "at": 0, "x": 0.0}, []

    def act(observation: object) -> object:
        if env.in_possession() and not won["had_ball"]:
            won.update(at=env.game.steps, x=float(env.game.ball[0]))
        won["had_ball"] = env.in_possession()
        return expert.act()

    def scored(step: Step) -> None:
        if step.info["score"][0] > len(goals):
            goals.append((env.game.steps - won["at"], won["x"]))

    next(rollout([env], lambda episode, env: act, [seed], scored))
    return goals


def attack_choices(learner_name: str, checkpoint: Path, games: int) -> tuple[Counter, Counter, list[tuple[int, int]]]:
    """The learned attack's picks with the ball near the opponents' goal and elsewhere, in ``games`` full games
    of the run's composed agent, and their scores."""
    learner = LEARNERS[learner_name].load(checkpoint)
    root = learner.hierarchy.root
    env = gym.make(learner.world.env_id(root), **learner.config["env"])
    attack = learner.level_policies(env)[learner.hierarchy.node(root).subtasks[0]]
    agent, world = learner.policy(env), env.unwrapped
    near, elsewhere = Counter(), Counter()

    def act(observation: object) -> object:
        if world.in_possession():
            picks = near if world.game.ball[0] > NEAR_GOAL else elsewhere
            picks[ATTACK_PHASES[attack(observation)]] += 1
        return agent.act(observation)

    scores = [tuple(episode.info["score"]) for episode in rollout([env], lambda episode, env: act, range(games))]
    return near, elsewhere, scores


def shares(picks: Counter) -> str:
    total = sum(picks.values())
    return ", ".join(f"{name} {count}/{total}" for name, count in picks.most_common()) or "never had the ball"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/reproduce/football"), help="the football suite's runs")
    parser.add_argument("--tasks", nargs="+", default=["easy", "medium", "hard"], choices=["easy", "medium", "hard"])
    parser.add_argument("--attacks", type=int, default=60, help="attack-task episodes per chooser")
    parser.add_argument("--games", type=int, default=2, help="full games per agent")
    args = parser.parse_args()
    rng = np.random.default_rng(0)

    def scripted(env: OptionTemplateWrapper) -> int:
        return FootballExpert(env).act()

    def uniform(env: OptionTemplateWrapper) -> int:
        return int(rng.integers(env.action_space.n))

    for difficulty in args.tasks:
        print(f"football/{difficulty}")
        for name, choose in (("scripted attack", scripted), ("random options", uniform)):
            figures = attacks_from_kickoff(difficulty, choose, args.attacks)
            print(f"  attack task from the kickoff, {name + ':':<16} {figures}")
        goals = expert_goals(difficulty, args.games)
        listed = ", ".join(f"{steps} steps after winning it at x {x:.2f}" for steps, x in goals) or "none"
        print(f"  scripted expert, {args.games} games, {len(goals)} goals: {listed}")
        for learner in ("ours", "ovi"):
            for metrics in sorted(args.runs.glob(f"football-{difficulty}/{learner}/seed*/metrics.json")):
                near, elsewhere, scores = attack_choices(learner, metrics.parent / "checkpoint", args.games)
                played = ", ".join(f"{ours}-{theirs}" for ours, theirs in scores)
                print(f"  {learner} {metrics.parent.name}: scores {played}; its attack picks, "
                      f"x > {NEAR_GOAL}: {shares(near)}; elsewhere: {shares(elsewhere)}")  # fmt: skip


if __name__ == "__main__":
    main()
