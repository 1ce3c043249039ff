"""The scripted football policy: attack when the team has the ball, else defend, at any level."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import gymnasium as gym
import numpy as np

from ot_bench.rollout import rollout
from ot_bench.wrappers import OptionTemplateWrapper

from .match import Match
from .stats import MatchStats
from .team import FootballTeamEnv
from .templates import ATTACK_PHASES, attack_phase, play


class FootballExpert:
    """The paper's composition of the templates; on an :class:`OptionTemplateWrapper` it picks that level's template.

    Raw team env: the 11 players' actions.  Level 1: 0 (attack) when the
    team has the ball, else 1 (defend).  Level 2: shoot (2) within 0.25 of
    the goal, charge (0) from x >= 0.5, else maintain possession (1).
    """

    def __init__(self, env: gym.Env) -> None:
        self.env: FootballTeamEnv = env.unwrapped
        self.node = env.node if isinstance(env, OptionTemplateWrapper) else None

    def act(self, observation: Any = None) -> Any:
        if self.node is None:
            return play(self.env)
        if self.node.task == self.env.task_name and "-" not in self.node.task:
            return 0 if self.env.in_possession() else 1
        return ATTACK_PHASES.index(attack_phase(self.env))

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        return np.asarray(self.act(observation)), None


def play_match(left: str, right: str, seed: int) -> MatchStats:
    """One full game against the ``right`` AI (a difficulty), and both teams' match statistics.

    ``left`` is a difficulty (the built-in AI plays both teams), ``"scripted"``
    (the attack/defend policy plays the team env) or ``"random"`` (uniform
    random actions for all 11 players).
    """
    if left in ("scripted", "random"):
        env, rng = FootballTeamEnv(right), np.random.default_rng(seed)

        def act(observation: Any) -> Any:
            return play(env) if left == "scripted" else rng.integers(0, 19, 11)

        next(rollout([env], lambda episode, env: act, [seed]))
        return env.match.stats
    match, nothing = Match("full_game", right, (0, 0), teammate_difficulty=left), np.zeros(0, dtype=np.int64)
    match.reset(seed)
    while not match.game.done:
        match.step(nothing, nothing)
    return match.stats


def goal_differences(left: str, right: str, seeds: Iterable[int]) -> list[int]:
    """The left side's goal difference in full games against the ``right`` AI, one per seed (see
    :func:`play_match` for ``left``)."""
    differences = []
    for seed in seeds:
        teams = play_match(left, right, seed).teams
        differences.append(teams[0].goals - teams[1].goals)
    return differences
