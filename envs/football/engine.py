"""The football game: pitch, players, ball and rules on pymunk.  No RL API, no AI: it plays the actions it is given.

Every player takes one of Google Research Football's 19 actions each step
(:data:`ACTIONS`), with GRF's sticky semantics: a direction, sprint and
dribble stay on until released.  Actions are read in the player's team frame
(every team attacks towards x = +1 in its own frame), so the same policy
plays on both sides.  Players are pymunk circles that push each other; the
ball is a pymunk body that bounces off the goal posts and rolls with
friction, with a simulated height for lofted passes and shots (a ball in the
air cannot be controlled until it comes down).

State lives in numpy arrays, players ``0 .. n_left - 1`` on the left team
(attacking +x) and the rest on the right.  The game is deterministic given
the seed of :meth:`FootballGame.reset`.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np
import pymunk
import pymunk.batch

from ot_bench.data import load_toml

_HERE = Path(__file__).parent
RULES: dict[str, Any] = load_toml(_HERE / "football.toml")
SCENARIO_DATA: dict[str, Any] = load_toml(_HERE / "scenarios.toml")

ACTIONS = (
    "idle", "left", "top_left", "top", "top_right", "right", "bottom_right", "bottom", "bottom_left",
    "long_pass", "high_pass", "short_pass", "shot", "sprint", "release_direction", "release_sprint",
    "sliding", "dribble", "release_dribble",
)  # fmt: skip
IDLE, LONG_PASS, HIGH_PASS, SHORT_PASS, SHOT, SPRINT = 0, 9, 10, 11, 12, 13
RELEASE_DIRECTION, RELEASE_SPRINT, SLIDING, DRIBBLE, RELEASE_DRIBBLE = 14, 15, 16, 17, 18


class Role(IntEnum):
    """GRF's player roles (``e_PlayerRole_*``), with GRF's numbers: what the raw observation's roles hold."""

    GK = 0  # goalkeeper
    CB = 1  # centre back
    LB = 2  # left back
    RB = 3  # right back
    DM = 4  # defensive midfielder
    CM = 5  # central midfielder
    LM = 6  # left midfielder
    RM = 7  # right midfielder
    AM = 8  # attacking midfielder
    CF = 9  # centre forward


ROLES = tuple(role.name for role in Role)
GAME_MODES = ("normal", "kickoff", "goal_kick", "free_kick", "corner", "throw_in", "penalty")
NORMAL, KICKOFF, GOAL_KICK, FREE_KICK, CORNER, THROW_IN = range(6)
MAX_TEAM = 11
LEFT, RIGHT = 0, 1

# Unit vectors of the eight directions (actions 1..8) in the team frame; "top" is -y, as in GRF.
_DIAGONAL = np.sqrt(0.5)
DIRECTIONS = np.array(
    [[0, 0], [-1, 0], [-_DIAGONAL, -_DIAGONAL], [0, -1], [_DIAGONAL, -_DIAGONAL],
     [1, 0], [_DIAGONAL, _DIAGONAL], [0, 1], [-_DIAGONAL, _DIAGONAL]]
)  # fmt: skip

# What each action id does to the sticky state (looked up per player instead of compared id by id).
_IDS = np.arange(len(ACTIONS))
_SETS_DIRECTION = ((_IDS >= 1) & (_IDS <= 8)) | (_IDS == RELEASE_DIRECTION)
_TO_DIRECTION = np.where(_IDS <= 8, _IDS, 0)
_SETS_SPRINT = (_IDS == SPRINT) | (_IDS == RELEASE_SPRINT)
_SETS_DRIBBLE = (_IDS == DRIBBLE) | (_IDS == RELEASE_DRIBBLE)
_KICKS_BALL = (_IDS >= LONG_PASS) & (_IDS <= SHOT)


def rule_arrays(table: dict[str, Any]) -> dict[str, Any]:
    """A table of the rules with its numbers as 0-d arrays (and lists of numbers as arrays): numpy combines those
    with its arrays faster than Python numbers, which it converts first, and to the same values."""

    def convert(value: Any) -> Any:
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        numbers = isinstance(value, list) and all(isinstance(item, float) for item in value)
        return np.array(value) if number or numbers else value

    return {key: convert(value) for key, value in table.items()}


_PITCH, _PHYSICS = RULES["pitch"], RULES["physics"]
_PLAYERS, _BALL, _KICKS, _RULES = (rule_arrays(RULES[k]) for k in ("players", "ball", "kicks", "rules"))
HALF_LENGTH, HALF_WIDTH, GOAL_HALF_WIDTH = _PITCH["half_length"], _PITCH["half_width"], _PITCH["goal_half_width"]
_BOUNDS = np.array(_PITCH["bounds"])
_FLIGHT = _BALL["high_pass_flight"]
_DIVE_STEPS = _BALL["keeper_dive_steps"]
_LINES = np.array([HALF_LENGTH, HALF_WIDTH])
# The furthest from the ball's path that anyone takes it (a keeper's longest dive), and a margin for rounding.
_REACH = max(_BALL["control_radius"], _BALL["keeper_reach"] + _BALL["keeper_dive"] * _DIVE_STEPS) + 1e-9
_ALL = slice(None)
# Constants as 0-d arrays too: numpy combines them with arrays faster than Python numbers.
_NOBODY, _NORMAL, _0, _1 = np.array(-1), np.array(NORMAL), np.array(0), np.array(1)
_0F, _1F, _TINY = np.array(0.0), np.array(1.0), np.array(1e-12)
_TIRING, _RECOVERING = _PLAYERS["tired_per_sprint_step"], -_PLAYERS["recovery_per_step"]
_TIRING_OR_RECOVERING = np.array([_RECOVERING, _TIRING])  # by whether he sprints (a lookup: np.where costs more)
_BALL_CATEGORY, _PLAYER_CATEGORY, _POST_CATEGORY = 0b001, 0b010, 0b100
_FIELDS = pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.VELOCITY


def _direct_calls() -> tuple[Any, Any, Any, Any] | None:
    """pymunk's C functions behind ``pymunk.batch`` (its cffi ``ffi`` and ``lib``), to call them without their
    Python wrappers; None where this pymunk does not expose them (the wrappers are used)."""
    ffi, lib = getattr(pymunk.batch, "ffi", None), getattr(pymunk.batch, "lib", None)
    try:
        found = ffi is not None and lib is not None and hasattr(pymunk.Space(), "_space")
        if not found or not all(hasattr(lib, name) for name in ("cpSpaceEachBody", "cpSpaceStep")):
            return None
        setter = ffi.addressof(lib, "pmSpaceBodySetIteratorFuncBatched")
        return ffi, lib, setter, ffi.addressof(lib, "pmSpaceBodyGetIteratorFuncBatched")
    except (AttributeError, TypeError):
        return None


_DIRECT = _direct_calls()


def _empty(spaces: Iterable[pymunk.Space | None]) -> None:
    """Takes every shape and body out of ``spaces``, so that each is freed on its own.

    pymunk frees a space, its bodies and their shapes in whatever order the
    garbage collector meets them, and a shape still in its space when its body
    was freed first aborts the process (Chipmunk's cpSpaceRemoveShape reads the
    freed body): a rare crash, at no fixed step.
    """
    for space in spaces:
        if space is not None:
            space.remove(*space.shapes, *space.bodies)


@dataclass(frozen=True)
class Scenario:
    """A starting situation: each team's players (role, team-frame x, y), the ball, the episode's length and ends."""

    name: str
    description: str
    left: tuple[tuple[str, float, float], ...]
    right: tuple[tuple[str, float, float], ...]
    steps: int
    offside: bool
    ends: frozenset[str]
    kickoff: bool
    ball: tuple[float, float] = (0.0, 0.0)
    lazy: tuple[int, ...] = ()  # players (world indices) who never move; they still take a ball that reaches them

    @classmethod
    def load(cls, name: str) -> Scenario:
        scenarios = SCENARIO_DATA["scenario"]
        if name not in scenarios:
            raise ValueError(f"unknown football scenario {name!r}; valid scenarios: {', '.join(scenarios)}")
        data = scenarios[name]
        formation = tuple(tuple(p) for p in SCENARIO_DATA["formation"]["players"])
        for side in ("left", "right"):
            for role, *_ in data.get(side, formation):
                if role not in Role.__members__:
                    raise ValueError(f"scenario {name!r}: unknown role {role!r}; roles are {', '.join(ROLES)}")
        unknown_ends = set(data["ends"]) - {"goal", "out", "possession"}
        if unknown_ends:
            raise ValueError(f"scenario {name!r}: unknown ends {sorted(unknown_ends)}; use goal, out, possession")
        left, right = (
            tuple(tuple(p) for p in data.get("left", formation)),
            tuple(tuple(p) for p in data.get("right", formation)),
        )
        lazy = [*data.get("lazy_left", []), *(len(left) + i for i in data.get("lazy_right", []))]
        if not all(0 <= i < len(left) + len(right) for i in lazy):
            raise ValueError(f"scenario {name!r}: a lazy player index is not one of its players")
        return cls(
            name=name,
            description=data["description"],
            left=left,
            right=right,
            lazy=tuple(lazy),
            steps=int(data["steps"]),
            offside=bool(data["offside"]),
            ends=frozenset(data["ends"]),
            kickoff=bool(data.get("kickoff", False)),
            ball=tuple(data.get("ball", (0.0, 0.0))),
        )


def scenario_names() -> tuple[str, ...]:
    return tuple(SCENARIO_DATA["scenario"])


@dataclass
class Events:
    """What happened in one step of one game."""

    goal: int = -1  # the team that scored, or -1
    restart: int = -1  # the game mode of a restart that began, or -1
    possession_change: bool = False
    kicks: list[tuple[int, int]] = field(default_factory=list)  # (player, action) of every pass or shot
    tackle: int = -1  # the player who won the ball from its carrier (a tackle or a slide), or -1
    save: int = -1  # the goalkeeper who caught or parried an opponent's kick, or -1
    offside: int = -1  # the player caught offside, or -1


class StepEvents:
    """What happened in one step of every game: :class:`Events`' fields as arrays over the games (-1: nothing).

    A game kicks at most once a step: ``kicker`` and ``kick`` are that kick's player and action.
    """

    FIELDS = ("goal", "restart", "kicker", "kick", "tackle", "save", "offside")

    def __init__(self, n_games: int, nothing: np.ndarray | None = None) -> None:
        # one array, a row per field (``nothing``: a template of -1s to copy)
        self.values = np.full((len(self.FIELDS), n_games), -1, dtype=np.int64) if nothing is None else nothing.copy()
        self.goal, self.restart, self.kicker, self.kick, self.tackle, self.save, self.offside = self.values
        self.possession_change = np.zeros(n_games, dtype=bool)

    def clear(self, games: np.ndarray) -> None:
        self.values[:, games] = -1
        self.possession_change[games] = False

    def of(self, game: int) -> Events:
        """One game's events."""
        goal, restart, kicker, kick, tackle, save, offside = self.values[:, game].tolist()
        kicks = [(kicker, kick)] if kicker >= 0 else []
        return Events(goal, restart, bool(self.possession_change[game]), kicks, tackle, save, offside)


NOISE_BLOCK = 16  # steps of random numbers a game draws from its generator at a time
_GAME_0 = np.array([0])


class NoiseStreams:
    """Every game's random numbers, a fixed set per step: what step ``s`` of game ``i`` uses is drawn from game
    ``i``'s generator alone (``draw(generator, NOISE_BLOCK)`` per block of steps, blocks in order), whether or not
    the step uses it, so a game's randomness depends on its seed only: not on what the other games do, nor on how
    many play together."""

    def __init__(self, n_games: int, draw: Callable[[np.random.Generator, int], tuple[np.ndarray, ...]]) -> None:
        self._draw = draw
        probe = draw(np.random.default_rng(0), NOISE_BLOCK)
        self.tables = tuple(np.zeros((n_games, *table.shape), dtype=table.dtype) for table in probe)
        self._generators = [np.random.default_rng() for _ in range(n_games)]
        self._block = np.full(n_games, -1, dtype=np.int64)  # the block each game's tables hold
        self._flat = tuple(table.reshape(n_games * NOISE_BLOCK, -1) for table in self.tables)  # views: game, step
        self._first = np.arange(n_games) * NOISE_BLOCK
        self._one = n_games == 1
        if self._one:  # each step's rows of the tables, as views (a refill writes the tables in place)
            self._views = [tuple(table[row : row + 1] for table in self._flat) for row in range(NOISE_BLOCK)]

    def seed(self, games: Iterable[int], seeds: Iterable[int | None]) -> None:
        for game, seed in zip(games, seeds, strict=True):
            self._generators[game] = np.random.default_rng(seed)
            self._block[game] = -1

    def at(self, steps: np.ndarray) -> tuple[np.ndarray, ...]:
        """Every game's numbers for its step ``steps[g]``: one row per game of every table (read-only: a lone
        game's are views of its tables)."""
        if self._one:
            return self._row(int(steps[0]))
        block = steps // NOISE_BLOCK
        stale = block != self._block
        if np.count_nonzero(stale):
            self._refill(stale.nonzero()[0], block)
        rows = self._first + steps % NOISE_BLOCK
        return tuple(table[rows] for table in self._flat)

    def rows(self, games: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, ...]:
        """Game ``games[k]``'s numbers for its step ``steps[k]`` (read-only, as :meth:`at`'s)."""
        if self._one and len(games) == 1:
            return self._row(int(steps[0]))
        block = steps // NOISE_BLOCK
        stale = block != self._block[games]
        if np.count_nonzero(stale):
            grown = self._block.copy()
            grown[games] = block
            self._refill(games[stale], grown)
        rows = self._first[games] + steps % NOISE_BLOCK
        return tuple(table[rows] for table in self._flat)

    def _row(self, step: int) -> tuple[np.ndarray, ...]:
        """A lone game's numbers for its step ``step``, in Python ints and views: at this size numpy's cost per
        call is the whole cost, and the numbers are the same."""
        block = step // NOISE_BLOCK
        if block != self._block[0]:
            self._refill(_GAME_0, np.array([block]))
        return self._views[step % NOISE_BLOCK]

    def _refill(self, games: np.ndarray, block: np.ndarray) -> None:
        for game in games.tolist():
            if block[game] < self._block[game]:  # a game started again without a new seed: the generator goes on
                self._block[game] = block[game] - 1
            while self._block[game] < block[game]:
                for table, values in zip(self.tables, self._draw(self._generators[game], NOISE_BLOCK), strict=True):
                    table[game] = values
                self._block[game] += 1


# Slots of the engine's per-step uniform numbers: the shot's side when nothing decides it, the tackle, the keeper's
# catch, then one per player for a slide and one per player for a block.  Normals: the kick's angle, the parry.
_SIDE, _TACKLE, _CATCH, _SLIDE = 0, 1, 2, 3
_HEADING, _PARRY = 0, 1
# The state of a game, every array with the games first (restored for the games a step leaves out).
_STATE = (
    "steps", "score", "direction", "sprinting", "dribbling", "facing", "tired", "stun", "cooldown", "offside_marked",
    "ball", "ball_velocity", "owner", "last_touch_team", "last_toucher", "flight_steps", "mode", "set_piece_taker",
    "set_piece_timer", "first_kickoff_team", "starting_team", "done", "position", "velocity",
)  # fmt: skip


# The reductions as ufunc calls: what ndarray's sum, min, any... call, without their Python wrappers.
_sum, _min, _any = np.add.reduce, np.minimum.reduce, np.logical_or.reduce


def _indices(mask: np.ndarray) -> np.ndarray:
    return mask.nonzero()[0]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products along the last axis (of 2): ``a_x * b_x + a_y * b_y``, rounded the same whatever the arrays'
    shapes (never BLAS, einsum or vecdot: their rounding may depend on the shapes, and a game must step the same
    alone and among many)."""
    return _sum(a * b, -1)


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(_sum(a * a, -1))


class FootballGames:
    """``n_games`` matches of one scenario on pymunk, stepped together: :meth:`reset`, then :meth:`step` with one
    action per player of every game.

    The state is numpy arrays with the games first, then the players
    (``position[g, p]``); every rule runs on all games at once, and each game
    has its own pymunk space and its own random numbers (:class:`NoiseStreams`),
    so game ``g`` plays exactly as a lone game (:class:`FootballGame`) with the
    same seed and actions.
    """

    def __init__(self, scenario: Scenario | str = "full_game", n_games: int = 1) -> None:
        if not isinstance(n_games, (int, np.integer)) or isinstance(n_games, bool) or n_games < 1:
            raise ValueError(f"n_games must be a whole number of games, at least 1; got {n_games!r}")
        self.scenario = Scenario.load(scenario) if isinstance(scenario, str) else scenario
        self.n_games = int(n_games)
        self.n_left, self.n_right = len(self.scenario.left), len(self.scenario.right)
        self.n = n = self.n_left + self.n_right
        self.team = np.array([LEFT] * self.n_left + [RIGHT] * self.n_right)
        self.sign = np.where(self.team == LEFT, 1.0, -1.0)  # team frame = sign * world frame
        self.roles = np.array([Role[p[0]] for p in self.scenario.left + self.scenario.right])
        self.is_keeper = self.roles == Role.GK
        self.team_players = (np.arange(self.n_left), np.arange(self.n_left, n))
        self.team_slices = (slice(0, self.n_left), slice(self.n_left, n))
        self.start_frame = np.array([[p[1], p[2]] for p in self.scenario.left + self.scenario.right])
        self.extra_pass_noise = np.zeros(n)  # the built-in AI sets its own for the players it plays
        self.extra_shot_noise = np.zeros(n)
        self._start_world = self.start_frame * self.sign[:, None]
        self._team_sizes = np.array([self.n_left, self.n_right])
        self._team_of = np.append(self.team, -1)  # by owner: -1 (nobody) is the last entry
        self._holds = (self._team_of == LEFT, self._team_of == RIGHT)  # by team, then owner: whether it holds
        self._players = np.arange(n)
        # Per player, the directions in his frame: row 9 * player + direction is his heading.
        self._headings_flat = (DIRECTIONS[None] * self.sign[:, None, None]).reshape(-1, 2)
        self._heading_rows = self._players * len(DIRECTIONS)
        self._nothing = np.full((len(StepEvents.FIELDS), self.n_games), -1, dtype=np.int64)
        self._of_team = np.stack([self.team == LEFT, self.team == RIGHT])  # (team, players)
        self._kickoff_taker = np.array([self._by_role(p, Role[_RULES["kickoff_taker"]]) for p in self.team_players])
        self._goal_kick_taker = np.array([self._by_role(p, Role.GK) for p in self.team_players])
        self._keeper_of = np.array([next((int(i) for i in p if self.is_keeper[i]), -1) for p in self.team_players])
        outfield = self._of_team & ~self.is_keeper
        self._outfield = np.where(outfield.any(axis=1, keepdims=True), outfield, self._of_team)
        self._slots = 3 + 2 * n  # _SIDE, _TACKLE, _CATCH, then a slide and a block per player
        self._noise = NoiseStreams(self.n_games, self._draw)
        self._clock_due = np.zeros(self.scenario.steps + 2, dtype=bool)  # by step: the half's end, or the game's
        self._clock_due[self.scenario.steps :] = True
        if self.scenario.kickoff and int(_RULES["half_time"]) < self.scenario.steps:
            self._clock_due[int(_RULES["half_time"])] = True
        self.tick = 0  # steps and resets of the batch so far: what was read of its state before a tick is stale
        self._allocate()

    def _draw(self, generator: np.random.Generator, steps: int) -> tuple[np.ndarray, np.ndarray]:
        return generator.random((steps, self._slots)), generator.standard_normal((steps, 2))

    def _allocate(self) -> None:
        games, n = self.n_games, self.n
        self.steps = np.zeros(games, dtype=np.int64)
        self.score = np.zeros((games, 2), dtype=np.int64)
        self.direction = np.zeros((games, n), dtype=np.int64)  # sticky direction 0..8 (0: none)
        self.sprinting = np.zeros((games, n), dtype=bool)
        self.dribbling = np.zeros((games, n), dtype=bool)
        self.facing = np.zeros((games, n, 2))
        self.tired = np.zeros((games, n))
        self.stun = np.zeros((games, n), dtype=np.int64)
        self.cooldown = np.zeros((games, n), dtype=np.int64)
        self.offside_marked = np.zeros((games, n), dtype=bool)
        self.position = np.zeros((games, n, 2))
        self.velocity = np.zeros((games, n, 2))
        self.ball = np.zeros((games, 3))
        self.ball_velocity = np.zeros((games, 3))
        for name in ("owner", "last_touch_team", "last_toucher", "set_piece_taker", "starting_team"):
            setattr(self, name, np.full(games, -1, dtype=np.int64))
        self.flight_steps = np.zeros(games, dtype=np.int64)  # steps since the last kick: a keeper's time to react
        self.mode = np.full(games, NORMAL, dtype=np.int64)
        self.set_piece_timer = np.zeros(games, dtype=np.int64)
        self.first_kickoff_team = np.full(games, LEFT, dtype=np.int64)
        self.done = np.ones(games, dtype=bool)  # a game plays once it is reset
        self._rows = np.arange(games)
        # pymunk: per game a space; every body's position and velocity pass through one array, in the space's body
        # order (players, the ball, the posts' static body), set before its step and read back after.
        self.spaces: list[pymunk.Space | None] = [None] * games
        weakref.finalize(self, _empty, self.spaces)  # before the garbage collector frees them, in its own order
        self._bodies = np.zeros((games, n + 2, 4))
        self._set_buffers = []
        for game in range(games):
            buffer = pymunk.batch.Buffer()
            buffer.set_float_buf(self._bodies[game])
            self._set_buffers.append(buffer)
        self._get_buffer = pymunk.batch.Buffer()
        self._handles: list[Any] = [None] * games
        if _DIRECT is not None:
            ffi = _DIRECT[0]
            self._set_data = []
            for buffer in self._set_buffers:
                data = ffi.new("pmBatchedData *")
                data.fields, data.floatArray, data.intArray = _FIELDS.value, buffer._float_arr, buffer._int_arr
                self._set_data.append(data)
            self._get_data = ffi.new("pmBatchedData *")
            self._get_data.fields = _FIELDS.value
            self._get_data.floatArray, self._get_data.intArray = self._get_buffer._float_arr, self._get_buffer._int_arr
            self._bodies_c = ffi.from_buffer("cpFloat[]", self._bodies)

    def _by_role(self, players: np.ndarray, role: Role) -> int:
        """The first of ``players`` in ``role``; without one, the one whose role is nearest it (a scenario
        without a forward kicks off with its most advanced player)."""
        return int(players[np.argmin(np.abs(self.roles[players] - role))])

    # ------------------------------------------------------------------ setup

    def reset(self, games: Iterable[int] | None = None, seeds: Iterable[int | None] | None = None) -> None:
        """Start ``games`` (default: all) afresh, game ``games[k]`` from ``seeds[k]`` (None: fresh entropy)."""
        games = self._rows if games is None else np.asarray(list(games), dtype=np.int64)
        seeds = [None] * len(games) if seeds is None else list(seeds)
        if len(seeds) != len(games):
            raise ValueError(f"{len(games)} games to reset and {len(seeds)} seeds; give one seed per game")
        if len(games) == 0:
            return
        self.tick += 1
        self._noise.seed(games.tolist(), seeds)
        for game in games.tolist():
            _empty(self.spaces[game : game + 1])
            self.spaces[game] = self._build_space()
            self._handles[game] = getattr(self.spaces[game], "_space", None)
        for name in ("steps", "score", "direction", "tired", "stun", "cooldown", "ball", "ball_velocity", "velocity"):
            getattr(self, name)[games] = 0
        for name in ("sprinting", "dribbling", "offside_marked", "done"):
            getattr(self, name)[games] = False
        self.facing[games] = 0.0
        self.facing[games, :, 0] = self.sign
        for name in ("owner", "last_touch_team", "last_toucher", "set_piece_taker"):
            getattr(self, name)[games] = -1
        self.flight_steps[games] = 0
        self.mode[games] = NORMAL
        self.set_piece_timer[games] = 0
        self.first_kickoff_team[games] = LEFT
        if self.scenario.kickoff:
            self._restart(games, np.full(len(games), KICKOFF), np.full(len(games), LEFT), np.zeros((len(games), 2)))
        else:
            self.position[games] = self._start_world
            self.ball[games, :2] = self.scenario.ball
            self._take_free_ball(games)
        self.starting_team[games] = self.owner_team[games]
        self._pack(games)  # the spaces' bodies where the games put them
        self._step_spaces(games.tolist(), substeps=0)

    def snapshot(self, game: int) -> dict[str, np.ndarray]:
        """Game ``game``'s state now (every array of :data:`_STATE`, its row), for :meth:`restore`."""
        return {name: np.array(getattr(self, name)[game]) for name in _STATE}

    def restore(self, game: int, state: dict[str, Any]) -> None:
        """Put game ``game``, just reset, in ``state`` (a :meth:`snapshot` of a game of this scenario).

        Its random numbers are the reset's seed's from the snapshot's step on (a game's noise is indexed by its
        step): restored with its own game's seed, it plays on as that game did but for pymunk's contact impulses
        of the last step, which start afresh (a difference of float rounding, until the game's chaos grows it).
        The episode starts there: the team then in possession is the one whose loss of the ball ends it.
        """
        self.check_snapshot(state)
        for name in _STATE:
            getattr(self, name)[game] = state[name]
        owner, last = int(self.owner[game]), int(self.last_touch_team[game])
        self.starting_team[game] = self.team[owner] if owner >= 0 else last
        self.tick += 1
        self._pack(np.array([game]))
        self._step_spaces([game], substeps=0)

    def check_snapshot(self, state: dict[str, Any]) -> None:
        """Raise an error saying what is wrong unless ``state`` is a snapshot of a live game of this scenario."""
        if not isinstance(state, dict):
            raise TypeError(f"options['state'] must be a snapshot() of a football game (a dict), got {type(state)}")
        missing, unknown = sorted(set(_STATE) - set(state)), sorted(set(state) - set(_STATE))
        if missing or unknown:
            raise ValueError(
                f"not a football snapshot: missing {missing or 'nothing'}, unknown {unknown or 'nothing'}; "
                "take one with snapshot()"
            )
        for name in _STATE:
            shape, value = getattr(self, name).shape[1:], np.asarray(state[name])
            if shape != value.shape:
                raise ValueError(
                    f"snapshot field {name!r} has shape {value.shape}, this scenario's games {shape}: "
                    f"a snapshot of another scenario ({self.scenario.name!r} has {self.n} players)"
                )
        if bool(state["done"]) or int(state["steps"]) >= self.scenario.steps:
            raise ValueError("the snapshot is of a finished game: nothing to play from it")

    def _build_space(self) -> pymunk.Space:
        space = pymunk.Space()
        space.collision_slop = _PHYSICS["collision_slop"]
        for _ in range(self.n):
            body = pymunk.Body(1.0, float("inf"))
            shape = pymunk.Circle(body, _PHYSICS["player_radius"])
            shape.filter = pymunk.ShapeFilter(categories=_PLAYER_CATEGORY, mask=_PLAYER_CATEGORY)
            space.add(body, shape)
        ball_body = pymunk.Body(_PHYSICS["ball_mass"], float("inf"))
        ball_shape = pymunk.Circle(ball_body, _PHYSICS["ball_radius"])
        ball_shape.filter = pymunk.ShapeFilter(categories=_BALL_CATEGORY, mask=_POST_CATEGORY)
        ball_shape.elasticity = _PHYSICS["post_elasticity"]
        space.add(ball_body, ball_shape)
        # The posts stand still on a kinematic body: to the ball it is a static one, and a space without static
        # shapes leaves out the static index (a third of the space's memory).
        posts = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        space.add(posts)
        for x in (-HALF_LENGTH, HALF_LENGTH):
            for y in (-GOAL_HALF_WIDTH, GOAL_HALF_WIDTH):
                post = pymunk.Circle(posts, _PHYSICS["post_radius"], (x, y))
                post.filter = pymunk.ShapeFilter(categories=_POST_CATEGORY, mask=_BALL_CATEGORY)
                post.elasticity = _PHYSICS["post_elasticity"]
                space.add(post)
        return space

    # ------------------------------------------------------------------ queries

    @property
    def owner_team(self) -> np.ndarray:
        """Per game, the team holding the ball, or -1."""
        return self._team_of[self.owner]

    def active_players(self, team: int) -> np.ndarray:
        """Per game, GRF's active player of ``team``: its ball carrier, else its player nearest to the ball."""
        players, holding = self.team_slices[team], self._holds[team][self.owner]
        held = np.count_nonzero(holding)
        if held == self.n_games:
            return self.owner.copy()
        offset = self.position[:, players] - self.ball[:, None, :2]
        nearest = players.start + _dot(offset, offset).argmin(1)
        return np.where(holding, self.owner, nearest) if held else nearest

    def sticky_actions(self) -> np.ndarray:
        """GRF's sticky vector per game and player: the eight directions one-hot, then sprint, dribble."""
        sticky = np.zeros((self.n_games, self.n, 10), dtype=np.float32)
        games, players = np.nonzero(self.direction > _0)
        sticky[games, players, self.direction[games, players] - 1] = 1.0
        sticky[..., 8] = self.sprinting
        sticky[..., 9] = self.dribbling
        return sticky

    # ------------------------------------------------------------------ the step

    def step(self, actions: np.ndarray, playing: np.ndarray | None = None) -> StepEvents:
        """Play one step (0.1 s) of every game, ``actions[g, i]`` (0..18) for player ``i`` of game ``g`` (the
        caller checks the ids); with ``playing`` (a mask over the games), only those games play and the others
        are left as they are."""
        idle = None
        if playing is None:
            if np.count_nonzero(self.done):
                raise RuntimeError(f"game {int(np.argmax(self.done))} is over; reset it, or leave it out of playing")
        else:
            playing = np.asarray(playing, dtype=bool)
            if playing.shape != (self.n_games,):
                raise ValueError(f"playing must be a mask over the {self.n_games} games, got shape {playing.shape}")
            if np.count_nonzero(playing & self.done):
                raise RuntimeError(f"game {int(np.argmax(playing & self.done))} is over; reset it first")
            if np.count_nonzero(playing) < self.n_games:
                idle = _indices(~playing)
        saved = None if idle is None else [getattr(self, name)[idle] for name in _STATE]
        self.tick += 1
        events = StepEvents(self.n_games, self._nothing)
        self.steps += _1
        self.cooldown -= self.cooldown > _0
        self.stun -= self.stun > _0
        self._read_sticky(actions)
        self._kick_or_slide(actions, events)
        self._move()
        previous_ball = self.ball[:, :2].copy()
        self._physics(None if idle is None else _indices(playing))
        self._update_ball()
        self._contest(previous_ball, events)
        self._out_of_play(previous_ball, events)
        self._clock(events)
        if saved is not None:
            for name, values in zip(_STATE, saved, strict=True):
                getattr(self, name)[idle] = values
            events.clear(idle)
        return events

    def _read_sticky(self, actions: np.ndarray) -> None:
        np.copyto(self.direction, _TO_DIRECTION[actions], where=_SETS_DIRECTION[actions])
        np.copyto(self.sprinting, actions == SPRINT, where=_SETS_SPRINT[actions])
        np.copyto(self.dribbling, actions == DRIBBLE, where=_SETS_DRIBBLE[actions])
        headings = self._headings_flat.take(self._heading_rows + self.direction, axis=0)  # (one take: cheaper)
        np.copyto(self.facing, headings, where=(self.direction > _0)[..., None])
        holding = _indices((self.mode != _NORMAL) & (self.set_piece_taker > _NOBODY))
        if len(holding):  # the taker aims but stays on the spot until he kicks
            self.direction[holding, self.set_piece_taker[holding]] = 0

    def _draws(self, games: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``games``' random numbers of the step being played: uniforms (slots ``_SIDE`` ...), normals."""
        return self._noise.rows(games, self.steps[games] - 1)

    def _kick_or_slide(self, actions: np.ndarray, events: StepEvents) -> None:
        owner = self.owner
        chosen = actions[self._rows, owner]  # (nobody: the last player's, never used)
        owned = owner > _NOBODY
        kicks = owned & _KICKS_BALL[chosen]
        holding = (self.mode != _NORMAL) & owned & ~kicks  # a set piece not yet taken
        if np.count_nonzero(kicks) or np.count_nonzero(holding):
            kick = np.where(kicks, chosen, -1)
            waiting = _indices(holding)
            if len(waiting):  # a set-piece taker who has not kicked in time plays a short pass
                self.set_piece_timer[waiting] += 1
                late = waiting[self.set_piece_timer[waiting] >= _RULES["set_piece_steps"]]
                kick[late] = SHORT_PASS
            kicking = _indices(kick > _NOBODY)
            if len(kicking):
                events.kicker[kicking], events.kick[kicking] = owner[kicking], kick[kicking]
                self._kick(kicking, owner[kicking], kick[kicking], *self._draws(kicking))
        sliding = actions == SLIDING
        if not np.count_nonzero(sliding):
            return
        sliders = sliding & (self.stun == _0)
        if not np.count_nonzero(sliders):
            return
        self.stun[sliders] = _PLAYERS["slide_stun_steps"]
        self.velocity[sliders] = self.facing[sliders] * _PLAYERS["slide_speed"]
        # The first slider (in player order) near an opponent carrier in open play whose chance comes up knocks the
        # ball loose.
        owner = self.owner
        games = _indices(sliders.any(axis=1) & (owner > _NOBODY) & (self.mode == _NORMAL))
        if not len(games):
            return
        carrier = owner[games]
        gap = self.position[games] - self.position[games, carrier][:, None]
        near = _norm(gap) < _KICKS["slide_radius"]
        chance = self._draws(games)[0][:, _SLIDE : _SLIDE + self.n] < _KICKS["slide_chance"]
        opponent = self.team[None, :] != self.team[carrier][:, None]
        knocks = sliders[games] & opponent & near & chance
        hit = _any(knocks, 1)
        games, slider = games[hit], knocks[hit].argmax(axis=1)
        if len(games):
            velocity = np.zeros((len(games), 3))
            velocity[:, :2] = self.facing[games, slider] * _KICKS["slide_knock_speed"]
            self._release_ball(games, velocity, slider)
            events.possession_change[games] = True
            events.tackle[games] = slider

    def _kick(
        self, games: np.ndarray, player: np.ndarray, action: np.ndarray, uniform: np.ndarray, normal: np.ndarray
    ) -> None:
        position = self.position[games, player]
        shot = action == SHOT
        shot_noise = _KICKS["shot_noise"] + self.extra_shot_noise[player]
        noise = np.where(shot, shot_noise, _KICKS["pass_noise"] + self.extra_pass_noise[player])
        aim = np.zeros((len(games), 2))  # where the kick goes, from the kicker
        velocity = np.zeros((len(games), 3))
        if np.count_nonzero(shot):
            s = _indices(shot)
            side = self._open_side(games[s], player[s], uniform[s, _SIDE]) * _KICKS["shot_aim"] * GOAL_HALF_WIDTH
            aim[s, 0] = self.sign[player[s]] * HALF_LENGTH - position[s, 0]
            aim[s, 1] = side - position[s, 1]
        passes = _indices(~shot)
        if len(passes):
            g, p = games[passes], player[passes]
            receiver = self._pass_receiver(g, p, action[passes])
            target = self.position[g, receiver] + self.velocity[g, receiver] * _BALL["pass_lead_steps"]
            aim[passes] = target - position[passes]
        angle = np.arctan2(aim[:, 1], aim[:, 0]) + noise * normal[:, _HEADING]
        heading = np.stack([np.cos(angle), np.sin(angle)], axis=1)
        if np.count_nonzero(shot):
            velocity[shot, :2] = heading[shot] * _BALL["shot_speed"]
            velocity[shot, 2] = _BALL["shot_loft"]
        if len(passes):
            distance = np.maximum(_norm(aim), 1e-6)
            high = action == HIGH_PASS
            flight = np.minimum(np.maximum(distance / _BALL["high_pass_speed"], _FLIGHT[0]), _FLIGHT[1])
            low = np.where(action == LONG_PASS, _BALL["long_pass_speed"][0], _BALL["short_pass_speed"][0])
            fast = np.where(action == LONG_PASS, _BALL["long_pass_speed"][1], _BALL["short_pass_speed"][1])
            # A ground ball from speed v rolls v / (1 - friction): aim past the receiver, so it arrives moving.
            speed = np.minimum(np.maximum(distance * (1 - _BALL["ground_friction"]) * _BALL["pass_reach"], low), fast)
            loft = np.where(action == LONG_PASS, _BALL["long_pass_loft"] * speed, 0.0)
            ground = ~shot & ~high
            velocity[ground, :2] = heading[ground] * speed[ground, None]
            velocity[ground, 2] = loft[ground]
            velocity[high, :2] = heading[high] * distance[high, None] / flight[high, None]
            velocity[high, 2] = _BALL["gravity"] * flight[high] / 2
            if self.scenario.offside:
                marking = passes[self.mode[games[passes]] == _NORMAL]
                if len(marking):
                    self._mark_offside(games[marking], player[marking])
        self._release_ball(games, velocity, player)
        self.cooldown[games, player] = _PLAYERS["kick_cooldown_steps"]
        set_piece = games[self.mode[games] != _NORMAL]
        self.mode[set_piece], self.set_piece_taker[set_piece] = NORMAL, -1

    def _open_side(self, games: np.ndarray, shooter: np.ndarray, coin: np.ndarray) -> np.ndarray:
        """Which half of the goal (-1 or +1 in y) a shot aims at: the one the goalkeeper leaves open, else the far
        post, else either."""
        keeper = self._keeper_of[1 - self.team[shooter]]
        keeper_y = np.where(keeper >= 0, self.position[games, np.maximum(keeper, 0), 1], 0.0)
        shooter_y = self.position[games, shooter, 1]
        either = np.where(coin < 0.5, 1.0, -1.0)
        return np.where(keeper_y != 0.0, -np.sign(keeper_y), np.where(shooter_y != 0.0, -np.sign(shooter_y), either))

    def _pass_receiver(self, games: np.ndarray, player: np.ndarray, action: np.ndarray) -> np.ndarray:
        """GRF's pass: to the teammate best placed along the passer's direction, near for short, far for long."""
        mates = self._of_team[self.team[player]]
        mates[np.arange(len(games)), player] = False
        offset = self.position[games] - self.position[games, player][:, None]
        distance = _norm(offset) + 1e-9
        facing = self.facing[games, player]
        cosine = _dot(offset, facing[:, None]) / distance
        reach = distance - _KICKS["short_pass_range"]  # short passes prefer the near, long and high the far
        misfit = np.where((action == SHORT_PASS)[:, None], np.maximum(reach, 0.0), np.maximum(-reach, 0.0))
        score = np.where(mates, (1.0 - cosine) + _KICKS["pass_distance_weight"] * misfit, np.inf)
        return np.where(_any(mates, 1), score.argmin(axis=1), player)

    def _mark_offside(self, games: np.ndarray, passer: np.ndarray) -> None:
        """Mark the passer's teammates in an offside position: in the opponents' half, ahead of the ball and
        beyond the second-last opponent."""
        team, sign = self.team[passer], self.sign[passer]
        frame_x = self.position[games, :, 0] * sign[:, None]
        opponents = self._of_team[1 - team]
        line = np.sort(np.where(opponents, frame_x, -np.inf), axis=1)[:, -2] if self.n > 1 else 0.0
        line = np.where(self._team_sizes[1 - team] >= 2, line, HALF_LENGTH)
        ahead = (frame_x > 0) & (frame_x > (self.ball[games, 0] * sign)[:, None]) & (frame_x > line[:, None])
        marked = self._of_team[team] & ahead
        marked[np.arange(len(games)), passer] = False
        self.offside_marked[games] = marked

    def _release_ball(self, games: np.ndarray, velocity: np.ndarray, toucher: np.ndarray) -> None:
        select, _ = self._select(games)
        self.owner[select] = -1
        self.last_touch_team[select] = self.team[toucher]
        self.last_toucher[select] = toucher
        self.flight_steps[select] = 0
        self.ball_velocity[select] = velocity

    def _move(self) -> None:
        speed = np.where(
            self.sprinting,
            _PLAYERS["sprint_speed"] * (1 - _PLAYERS["tired_sprint_penalty"] * self.tired),
            _PLAYERS["run_speed"],
        )
        carried = _indices((self.owner > _NOBODY) & self.dribbling[self._rows, self.owner])
        speed[carried, self.owner[carried]] = _PLAYERS["dribble_speed"]  # a dribbling carrier goes slower
        moving = self.direction > _0
        desired = self.facing * (speed * moving)[..., None]
        change = desired - self.velocity
        norm = _norm(change)[..., None]
        change *= np.minimum(_1F, _PLAYERS["acceleration"] / np.maximum(norm, _TINY))
        upright = self.stun == _0  # a slider slides on at his own speed
        if np.count_nonzero(upright) == upright.size:  # (nobody slides: a plain add costs less than a masked one)
            self.velocity += change
        else:
            np.add(self.velocity, change, out=self.velocity, where=upright[..., None])
        tired = self.tired + _TIRING_OR_RECOVERING[(self.sprinting & moving).view(np.uint8)]
        np.minimum(np.maximum(tired, _0F), _1F, out=self.tired)

    def _physics(self, playing: np.ndarray | None) -> None:
        bodies, n = self._bodies, self.n
        self._pack()
        self._step_spaces(range(self.n_games) if playing is None else playing.tolist())
        self.position[...] = bodies[:, :n, :2]
        self.velocity[...] = bodies[:, :n, 2:]
        beyond = np.abs(self.position) > _BOUNDS
        if np.count_nonzero(beyond):  # players stay around the lines
            outside = beyond.any(axis=2)
            self.position[outside] = np.minimum(np.maximum(self.position[outside], -_BOUNDS), _BOUNDS)
            self.velocity[outside] = 0.0
        self.ball[:, :2] = bodies[:, n, :2]
        self.ball_velocity[:, :2] = bodies[:, n, 2:]
        holding = _indices((self.mode != _NORMAL) & (self.set_piece_taker > _NOBODY))
        if len(holding):
            self._keep_off_set_piece(holding)

    def _pack(self, games: np.ndarray | slice = _ALL) -> None:
        """``games``' players and ball into ``_bodies``, the layout of the spaces' bodies."""
        bodies, n = self._bodies, self.n
        if isinstance(games, slice):
            np.concatenate((self.position, self.velocity), axis=2, out=bodies[:, :n])
            bodies[:, n, :2], bodies[:, n, 2:] = self.ball[:, :2], self.ball_velocity[:, :2]
        else:
            bodies[games, :n] = np.concatenate((self.position[games], self.velocity[games]), axis=2)
            bodies[games, n] = np.concatenate((self.ball[games, :2], self.ball_velocity[games, :2]), axis=1)

    def _step_spaces(self, games: Iterable[int], substeps: int = _PHYSICS["substeps"]) -> None:
        """Each of ``games``' pymunk spaces: its bodies set from ``_bodies``, stepped ``substeps`` times, and read
        back into it."""
        n, dt = self.n, 1.0 / _PHYSICS["substeps"]
        if _DIRECT is None:  # pymunk's batch functions, one call per space
            read = self._get_buffer
            set_bodies, get_bodies = pymunk.batch.set_space_bodies, pymunk.batch.get_space_bodies
            for game in games:
                space = self.spaces[game]
                set_bodies(space, _FIELDS, self._set_buffers[game])
                for _ in range(substeps):
                    space.step(dt)
                read.clear()
                get_bodies(space, _FIELDS, read)
                self._bodies[game] = np.frombuffer(read.float_buf(), dtype=np.float64).reshape(n + 2, 4)
            return
        # The same C calls without pymunk's Python wrappers around them (a third of the time at this size).
        ffi, lib, set_each, get_each = _DIRECT
        each, step, memmove = lib.cpSpaceEachBody, lib.cpSpaceStep, ffi.memmove
        handles, set_data, get_data, out = self._handles, self._set_data, self._get_data, self._bodies_c
        read = get_data.floatArray
        size = (n + 2) * 4
        nbytes = size * ffi.sizeof("cpFloat")
        for game in games:
            handle, data = handles[game], set_data[game]
            data.floatArray.num = 0
            each(handle, set_each, data)
            for _ in range(substeps):
                step(handle, dt)
            read.num = 0
            each(handle, get_each, get_data)
            memmove(out + game * size, read.arr, nbytes)

    def _keep_off_set_piece(self, games: np.ndarray) -> None:
        """Until a set piece is taken, the other team stays ``set_piece_distance`` from the ball."""
        spot, keep_out = self.ball[games, None, :2], _RULES["set_piece_distance"]
        offset = self.position[games] - spot
        distance = _norm(offset)
        close = self._of_team[1 - self.team[self.set_piece_taker[games]]] & (distance < keep_out)
        if not np.count_nonzero(close):
            return
        rows, players = np.nonzero(close)
        offset, distance = offset[rows, players], distance[rows, players, None]
        away = np.zeros((len(players), 2))  # from the very spot: towards his own goal
        away[:, 0] = -self.sign[players]
        direction = np.where(distance > 1e-9, offset / np.where(distance > 1e-9, distance, 1.0), away)
        moved = np.minimum(np.maximum(spot[rows, 0] + direction * keep_out, -_BOUNDS), _BOUNDS)
        self.position[games[rows], players] = moved
        self.velocity[games[rows], players] = 0.0

    def _carry_ball(self, games: np.ndarray) -> None:
        """The ball at the feet of ``games``' carriers, moving with them."""
        select, rows = self._select(games)
        carrier = self.owner[select]
        self.ball[select, :2] = self.position[rows, carrier] + self.facing[rows, carrier] * _BALL["dribble_offset"]
        self.ball[select, 2] = 0.0
        self.ball_velocity[select, :2] = self.velocity[rows, carrier]
        self.ball_velocity[select, 2] = 0.0

    def _select(self, games: np.ndarray) -> tuple[slice | np.ndarray, np.ndarray]:
        """How to index ``games``' rows: all the games as a slice (a view, at no cost), else ``games``; and their
        row numbers, to pair with one player per game."""
        if len(games) == self.n_games:
            return _ALL, self._rows
        return games, games

    def _update_ball(self) -> None:
        owned = self.owner > _NOBODY
        carried = _indices(owned)
        if len(carried):
            self._carry_ball(carried)
        if len(carried) == self.n_games:
            return
        ball, velocity = self.ball, self.ball_velocity
        free = ~owned
        self.flight_steps += free
        air = free & ((ball[:, 2] > _0F) | (velocity[:, 2] > _0F))
        flying = np.count_nonzero(air)
        if flying:
            up, _ = self._select(_indices(air))  # (every game's ball in the air: a slice)
            ball[up, 2] += velocity[up, 2]
            velocity[up, 2] -= _BALL["gravity"]
            velocity[up, :2] *= _BALL["air_drag"]
            landed = air & (ball[:, 2] <= 0)
            if np.count_nonzero(landed):
                ball[landed, 2] = 0.0
                velocity[landed, 2] = -velocity[landed, 2] * _BALL["bounce"]
                velocity[landed & (velocity[:, 2] < _BALL["gravity"] * 2), 2] = 0.0
        rolling = free & ~air if flying else free
        down, _ = self._select(_indices(rolling))  # (every game's ball rolling: a slice)
        velocity[down, :2] *= _BALL["ground_friction"]

    def _contest(self, previous_ball: np.ndarray, events: StepEvents) -> None:
        """Tackles on the carrier, or who takes a free ball (the first player along its path this step)."""
        owner = self.owner
        free = _indices(owner == _NOBODY)
        tackling = _indices((owner > _NOBODY) & (self.mode == _NORMAL))
        if len(tackling):
            self._tackle(tackling, events)
        if len(free):  # (every game's ball free: its previous places as they are)
            self._take_or_save(free, previous_ball if len(free) == self.n_games else previous_ball[free], events)

    def _tackle(self, games: np.ndarray, events: StepEvents) -> None:
        select, rows = self._select(games)
        carrier = self.owner[select]
        gap = self.position[select] - self.position[rows, carrier][:, None]
        distance = _norm(gap)
        close = self._of_team[1 - self.team[carrier]] & (distance < _KICKS["tackle_radius"])
        if not np.count_nonzero(close):
            return
        # A standing tackle comes from in front or the side: a carrier who has gone past a defender is not tackled
        # from behind (a slide still can).
        close &= _dot(gap, self.facing[rows, carrier][:, None]) > -_KICKS["tackle_behind"] * distance
        close &= self.stun[select] == _0
        trying = _indices(_any(close, 1))
        if not len(trying):  # (nobody in front of him: no chance to draw)
            return
        chance = np.where(self.dribbling[rows, carrier], _KICKS["tackle_chance_dribbling"], _KICKS["tackle_chance"])
        won = np.zeros(len(games), dtype=bool)
        won[trying] = self._draws(games[trying])[0][:, _TACKLE] < chance[trying]
        if np.count_nonzero(won):
            tackler = np.where(close[won], distance[won], np.inf).argmin(axis=1)
            self._gain(games[won], tackler, events)
            events.tackle[games[won]] = tackler

    def _take_or_save(self, games: np.ndarray, previous_ball: np.ndarray, events: StepEvents) -> None:
        """Who takes ``games``' free balls: the first player along the ball's path this step."""
        select, _ = self._select(games)
        path = self.ball[select, :2] - previous_ball
        length2 = _dot(path, path)
        relative = self.position[select] - previous_ball[:, None]
        # Nobody within reach of the ball's path: every player is further than his distance to its start, less the
        # path's length, from it.
        near = _min(_sum(relative * relative, -1), 1) < (np.sqrt(length2) + _REACH) ** 2
        if np.count_nonzero(near) < len(near):
            keep = _indices(near)
            if not len(keep):
                return
            games, previous_ball = games[keep], previous_ball[keep]
            path, length2, relative = path[keep], length2[keep], relative[keep]
            select, _ = self._select(games)
        moving = length2 > _0F
        along = np.where(moving[:, None], _dot(relative, path[:, None]) / np.where(moving, length2, _1F)[:, None], _1F)
        t = np.minimum(np.maximum(along, _0F), _1F)
        gap = _norm(relative - t[..., None] * path[:, None])
        uniform, normal = self._draws(games)
        keeper = self.is_keeper & self._in_own_box(select)
        dive = _BALL["keeper_reach"] + _BALL["keeper_dive"] * np.minimum(self.flight_steps[select], _DIVE_STEPS)
        reach = np.where(keeper, dive[:, None], _BALL["control_radius"])
        height = np.where(keeper, _BALL["keeper_height"], _BALL["control_height"])
        # A moving ball is taken by the players it comes to, not by those it leaves behind (a shot is not
        # blocked by the defender at the shooter's back).
        ahead = along > _0F
        able = (gap < reach) & ahead & (self.ball[select, 2, None] < height)
        able &= (self.cooldown[select] == _0) & (self.stun[select] == _0)
        if not np.count_nonzero(able):  # (nobody can take it: nor block it)
            return
        speed = _norm(self.ball_velocity[select, :2])
        fast = speed > _KICKS["fast_ball"]
        # a fast ball gets past an opponent in its path unless he blocks it
        against = able & fast[:, None] & ~keeper & (self.team[None, :] != self.last_touch_team[select, None])
        able = np.where(against, uniform[:, _SLIDE + self.n :] < _KICKS["block_chance"], able)
        taken = _indices(_any(able, 1))
        if not len(taken):
            return
        rows = taken
        able, t, gap = able[rows], t[rows], gap[rows]
        first = able & (t == _min(np.where(able, t, np.inf), 1, keepdims=True))  # first along the path,
        nearest = first & (gap == _min(np.where(first, gap, np.inf), 1, keepdims=True))  # then nearest it
        player = nearest.argmax(axis=1)
        games, speed, path = games[rows], speed[rows], path[rows]
        their = self.team[player]
        shot_at = (self.last_touch_team[games] != their) & fast[rows]
        saving = keeper[rows, player] & shot_at
        parried = np.zeros(len(games), dtype=bool)
        if np.count_nonzero(saving):
            events.save[games[saving]] = player[saving]
            slow_catch, fast_catch = _KICKS["keeper_catch"]
            catch = np.interp(speed, [_KICKS["fast_ball"], _BALL["shot_speed"]], [slow_catch, fast_catch])
            parried = saving & (uniform[rows, _CATCH] >= catch)
        if np.count_nonzero(parried):  # parried away from goal
            g, p = games[parried], player[parried]
            parry = _KICKS["parry"]
            self.ball_velocity[g, 0] *= -parry["rebound"]
            self.ball_velocity[g, 1] = normal[rows[parried], _PARRY] * parry["sideways"]
            self.ball_velocity[g, 2] = parry["lift"]
            self.last_touch_team[g], self.last_toucher[g] = self.team[p], p
            self.cooldown[g, p] = _PLAYERS["kick_cooldown_steps"]
            # the ball leaves from where he met it (it may have been past him, over the line, by the step's end)
            self.ball[g, :2] = previous_ball[rows[parried]] + t[parried, p][:, None] * path[parried]
            self.flight_steps[g] = 0
        held = ~parried
        offside = held & self.offside_marked[games, player] & (self.last_touch_team[games] == their)
        if np.count_nonzero(offside):
            g, p = games[offside], player[offside]
            events.offside[g] = p
            self.offside_marked[g] = False
            self._restart(g, np.full(len(g), FREE_KICK), 1 - self.team[p], self.position[g, p].copy())
            events.restart[g] = FREE_KICK
            held &= ~offside
        self._gain(games[held], player[held], events)

    def _in_own_box(self, games: slice | np.ndarray) -> np.ndarray:
        box_x, box_y = _PITCH["penalty_box"]
        position = self.position[games]
        return (position[..., 0] * self.sign < -box_x) & (np.abs(position[..., 1]) < box_y)

    def _gain(self, games: np.ndarray, player: np.ndarray, events: StepEvents | None) -> None:
        if not len(games):
            return
        select, _ = self._select(games)
        their = self.team[player]
        if events is not None:
            lost = (self._team_of[self.owner[select]] != their) & (self.last_touch_team[select] != their)
            events.possession_change[games[lost]] = True
        self.owner[select] = player
        self.last_touch_team[select] = their
        self.last_toucher[select] = player
        self.offside_marked[select] = False
        self._carry_ball(games)

    def _take_free_ball(self, games: np.ndarray) -> None:
        offset = self.position[games] - self.ball[games, None, :2]
        distance = _norm(offset)
        near = distance.min(axis=1) < _BALL["control_radius"] * 2
        self._gain(games[near], np.argmin(distance[near], axis=1), None)

    def _out_of_play(self, previous_ball: np.ndarray, events: StepEvents) -> None:
        if not np.count_nonzero(np.abs(self.ball[:, :2]) > _LINES):
            return
        x, y = self.ball[:, 0], self.ball[:, 1]
        over = np.abs(x) > HALF_LENGTH
        touch = ~over & (np.abs(y) > HALF_WIDTH)
        games, modes, teams, spots = [], [], [], []
        g = _indices(over)
        if len(g):
            gx, gy, px, py = x[g], y[g], previous_ball[g, 0], previous_ball[g, 1]
            goal_side = np.where(gx > 0, RIGHT, LEFT)  # the team whose goal line the ball crossed
            crossed = gx != px
            share = np.where(crossed, (np.sign(gx) * HALF_LENGTH - px) / np.where(crossed, gx - px, 1.0), 1.0)
            crossing_y = py + share * (gy - py)
            goal = (np.abs(crossing_y) < GOAL_HALF_WIDTH) & (self.ball[g, 2] < _PITCH["goal_height"])
            scored, scorer = g[goal], 1 - goal_side[goal]
            self.score[scored, scorer] += 1
            events.goal[scored] = scorer
            if "goal" in self.scenario.ends:
                self.done[scored] = True
            else:
                games.append(scored), modes.append(np.full(len(scored), KICKOFF)), teams.append(goal_side[goal])
                spots.append(np.zeros((len(scored), 2)))
            out, side = g[~goal], goal_side[~goal]
            corner = self.last_touch_team[out] == side
            end_x = np.sign(x[out]) * HALF_LENGTH
            games.append(out)
            modes.append(np.where(corner, CORNER, GOAL_KICK))
            teams.append(np.where(corner, 1 - side, side))
            spots.append(
                np.stack(
                    [
                        np.where(corner, end_x, np.sign(x[out]) * (HALF_LENGTH - _RULES["goal_kick_spot"])),
                        np.where(corner, np.sign(y[out]) * HALF_WIDTH, 0.0),
                    ],
                    axis=1,
                )
            )
        g = _indices(touch)
        if len(g):
            games.append(g), modes.append(np.full(len(g), THROW_IN))
            teams.append(1 - np.maximum(self.last_touch_team[g], 0))
            spots.append(np.stack([x[g], np.sign(y[g]) * HALF_WIDTH], axis=1))
        games, modes, teams, spots = (np.concatenate(parts) for parts in (games, modes, teams, spots))
        out = modes != KICKOFF
        events.restart[games] = modes
        if "out" in self.scenario.ends:
            self.done[games[out]] = True
            keep = ~out
            games, modes, teams, spots = games[keep], modes[keep], teams[keep], spots[keep]
        if len(games):
            self._restart(games, modes, teams, spots)

    def _clock(self, events: StepEvents) -> None:
        live = ~self.done
        if "possession" in self.scenario.ends:
            owner_team = self.owner_team
            lost = (self.starting_team > _NOBODY) & (self.owner > _NOBODY) & (owner_team != self.starting_team)
            self.done[live & lost] = True
            live &= ~lost
        if not np.count_nonzero(self._clock_due[self.steps]):
            return
        over = self.steps >= self.scenario.steps
        if np.count_nonzero(over):
            self.done[live & over] = True
            live &= ~over
        half_time = self.steps == _RULES["half_time"]
        if self.scenario.kickoff and np.count_nonzero(half_time):
            half = _indices(live & half_time)
            if len(half):
                team = 1 - self.first_kickoff_team[half]
                self._restart(half, np.full(len(half), KICKOFF), team, np.zeros((len(half), 2)))
                events.restart[half] = KICKOFF

    # ------------------------------------------------------------------ restarts

    def _restart(self, games: np.ndarray, mode: np.ndarray, team: np.ndarray, spot: np.ndarray) -> None:
        """Start set pieces: in game ``games[k]``, ``team[k]`` restarts from ``spot[k]`` with ``mode[k]``; its taker
        holds the ball until he kicks."""
        self.ball_velocity[games] = 0.0
        self.ball[games, :2] = spot
        self.ball[games, 2] = 0.0
        self.offside_marked[games] = False
        self.direction[games] = 0
        self.stun[games] = 0
        self.cooldown[games] = 0
        taker = np.where(mode == GOAL_KICK, self._goal_kick_taker[team], self._kickoff_taker[team])
        kickoff = mode == KICKOFF
        if np.count_nonzero(kickoff):
            g = games[kickoff]
            self.position[g] = self._start_world
            self.velocity[g] = 0.0
            first = kickoff & (self.steps[games] == 0)
            self.first_kickoff_team[games[first]] = team[first]
        nearest = _indices(~kickoff & (mode != GOAL_KICK))
        if len(nearest):  # the outfield player nearest the spot
            offset = self.position[games[nearest]] - spot[nearest, None]
            distance = _norm(offset)
            taker[nearest] = np.argmin(np.where(self._outfield[team[nearest]], distance, np.inf), axis=1)
        # The taker faces into the pitch (towards its centre; at a kickoff, the way his team attacks), behind the spot.
        length = _norm(spot)
        placed = (spot[:, 0] != 0) | (spot[:, 1] != 0)
        attack = np.stack([self.sign[taker], np.zeros(len(games))], axis=1)
        inward = np.where(placed[:, None], -spot / np.where(placed, length, 1.0)[:, None], attack)
        self.facing[games, taker] = inward
        self.position[games, taker] = spot - inward * _BALL["dribble_offset"]
        self.velocity[games, taker] = 0.0
        self.mode[games], self.set_piece_taker[games], self.set_piece_timer[games] = mode, taker, 0
        self._keep_off_set_piece(games)
        self.owner[games] = taker
        self.last_touch_team[games] = team
        self._carry_ball(games)


class _Row:
    """One game's row of a :class:`FootballGames` array (a view: writing to it writes to the game)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, game: FootballGame, owner: type) -> np.ndarray:
        return getattr(game.games, self.name)[game.index]

    def __set__(self, game: FootballGame, value: Any) -> None:
        getattr(game.games, self.name)[game.index] = value


class _Scalar(_Row):
    """One game's value of a per-game :class:`FootballGames` array, as a Python int (or bool)."""

    def __init__(self, kind: type = int) -> None:
        self.kind = kind

    def __get__(self, game: FootballGame, owner: type) -> Any:
        return self.kind(getattr(game.games, self.name)[game.index])


class FootballGame:
    """One football match (or scenario) on pymunk: :meth:`reset`, then :meth:`step` with one action per player.

    It is a game of a :class:`FootballGames` (``self.games``, game ``self.index``;
    by default a batch of this one game): the same rules, arrays and random
    numbers as each game of a batch.  Its state reads as one game's:
    ``position`` is ``(n, 2)``, ``owner`` an int.  A game of a larger batch is
    a view of it (to read, or to draw); the batch steps it.
    """

    position, velocity, facing, direction, sprinting, dribbling = _Row(), _Row(), _Row(), _Row(), _Row(), _Row()
    tired, stun, cooldown, offside_marked, ball, ball_velocity, score = (_Row() for _ in range(7))
    owner, last_touch_team, last_toucher, flight_steps, mode = _Scalar(), _Scalar(), _Scalar(), _Scalar(), _Scalar()
    set_piece_taker, set_piece_timer, first_kickoff_team, starting_team = _Scalar(), _Scalar(), _Scalar(), _Scalar()
    steps, done = _Scalar(), _Scalar(bool)

    def __init__(
        self, scenario: Scenario | str = "full_game", games: FootballGames | None = None, index: int = 0
    ) -> None:
        self.games = FootballGames(scenario) if games is None else games
        if not 0 <= index < self.games.n_games:
            raise ValueError(f"game {index} is not one of the batch's {self.games.n_games} games")
        self.index = index
        for name in (
            "scenario", "n_left", "n_right", "n", "team", "sign", "roles", "is_keeper", "team_players", "team_slices",
            "start_frame", "extra_pass_noise", "extra_shot_noise",
        ):  # fmt: skip
            setattr(self, name, getattr(self.games, name))

    def _alone(self) -> None:
        if self.games.n_games != 1:
            raise RuntimeError(f"game {self.index} is one of {self.games.n_games}: reset and step the batch")

    def reset(self, seed: int | None = None) -> None:
        self._alone()
        self.games.reset([0], [seed])

    @property
    def owner_team(self) -> int:
        return -1 if self.owner < 0 else int(self.team[self.owner])

    def active_player(self, team: int) -> int:
        """GRF's active player: the team's ball carrier, else its player nearest to the ball."""
        return int(self.games.active_players(team)[self.index])

    def sticky_actions(self) -> np.ndarray:
        """GRF's sticky vector per player: the eight directions one-hot, then sprint, dribble."""
        return self.games.sticky_actions()[self.index]

    def step(self, actions: np.ndarray) -> Events:
        """Play one step (0.1 s) with ``actions[i]`` (0..18) for player ``i``; the caller checks the ids."""
        self._alone()
        if self.done:
            raise RuntimeError("the game is over; call reset()")
        return self.games.step(np.asarray(actions)[None]).of(0)

    def _move_player(self, player: int, xy: np.ndarray) -> None:
        """Put ``player`` at ``xy``, standing."""
        self.position[player] = xy
        self.velocity[player] = 0.0

    def _gain(self, player: int, events: Events | None = None) -> None:
        """Give ``player`` the ball."""
        self.games._gain(np.array([self.index]), np.array([player]), None)
