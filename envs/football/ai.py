"""The built-in AI: plays any player that no agent controls, for either team, with GRF's 19 actions.

One decision for a whole team at a time, in numpy, in the team's own frame
(attacking +x).  Off the ball, players keep their role's place in a team
shape that slides with the ball; the nearest players press an opponent ball
carrier and chase a free ball; defenders lean towards the nearest attacker;
the goalkeeper guards the line between the ball and his goal.  On the ball,
the carrier shoots in range, passes to the most open teammate when an
opponent closes in, and otherwise dribbles towards goal around the nearest
opponent, sprinting in open space.

Difficulty (GRF's easy 0.05, medium 0.6, hard 0.95) interpolates the
parameters of ``football.toml``'s ``[ai]`` table: how often a player
re-decides (reaction time), the chance that a decision is a random move,
how far and how many players press, and the noise of passes and shots.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .engine import (
    DRIBBLE,
    HIGH_PASS,
    IDLE,
    LONG_PASS,
    MAX_TEAM,
    NORMAL,
    RELEASE_DIRECTION,
    RELEASE_SPRINT,
    RULES,
    SHORT_PASS,
    SHOT,
    SPRINT,
    FootballGame,
    FootballGames,
    NoiseStreams,
    Role,
    rule_arrays,
)

_AI = RULES["ai"]
DIFFICULTIES: dict[str, float] = dict(_AI["difficulty"])
_MARKERS = [Role[name] for name in _AI["markers"]]  # off the ball, these mark the nearest opponent
_RUNNERS = [Role[name] for name in _AI["runners"]]  # in possession, these run in behind
# Direction actions by octant of the angle (0, pi/4, ..., 7pi/4) in the team frame: right, bottom_right, ...
_OCTANT_ACTION = np.array([5, 6, 7, 8, 1, 2, 3, 4])
_ARRIVED = 0.012  # a player this close to his target stops
# The parameters as 0-d arrays (numpy combines them with arrays faster than Python numbers, to the same values).
_A = rule_arrays(_AI)
_0, _0F, _1F, _NOBODY = np.array(0), np.array(0.0), np.array(1.0), np.array(-1)
_SHAPE_X = tuple(np.array(x) for x in _AI["shape_x"])
_ARRIVED2, _SPRINT2, _LANE2 = (np.array(x**2) for x in (_ARRIVED, _AI["sprint_distance"], _AI["lane_width"]))
_IDLE, _SPRINT, _RELEASE_SPRINT, _RELEASE_DIRECTION, _DRIBBLE = (
    np.array(a) for a in (IDLE, SPRINT, RELEASE_SPRINT, RELEASE_DIRECTION, DRIBBLE)
)
_EPSILON = np.array(1e-9)
_QUARTER, _EIGHT = np.array(np.pi / 4), np.array(8)
_AIM = math.cos(math.pi / 8)  # a carrier passes once he faces his receiver this closely
_BOX = RULES["pitch"]["penalty_box"]


def direction_action(vectors: np.ndarray) -> np.ndarray:
    """The direction actions (1..8) nearest to the team-frame ``vectors`` (..., 2)."""
    return _direction(vectors[..., 0], vectors[..., 1])


def _direction(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    octant = np.rint(np.arctan2(y, x) / _QUARTER).astype(np.int64) % _EIGHT
    return _OCTANT_ACTION[octant]


@dataclass(frozen=True)
class AIParameters:
    difficulty: float
    reaction_steps: int
    decision_noise: float
    press_distance: float
    pressers: int
    pass_noise: float
    shot_noise: float
    shot_range: float

    @classmethod
    def at(cls, difficulty: float) -> AIParameters:
        if not 0.0 <= difficulty <= 1.0:
            raise ValueError(f"difficulty must be in [0, 1] (easy 0.05, medium 0.6, hard 0.95), got {difficulty}")

        def value(key: str) -> float:
            low, high = _AI[key]
            return float(low + (high - low) * difficulty)

        return cls(
            difficulty=difficulty,
            reaction_steps=max(1, round(value("reaction_steps"))),
            decision_noise=value("decision_noise"),
            press_distance=value("press_distance"),
            pressers=max(1, round(value("pressers"))),
            pass_noise=value("pass_noise"),
            shot_noise=value("shot_noise"),
            shot_range=value("shot_range"),
        )


class _Team:
    """What the AI reads of one team of a :class:`FootballGames`, made once (a game's roles never change)."""

    def __init__(self, games: FootballGames, team: int) -> None:
        self.games = games
        self.mine, self.theirs = games.team_slices[team], games.team_slices[1 - team]
        self.sign = 1.0 if team == 0 else -1.0
        self.sign_array = np.array(self.sign)
        roles = games.roles[self.mine]
        self.size, self.opponents = len(roles), self.theirs.stop - self.theirs.start
        keepers = np.flatnonzero(roles == Role.GK)
        self.keeper = int(keepers[0]) if len(keepers) else -1
        self.markers = np.flatnonzero(np.isin(roles, _MARKERS))  # off the ball, they mark the nearest opponent
        self.runners = np.flatnonzero(np.isin(roles, _RUNNERS))  # in possession, they run in behind
        self.start_x, self.start_y = games.start_frame[self.mine, 0].copy(), games.start_frame[self.mine, 1].copy()
        self.players = np.arange(self.mine.start, self.mine.stop)


class BuiltinAI:
    """The game's own players for one team at one difficulty: :meth:`act` gives every team player's action, in
    every game of a :class:`FootballGames` at once (each game's decisions its own: its state, its random numbers)."""

    def __init__(self, difficulty: float | str, team: int, seed: int | None = None, n_games: int = 1) -> None:
        level = DIFFICULTIES.get(difficulty, difficulty) if isinstance(difficulty, str) else difficulty
        if isinstance(level, str):
            raise ValueError(f"unknown difficulty {difficulty!r}; use one of {', '.join(DIFFICULTIES)} or a number")
        self.parameters = AIParameters.at(float(level))
        self.team = team
        self.n_games = n_games
        reaction = self.parameters.reaction_steps
        # Reaction time: a player re-decides every few steps, staggered: at a step s, those with (s + i) % r != 0
        # let their sticky actions run on.
        self._waiting = (np.arange(reaction)[:, None] + np.arange(MAX_TEAM)[None]) % reaction != 0
        self._side, self._other = np.array(team), np.array(1 - team)
        p = self.parameters
        limits = {"decision_noise": p.decision_noise, "shot_range": p.shot_range, "press_distance2": p.press_distance}
        limits["press_distance2"] **= 2
        self._limits = {key: np.array(value) for key, value in limits.items()}
        self._team: _Team | None = None
        self._noise: NoiseStreams | None = None  # made for the team's size at the first act
        self._seeds: list[int | None] = [seed] * n_games

    def seed(self, seed: int | None) -> None:
        """Seed a lone game's decisions (game 0's) from ``seed``."""
        self.seed_games([0], [seed])

    def seed_games(self, games: Iterable[int], seeds: Iterable[int | None]) -> None:
        """Seed game ``games[k]``'s decisions from ``seeds[k]``."""
        games, seeds = list(games), list(seeds)
        for game, seed in zip(games, seeds, strict=True):
            self._seeds[game] = seed
        if self._noise is not None:
            self._noise.seed(games, seeds)

    def _layout(self, games: FootballGames) -> _Team:
        if self._team is None or self._team.games is not games:
            self._team = _Team(games, self.team)
            if self._noise is None:
                size = self._team.size

                def draw(generator: np.random.Generator, steps: int) -> tuple[np.ndarray, np.ndarray]:
                    return generator.random((steps, size)), generator.integers(1, 9, (steps, size), dtype=np.int8)

                self._noise = NoiseStreams(self.n_games, draw)
                self._noise.seed(range(self.n_games), self._seeds)
        return self._team

    def configure(self, game: FootballGame | FootballGames, players: np.ndarray) -> None:
        """Give the AI's kick noise to ``players`` (world indices), the ones it plays."""
        game.extra_pass_noise[players] = self.parameters.pass_noise
        game.extra_shot_noise[players] = self.parameters.shot_noise

    def act(self, game: FootballGame | FootballGames) -> np.ndarray:
        """One action per player of the team (in the team's order): ``(players,)`` for a :class:`FootballGame`,
        ``(games, players)`` for a :class:`FootballGames`."""
        if isinstance(game, FootballGame):
            return self.act_all(game.games)[0]
        return self.act_all(game)

    def act_all(self, games: FootballGames) -> np.ndarray:
        """``(games, players)``: every game's decisions for the team."""
        if games.n_games != self.n_games:
            raise ValueError(f"this AI plays {self.n_games} games, not {games.n_games}")
        p, team = self.parameters, self._layout(games)
        keeper = team.keeper
        # Everything in the team's frame, x and y apart: (2, games, players).
        own_x, own_y = np.multiply(games.position[:, team.mine].transpose(2, 0, 1), team.sign_array, order="C")
        other_x, other_y = np.multiply(games.position[:, team.theirs].transpose(2, 0, 1), team.sign_array, order="C")
        ball = np.multiply(games.ball[:, :2].T, team.sign_array, order="C")  # (2, games)
        velocity = np.multiply(games.ball_velocity[:, :2].T, team.sign_array, order="C")
        ahead = ball + velocity * _A["ball_lead_steps"]  # where a free ball will be
        ball_x, ball_y = ball[0][:, None], ball[1][:, None]
        owner_team = games.owner_team

        # Off the ball: the team shape, sliding with the ball and leaning forward with possession.
        attacking = owner_team == self._side
        lean = (_A["possession_lean"] * attacking)[:, None]
        back, front = _SHAPE_X  # (np.minimum and np.maximum: np.clip's wrapper costs more than the sum)
        target_x = np.minimum(np.maximum(team.start_x + _A["line_shift"] * (ball_x + lean), back), front)
        target_y = team.start_y + _A["shape_follow_y"] * (ball_y - team.start_y)
        carrying = attacking.nonzero()[0]
        if len(carrying) and team.opponents >= 2 and len(team.runners):
            # The forwards run in behind: up to the opponents' last line (staying onside), ahead of the ball.
            a = carrying
            line = np.maximum(np.sort(other_x[a], axis=1)[:, -2], ball[0, a])
            reach = np.minimum(line - _A["onside_margin"], ball[0, a] + _A["run_ahead"])
            target_x[a[:, None], team.runners] = np.maximum(target_x[a[:, None], team.runners], reach[:, None])
        defending = (owner_team == self._other).nonzero()[0]
        if len(defending):
            self._defend(defending, own_x, own_y, other_x, other_y, ball_x, ball_y, target_x, target_y)
        free = owner_team == _NOBODY
        loose = free.nonzero()[0]
        if len(loose):  # the nearest to where the ball will be chases it
            f = loose
            ahead_x, ahead_y = own_x[f] - ahead[0, f, None], own_y[f] - ahead[1, f, None]
            ahead2 = ahead_x * ahead_x + ahead_y * ahead_y
            if keeper >= 0:
                ahead2[:, keeper] = np.inf
            kicker = games.last_toucher[f] - team.mine.start
            passer = ((kicker >= 0) & (kicker < team.size) & (games.last_touch_team[f] == self.team)).nonzero()[0]
            ahead2[passer, kicker[passer]] = np.inf  # not the passer after his own pass
            chaser = ahead2.argmin(axis=1)
            target_x[f, chaser], target_y[f, chaser] = ahead[0, f], ahead[1, f]
        waiting = self._waiting[games.steps % p.reaction_steps, : team.size] if p.reaction_steps > 1 else None
        if keeper >= 0 and (waiting is None or not waiting[:, keeper].all()):  # (a waiting keeper's target is idle)
            self._keep_goal(games, keeper, own_x, own_y, ball, velocity, ahead, free, target_x, target_y)

        offset_x, offset_y = target_x - own_x, target_y - own_y
        distance2 = offset_x * offset_x + offset_y * offset_y
        want = np.where(distance2 > _ARRIVED2, _direction(offset_x, offset_y), _0)
        # Set the wanted direction first; once it is set, switch sprint on or off as wanted.
        sprint, sprinting = distance2 > _SPRINT2, games.sprinting[:, team.mine]
        toggle = np.where(sprint == sprinting, _IDLE, np.where(sprint, _SPRINT, _RELEASE_SPRINT))
        actions = np.where(
            games.direction[:, team.mine] != want, np.where(want == _0, _RELEASE_DIRECTION, want), toggle
        )
        if len(carrying):
            index = games.owner[carrying] - team.mine.start
            if waiting is not None:  # only a carrier who decides now
                deciding = ~waiting[carrying, index]
                carrying, index = carrying[deciding], index[deciding]
            if len(carrying):
                actions[carrying, index] = self._carry(games, team, carrying, index, own_x, own_y, other_x, other_y)
        if waiting is not None:  # in between his decisions, a player's sticky actions run on
            actions[waiting] = IDLE
        if self.parameters.decision_noise > 0:
            draws, moves = self._noise.at(games.steps)
            noisy = draws < self._limits["decision_noise"]
            actions[noisy] = moves[noisy]
        return actions

    def _defend(
        self, d: np.ndarray, own_x: np.ndarray, own_y: np.ndarray, other_x: np.ndarray, other_y: np.ndarray,
        ball_x: np.ndarray, ball_y: np.ndarray, target_x: np.ndarray, target_y: np.ndarray,
    ) -> None:  # fmt: skip
        """The opponents have the ball (in games ``d``): the markers lean towards the nearest attacker, and the
        nearest players press the carrier."""
        team, rows = self._team, d[:, None]
        if len(team.markers):
            gap_x = own_x[rows, team.markers][:, :, None] - other_x[d][:, None]
            gap_y = own_y[rows, team.markers][:, :, None] - other_y[d][:, None]
            nearest = (gap_x * gap_x + gap_y * gap_y).argmin(axis=2)
            weight = _A["marking"]
            mark_x = other_x[rows, nearest] - _A["goal_side"]
            target_x[rows, team.markers] = (1 - weight) * target_x[rows, team.markers] + weight * mark_x
            target_y[rows, team.markers] = (1 - weight) * target_y[rows, team.markers] + weight * other_y[rows, nearest]
        to_x, to_y = own_x[d] - ball_x[d], own_y[d] - ball_y[d]
        to_ball2 = to_x * to_x + to_y * to_y
        if team.keeper >= 0:
            to_ball2[:, team.keeper] = np.inf  # the keeper neither presses nor chases outside his box
        order = to_ball2.argsort(axis=1)[:, : self.parameters.pressers]
        chasing = to_ball2[np.arange(len(d))[:, None], order] < self._limits["press_distance2"]
        chasing[:, 0] |= ~chasing.any(axis=1)  # someone steps up
        games, column = chasing.nonzero()
        pressers = order[games, column]
        target_x[d[games], pressers] = ball_x[d[games], 0] - _A["presser_goal_side"]
        target_y[d[games], pressers] = ball_y[d[games], 0]

    @staticmethod
    def _keep_goal(
        games: FootballGames, keeper: int, own_x: np.ndarray, own_y: np.ndarray, ball: np.ndarray,
        velocity: np.ndarray, ahead: np.ndarray, free: np.ndarray, target_x: np.ndarray, target_y: np.ndarray,
    ) -> None:  # fmt: skip
        """The goalkeeper guards the line between the ball and his goal, comes for a loose ball in his box and, once
        he has read a shot, runs to where it crosses his line."""
        ball_x, ball_y = ball
        line = _A["keeper_line"] / np.maximum(np.hypot(ball_x + _1F, ball_y), _EPSILON)
        width = _A["keeper_width"]
        slow = np.hypot(velocity[0], velocity[1]) < RULES["kicks"]["fast_ball"]
        loose = free & slow & (ball_x < -_BOX[0]) & (np.abs(ball_y) < _BOX[1])  # he comes for a loose ball in his box
        keep_x = np.where(loose, ahead[0], -_1F + (ball_x + _1F) * line)
        keep_y = np.where(loose, ahead[1], np.minimum(np.maximum(ball_y * line, -width), width))
        shot = free & ~slow & (velocity[0] < _0F)  # a shot, or a hard ball towards his goal
        if shot.any():
            here_x, here_y = own_x[:, keeper], own_y[:, keeper]
            unread = shot & (games.flight_steps < _A["keeper_reaction_steps"])
            crossing = ball_y + velocity[1] * np.maximum((here_x - ball_x) / np.where(shot, velocity[0], -1.0), 0.0)
            # not read yet: he stands (and can dive, his reach); then he runs to where it crosses his line
            keep_x = np.where(shot, here_x, keep_x)
            keep_y = np.where(unread, here_y, np.where(shot, crossing, keep_y))
        target_x[:, keeper], target_y[:, keeper] = keep_x, keep_y

    def _carry(
        self, games: FootballGames, team: _Team, rows: np.ndarray, index: np.ndarray, own_x: np.ndarray,
        own_y: np.ndarray, other_x: np.ndarray, other_y: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """The ball carriers' actions (``index`` into the team, in games ``rows``): shoot, pass when pressed or
        (in his own half) a teammate is clearly better placed, or dribble on."""
        carriers = np.arange(len(rows))
        me_x, me_y = own_x[rows, index], own_y[rows, index]
        player = team.players[index]
        normal = games.mode[rows] == NORMAL
        to_goal = np.hypot(_1F - me_x, me_y)
        shoot = (to_goal < self._limits["shot_range"]) & normal
        if shoot.all():
            return np.full(len(rows), SHOT)
        mates_x, mates_y, other_x, other_y = own_x[rows], own_y[rows], other_x[rows], other_y[rows]
        gap_x, gap_y = mates_x[:, :, None] - other_x[:, None], mates_y[:, :, None] - other_y[:, None]
        gaps2 = gap_x * gap_x + gap_y * gap_y  # squared distances: carriers x own players x opponents
        ahead_x, ahead_y = other_x - me_x[:, None], other_y - me_y[:, None]  # (carriers, opponents)
        gaps = np.sqrt(gaps2[carriers, index])
        has_opponents = team.opponents > 0
        cap = _A["space_cap"]
        actions = np.where(shoot, SHOT, IDLE)
        decided = shoot
        if team.size > 1:
            space = np.sqrt(gaps2.min(axis=2)) if has_opponents else np.full(mates_x.shape, cap)
            value = np.minimum(space, cap) + _A["advance_weight"] * (mates_x - me_x[:, None])
            value[carriers, index] = -np.inf
            own_space = np.minimum(gaps.min(axis=1), cap) if has_opponents else np.full(len(rows), cap)
            pressed = ((gaps < _A["pressure_distance"]) & (ahead_x > -0.01)).any(axis=1)
            # A pass is looked for when pressed, at a set piece, or in his own half where a teammate may be clearly
            # better placed (build up; upfield he goes direct).
            margin = own_space + _A["pass_margin"]
            looking = ~shoot & (pressed | ~normal | ((me_x < 0) & (value.max(axis=1) > margin)))
            if looking.any():
                lanes = self._open_lanes(me_x, me_y, mates_x, mates_y, ahead_x, ahead_y, has_opponents)
                value[~lanes] = -np.inf  # a pass an opponent would cut out
                best = value.argmax(axis=1)
                best_value = value[carriers, best]
                better = (best_value > margin) & (me_x < 0)
                passing = looking & ((np.isfinite(best_value) & (pressed | better)) | ~normal)
                if passing.any():
                    offset_x, offset_y = mates_x[carriers, best] - me_x, mates_y[carriers, best] - me_y
                    distance = np.hypot(offset_x, offset_y)
                    facing = games.facing[rows, player] * team.sign
                    turn = offset_x * facing[:, 0] + offset_y * facing[:, 1] < _AIM * distance
                    short, long = RULES["kicks"]["short_pass_range"], _A["long_pass_range"]
                    kick = np.where(distance < short, SHORT_PASS, np.where(distance < long, LONG_PASS, HIGH_PASS))
                    # he turns towards the receiver first
                    actions = np.where(passing, np.where(turn, _direction(offset_x, offset_y), kick), actions)
                    decided = decided | passing
        heading_x = (_1F - me_x) / np.maximum(to_goal, _EPSILON)
        heading_y = -me_y / np.maximum(to_goal, _EPSILON)
        if has_opponents:
            near = gaps.argmin(axis=1)
            near_gap, near_x, near_y = gaps[carriers, near], ahead_x[carriers, near], ahead_y[carriers, near]
            side = np.sign(near_y)
            dodging = (near_gap < _A["dodge_distance"]) & (near_x > 0)  # veer away from an opponent ahead
            heading_y = np.where(dodging, heading_y - _A["dodge"] * np.where(side == 0, 1.0, side), heading_y)
            open_space = near_gap > _A["open_space"]
        else:
            open_space = np.ones(len(rows), dtype=bool)
        wanted = _direction(heading_x, heading_y)
        sprinting, dribbling = games.sprinting[rows, player], games.dribbling[rows, player]
        toggle = np.where(open_space, _SPRINT, _RELEASE_SPRINT)  # sprint in open space
        settled = np.where(~open_space & ~dribbling, _DRIBBLE, _IDLE)  # else dribble
        dribble = np.where(
            games.direction[rows, player] != wanted, wanted, np.where(open_space != sprinting, toggle, settled)
        )
        return np.where(decided, actions, dribble)

    @staticmethod
    def _open_lanes(
        me_x: np.ndarray, me_y: np.ndarray, mates_x: np.ndarray, mates_y: np.ndarray, ahead_x: np.ndarray,
        ahead_y: np.ndarray, has_opponents: bool,
    ) -> np.ndarray:  # fmt: skip
        """Per carrier and teammate, whether no opponent (at ``ahead`` from the carrier) stands within
        ``lane_width`` of the ball's path to him."""
        if not has_opponents:
            return np.ones(mates_x.shape, dtype=bool)
        path_x, path_y = (mates_x - me_x[:, None])[:, None], (mates_y - me_y[:, None])[:, None]  # (carriers, 1, mates)
        length2 = np.maximum(path_x * path_x + path_y * path_y, 1e-12)
        relative_x, relative_y = ahead_x[:, :, None], ahead_y[:, :, None]  # (carriers, opponents, 1)
        t = np.minimum(np.maximum((relative_x * path_x + relative_y * path_y) / length2, _0F), _1F)
        miss_x, miss_y = relative_x - t * path_x, relative_y - t * path_y
        return (miss_x * miss_x + miss_y * miss_y > _LANE2).all(axis=1)
