"""The Gymnasium team env: one agent controls all players of the left team against the built-in AI.

:class:`TeamPlay` is what the env does, for any number of games at once;
:class:`FootballTeamEnv` plays one game with it, and
:class:`~ot_bench.envs.football.vector.FootballVectorEnv` many.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ot_bench.validation import InvalidActionError, check_render_mode

from .ai import DIFFICULTIES
from .engine import ACTIONS, LEFT, RIGHT, FootballGame, Role, Scenario, StepEvents, scenario_names
from .match import Match
from .observation import Observer, observation_space, raw_row
from .render import rgb_frame

TASK_KINDS = ("game", "attack")
CONTROLS = ("team", "player")


def task_name(difficulty: str, kind: str = "game") -> str:
    """``"easy"`` (win the game) or ``"easy-attack"`` (score from possession), the world's task names."""
    return difficulty if kind == "game" else f"{difficulty}-{kind}"


ACADEMY_PREFIX = "academy-"


def academy_task(scenario: str) -> str:
    """GRF's academy scenario as a task: ``"academy_3_vs_1_with_keeper"`` -> ``"academy-3-vs-1-with-keeper"``."""
    return scenario.replace("_", "-")


ACADEMY_TASKS = tuple(academy_task(name) for name in scenario_names() if name.startswith("academy_"))


def academy_scenario(task: str) -> str:
    """``"academy-3-vs-1-with-keeper"`` -> the scenario ``"academy_3_vs_1_with_keeper"``."""
    return task.replace("-", "_")


class TeamPlay:
    """The team env's game for ``n_games`` games at once: the match, the left team's observations, the checks on
    the agent's actions, the rewards, ends and infos (arrays with the games first).  The arguments are
    :class:`FootballTeamEnv`'s."""

    def __init__(
        self,
        n_games: int = 1,
        difficulty: float | str = "easy",
        scenario: str = "full_game",
        task: str = "game",
        observation_type: str = "simple115",
        rewards: str = "scoring",
        teammate_difficulty: float | str = 1.0,
        control: str = "team",
    ) -> None:
        if task not in TASK_KINDS:
            raise ValueError(f"unknown football task {task!r}; use one of {', '.join(TASK_KINDS)}")
        if control not in CONTROLS:
            raise ValueError(f"unknown control {control!r}; use one of {', '.join(CONTROLS)}")
        ends = frozenset({"goal", "possession"}) if task == "attack" else None
        spec = Scenario.load(scenario)
        n = len(spec.left)
        controlled = n if control == "team" else 1
        self.match = Match(spec, difficulty, (controlled, 0), rewards, teammate_difficulty, ends=ends, n_games=n_games)
        self.games = self.match.games
        self.kind, self.control = task, control
        level = (
            difficulty
            if isinstance(difficulty, str)
            else next((name for name, value in DIFFICULTIES.items() if value == difficulty), f"{difficulty:g}")
        )
        academy = academy_task(scenario)
        self.task_name = academy if academy in ACADEMY_TASKS else task_name(level, task)
        self.observer = Observer(self.games, LEFT, observation_type)
        self.observation_space = observation_space(observation_type, n, self.games.n_right)
        self.action_space = (
            spaces.MultiDiscrete([len(ACTIONS)] * n) if control == "team" else spaces.Discrete(len(ACTIONS))
        )
        roles = [Role(role).name for role in self.games.roles[:n]]  # errors say "player 3 (LB)"
        self.names = [f"player {i} ({r})" for i, r in enumerate(roles)] if control == "team" else ["active player"]
        self.controlled = controlled
        self._none = np.zeros((self.games.n_games, 0), dtype=np.int64)

    def observe(self) -> Any:
        """Every game's observation (of its active player: ball carrier, else nearest the ball)."""
        return self.observer.observe_all(self.games.active_players(LEFT) - self.games.team_slices[LEFT].start)

    def play(self, actions: np.ndarray, playing: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, StepEvents]:
        """One step of every game (of those ``playing``) with the agent's ``(games, controlled)`` actions (checked):
        the left team's rewards, which games ended, and the events."""
        events, rewards = self.match.step_games(actions, self._none, playing)
        return rewards[:, LEFT], self.games.done.copy(), events

    def infos(self, events: StepEvents | None = None, ended: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Every game's info: ``score``, ``goal_difference``, ``game_mode`` and, after a step, ``goal`` and
        ``is_success`` (a won game, or in an attack a goal scored; false until the game ``ended``)."""
        score = self.games.score
        difference = score[:, LEFT] - score[:, RIGHT]
        info = {"score": score.copy(), "goal_difference": difference, "game_mode": self.games.mode.copy()}
        if events is not None:
            info["goal"] = events.goal.copy()
            success = events.goal == LEFT if self.kind == "attack" else difference > 0
            info["is_success"] = success & ended
        return info


class FootballTeamEnv(gym.Env):
    """Football, 11 vs 11: the agent plays the whole left team against the built-in AI (the paper's setting).

    ## Description

    The game of :mod:`ot_bench.envs.football.env` (its module card has the
    rules), from the left team's side, every left player driven by the one
    agent.  ``task="game"`` plays the full game (3000 steps); ``task="attack"``
    is the hierarchy's second level: it starts with the team's kickoff and ends
    when the team scores or loses the ball (a pass in flight is still the
    team's), so a policy learns to score from possession.

    ## Action Space

    ``MultiDiscrete([19] * 11)``: one GRF action per player, in the scenario's
    order (GK, CB, CB, LB, RB, DM, CM, LM, AM, RM, CF).  With
    ``control="player"``: ``Discrete(19)``, the action of the team's active
    player alone, the built-in AI playing his teammates (GRF's single-agent
    setting, the flat baselines' of the paper's Table 9).

    ## Observation Space

    ``"simple115"`` (default): ``Box(-2, 2, (115,), float32)``, the team's
    vector with its active player (ball carrier, else nearest the ball) set;
    ``"raw"``: GRF's raw dict; ``"ownership"``: ``Box(0, 1, (3,))``, ball
    ownership one-hot (none, us, them), what the paper's level 1 sees.

    ## Rewards

    +1 per goal scored, -1 per goal conceded; ``rewards="scoring,checkpoints"``
    adds GRF's checkpoint shaping.

    ## Starting State

    The left team's kickoff from the 4-2-3-1 (or the scenario's positions);
    with ``reset(options={"state": env.snapshot()})``, the game where the
    snapshot was taken (an attack then ends when the team that has the ball
    there loses it).

    ## Episode End

    Terminated at full time (3000 steps) or, for ``task="attack"``, at a goal
    or when the ball is lost; an academy scenario at its own ends (GRF's: a
    goal, the ball out of play, a change of possession, 400 steps).  ``info``
    has ``score``, ``goal_difference``, ``game_mode`` and, at the end,
    ``is_success``: a won game (in an academy scenario: a goal scored), or a
    goal for ``task="attack"``.

    ## Arguments

    ``difficulty`` ("easy", "medium", "hard" or a number in [0, 1]),
    ``scenario`` ("full_game" or one of GRF's academy scenarios, ``scenarios.toml``), ``task``
    ("game", "attack"), ``observation_type``, ``rewards``, ``render_mode``
    ("rgb_array"), ``teammate_difficulty`` (the AI of the players the agent does
    not drive), ``control`` ("team": all 11 players; "player": the active one).
    Registered as ``ot_bench/FootballTeam-{Easy,Medium,Hard}-v2`` (and ``-Attack-``), and each academy
    scenario as ``ot_bench/FootballAcademy-NAME-v2`` (``FootballAcademy-3Vs1WithKeeper-v2``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        difficulty: float | str = "easy",
        scenario: str = "full_game",
        task: str = "game",
        observation_type: str = "simple115",
        rewards: str = "scoring",
        render_mode: str | None = None,
        teammate_difficulty: float | str = 1.0,
        control: str = "team",
    ) -> None:
        check_render_mode(render_mode, self.metadata)
        play = TeamPlay(1, difficulty, scenario, task, observation_type, rewards, teammate_difficulty, control)
        self._attach(play, 0, render_mode)

    @classmethod
    def of_game(cls, play: TeamPlay, index: int, render_mode: str | None = None) -> FootballTeamEnv:
        """Game ``index`` of ``play``'s games as a team env of its own (:class:`FootballTeamEnvs` makes them)."""
        check_render_mode(render_mode, cls.metadata)
        env = cls.__new__(cls)
        env._attach(play, index, render_mode)
        return env

    def _attach(self, play: TeamPlay, index: int, render_mode: str | None) -> None:
        self.play, self.index = play, index
        self.match, self.kind, self.control, self.task_name = play.match, play.kind, play.control, play.task_name
        self.game = play.match.game if play.games.n_games == 1 else FootballGame(games=play.games, index=index)
        self.observer = play.observer
        self.observation_space, self.action_space = play.observation_space, play.action_space
        self.render_mode = render_mode
        self._raw = play.observer.kind == "raw"
        self._idle = np.zeros(play.controlled, dtype=np.int64)
        self._names = play.names

    @property
    def elapsed_steps(self) -> int:
        return self.game.steps

    @property
    def team_ai(self):
        """The built-in AI at the teammates' difficulty, for templates that play as the game would."""
        return self.match.ais[LEFT]

    def in_possession(self) -> bool:
        """The left team has the ball: it holds it, or the ball is in flight from its last touch."""
        game = self.game
        return game.owner_team == LEFT or (game.owner < 0 and game.last_touch_team == LEFT)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        """A new episode from ``seed``: the kickoff (or the scenario's start), or with ``options={"state": s}``
        the game where :meth:`snapshot` took ``s``, from there on with ``seed``'s random numbers."""
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        state = (options or {}).get("state")
        if state is not None:  # checked before the reset: a refused state leaves the game as it was
            self.play.games.check_snapshot(state)
        self.match.reset_games([self.index], [seed])
        if state is not None:
            self.play.games.restore(self.index, state)
        return self._observe(self.play.observe()), self._info()

    def snapshot(self) -> dict[str, np.ndarray]:
        """The game's state now (players, ball, sticky actions, set piece, clock and score), for
        ``reset(options={"state": ...})``: an episode that starts where this one is."""
        return self.play.games.snapshot(self.index)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        return self._play(self.checked(action))

    def checked(self, action: Any) -> np.ndarray:
        """``action`` as the controlled players' action ids, or an error naming what is wrong."""
        actions = np.asarray(action)
        if self.control == "player":  # one id (or a one-element array) for the active player
            if actions.size != 1:
                valid = f"0..{len(ACTIONS) - 1}"
                raise InvalidActionError(f"the active player takes one action id in {valid}, got {action!r}")
            actions = actions.reshape(1)
        return self.match.check_actions(LEFT, actions, self._names)

    def idle_action(self) -> Any:
        """The action of doing nothing: every controlled player idle."""
        return self._idle.copy() if self.control == "team" else 0

    def instant_step(self, outcome: Any) -> tuple[Any, float, bool, bool, dict]:
        """One step of doing nothing (:meth:`idle_action`): football templates are controllers, never granted."""
        if outcome is not None:
            raise ValueError(f"football grants nothing; got {outcome!r}")
        return self._play(self._idle)

    def _play(self, actions: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        return play_together([self], [actions])[0]

    def _outcome(self, observations: Any, rewards: np.ndarray, ended: np.ndarray, events: StepEvents) -> tuple:
        """This game's step as ``step`` returns it, from the batch's step."""
        terminated = bool(ended[self.index])
        info = self._info()
        info["goal"] = goal = int(events.goal[self.index])
        if terminated:
            info["is_success"] = bool(goal == LEFT) if self.kind == "attack" else info["goal_difference"] > 0
        return self._observe(observations), float(rewards[self.index]), terminated, False, info

    def _observe(self, observations: Any) -> Any:
        return raw_row(observations, self.index) if self._raw else observations[self.index]

    def _info(self) -> dict:
        left, right = self.game.score.tolist()
        return {"score": (left, right), "goal_difference": left - right, "game_mode": self.game.mode}

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return rgb_frame(self.game)


def play_together(envs: list[FootballTeamEnv], actions: list[np.ndarray]) -> list[tuple[Any, float, bool, bool, dict]]:
    """One step of each of ``envs`` (games of one batch, each with its checked ``actions``) in one step of the
    batch; each env's step as its ``step`` would return it.  The batch's other games wait."""
    play = envs[0].play
    n_games = play.games.n_games
    for env in envs:
        if env.play is not play:
            raise ValueError("play_together steps games of one batch only")
        if env.game.done:
            raise RuntimeError(f"game {env.index}: the episode is over; call reset()")
    if n_games == 1:
        given, playing = actions[0][None], None
    else:
        given, playing = np.zeros((n_games, play.controlled), dtype=np.int64), np.zeros(n_games, dtype=bool)
        indices = [env.index for env in envs]
        given[indices], playing[indices] = actions, True
        playing = None if playing.all() else playing
    rewards, ended, events = play.play(given, playing)
    observations = play.observe()
    return [env._outcome(observations, rewards, ended, events) for env in envs]


class FootballTeamEnvs(Sequence[FootballTeamEnv]):
    """``num_envs`` team envs (:class:`FootballTeamEnv`, the same arguments), each one game of a batch, that
    :func:`~ot_bench.rollout.rollout` steps together (``step_many``): each plays as a lone env with the same seeds
    and actions, and a round of steps costs about one step of the batch.  Envs are stepped alone too."""

    def __init__(self, num_envs: int, render_mode: str | None = None, **arguments: Any) -> None:
        self.play = TeamPlay(num_envs, **arguments)
        self.envs = [FootballTeamEnv.of_game(self.play, index, render_mode) for index in range(num_envs)]

    def __len__(self) -> int:
        return len(self.envs)

    def __getitem__(self, index: int) -> FootballTeamEnv:  # type: ignore[override]
        return self.envs[index]

    def step_many(self, indices: Sequence[int], actions: Sequence[Any]) -> list[tuple[Any, float, bool, bool, dict]]:
        """``envs[i].step(a)`` for each ``i``, ``a`` of ``indices``, ``actions``, in one step of the batch."""
        envs = [self.envs[index] for index in indices]
        return play_together(envs, [env.checked(action) for env, action in zip(envs, actions, strict=True)])

    def close(self) -> None:
        for env in self.envs:
            env.close()
