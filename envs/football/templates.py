"""Football's option templates (the paper's A.4.1): scripted controllers for the left team, and the hierarchy.

Every template drives the ball carrier as the paper describes and lets the
built-in AI (at the teammates' difficulty) play the other ten players.  "The
team has the ball" means it holds it or the ball is in flight from its last
touch, so a pass does not count as losing it.  Every template also ends
after 200 steps.

=======================  ============================  ===============================================
template                 precondition                  terminates when
=======================  ============================  ===============================================
charge to the goal       the team has the ball         the carrier is within 0.3 of (1, 0), or ball lost
maintain possession      the team has the ball         the carrier reaches x >= 0.5, or the ball is lost
shoot                    the team has the ball         the ball has left the shooter
attack and score goals   the team has the ball         the ball is lost (a goal hands it over too)
defend                   the team does not have it     the team has the ball
=======================  ============================  ===============================================

Level 1 ("win the game", tasks ``easy``, ``medium``, ``hard``) chooses
between attack and defend; level 2 (``easy-attack`` ...) learns to attack
with charge, maintain possession and shoot.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ot_bench.data import load_toml
from ot_bench.hierarchy import Hierarchy, Node
from ot_bench.options import ClosedLoopTemplate

from .ai import DIFFICULTIES, direction_action
from .engine import (
    HALF_WIDTH,
    HIGH_PASS,
    IDLE,
    LONG_PASS,
    RELEASE_SPRINT,
    RULES,
    SCENARIO_DATA,
    SHORT_PASS,
    SHOT,
    SPRINT,
    Role,
)
from .team import ACADEMY_TASKS, FootballTeamEnv, task_name

HYPERPARAMETERS = load_toml(Path(__file__).with_name("hyperparameters.toml"))
TIMEOUT = int(HYPERPARAMETERS["template_timeout"])
GOAL = np.array([1.0, 0.0])
CHARGE_DISTANCE, SHOOT_DISTANCE, CHARGE_LINE = 0.3, 0.25, 0.5  # the paper's A.4.1
# "Maintain possession" looks for free space in these five directions, right first (team frame).
_FREE_DIRECTIONS = np.array([[1.0, 0.0], [1.0, -1.0], [1.0, 1.0], [0.0, -1.0], [0.0, 1.0]])
_FREE_DIRECTIONS /= np.linalg.norm(_FREE_DIRECTIONS, axis=1, keepdims=True)
_LOOK_AHEAD, _CORRIDOR, _CROWD = 0.15, 0.05, 0.1

Controller = Callable[[FootballTeamEnv], np.ndarray]
# The academy's opponents play at GRF's 0.6, our "medium": its level-2 values of Table 10 apply.
ACADEMY_LEVEL = next(name for name, value in DIFFICULTIES.items() if value == SCENARIO_DATA["academy"]["difficulty"])


def _carrier(env: FootballTeamEnv) -> int:
    """The left player holding the ball, or -1."""
    return env.game.owner if env.game.owner_team == 0 else -1


def has_ball(env: FootballTeamEnv) -> bool:
    return env.in_possession()


def _lacks_ball(env: FootballTeamEnv) -> bool:
    return not env.in_possession()


def _steer(env: FootballTeamEnv, player: int, heading: np.ndarray, sprint: bool) -> int:
    """The action that sets ``player`` running along ``heading``, then switches sprint as wanted."""
    wanted = int(direction_action(heading[None])[0])
    if env.game.direction[player] != wanted:
        return wanted
    if sprint != bool(env.game.sprinting[player]):
        return SPRINT if sprint else RELEASE_SPRINT
    return IDLE


def _team_with_carrier(env: FootballTeamEnv, carrier_action: Callable[[int], int]) -> np.ndarray:
    """The built-in AI's actions for the team, the carrier's replaced by ``carrier_action(carrier)``."""
    actions = env.team_ai.act(env.game)
    carrier = _carrier(env)
    if carrier >= 0:
        actions[carrier] = carrier_action(carrier)
    return actions


def charge(env: FootballTeamEnv) -> np.ndarray:
    """The carrier sprints straight at the centre of the goal, in the nearest of the 8 directions."""
    return _team_with_carrier(env, lambda p: _steer(env, p, GOAL - env.game.position[p], sprint=True))


def _charged(env: FootballTeamEnv) -> bool:
    carrier = _carrier(env)
    near = carrier >= 0 and np.linalg.norm(env.game.position[carrier] - GOAL) < CHARGE_DISTANCE
    return bool(near) or not env.in_possession()


def _free_direction(env: FootballTeamEnv, carrier: int) -> np.ndarray | None:
    """The first of the five directions with no opponent in a corridor ahead of the carrier, or None."""
    game = env.game
    ahead = game.position[game.team_players[1]] - game.position[carrier]
    along = ahead @ _FREE_DIRECTIONS.T  # (opponents, directions)
    across = np.abs(ahead[:, None, 0] * _FREE_DIRECTIONS[None, :, 1] - ahead[:, None, 1] * _FREE_DIRECTIONS[None, :, 0])
    blocked = ((along > 0) & (along < _LOOK_AHEAD) & (across < _CORRIDOR)).any(axis=0)
    inside = np.abs(game.position[carrier, 1] + _FREE_DIRECTIONS[:, 1] * _LOOK_AHEAD) < HALF_WIDTH
    free = np.flatnonzero(~blocked & inside)
    return _FREE_DIRECTIONS[free[0]] if len(free) else None


def _open_teammate(env: FootballTeamEnv, carrier: int) -> int:
    """The teammate with the fewest opponents around him who could intercept; ties go to the more forward."""
    game = env.game
    mates = np.setdiff1d(game.team_players[0], [carrier])
    if len(mates) == 0:  # a scenario's lone attacker: nobody to pass to
        return carrier
    gaps = np.linalg.norm(game.position[mates, None] - game.position[game.team_players[1]][None], axis=2)
    crowd = (gaps < _CROWD).sum(axis=1)
    return int(mates[np.lexsort((-game.position[mates, 0], crowd))[0]])


def maintain_possession(env: FootballTeamEnv) -> np.ndarray:
    """Move on slowly through free space, two wingers in support; with none, pass to the most open teammate."""
    game = env.game
    actions = env.team_ai.act(game)
    carrier = _carrier(env)
    if carrier < 0:
        return actions
    direction = _free_direction(env, carrier)
    if direction is not None:
        actions[carrier] = _steer(env, carrier, direction, sprint=False)
        outfield = np.setdiff1d(game.team_players[0][game.roles[game.team_players[0]] != Role.GK], [carrier])
        wingers = outfield[np.argsort(np.linalg.norm(game.position[outfield] - game.position[carrier], axis=1))[:2]]
        for winger, side in zip(wingers, (-1.0, 1.0), strict=False):
            spot = game.position[carrier] + np.array([0.1, side * 0.15])
            spot[1] = np.clip(spot[1], -HALF_WIDTH + 0.02, HALF_WIDTH - 0.02)
            actions[winger] = _steer(env, winger, spot - game.position[winger], sprint=False)
        return actions
    receiver = _open_teammate(env, carrier)
    if receiver == carrier:  # alone: on towards the goal
        actions[carrier] = _steer(env, carrier, GOAL - game.position[carrier], sprint=False)
        return actions
    offset = game.position[receiver] - game.position[carrier]
    distance = float(np.linalg.norm(offset))
    if offset @ game.facing[carrier] < np.cos(np.pi / 8) * distance:  # face him first: passes follow the direction
        actions[carrier] = int(direction_action(offset[None])[0])
    else:
        actions[carrier] = SHORT_PASS if distance < 0.3 else LONG_PASS if distance < 0.6 else HIGH_PASS
    return actions


def _crossed_line(env: FootballTeamEnv) -> bool:
    carrier = _carrier(env)
    return (carrier >= 0 and env.game.position[carrier, 0] >= CHARGE_LINE) or not env.in_possession()


def shoot(env: FootballTeamEnv) -> np.ndarray:
    """The environment's shot action for the carrier."""
    return _team_with_carrier(env, lambda p: SHOT)


def _shot_taken(env: FootballTeamEnv) -> bool:
    return _carrier(env) < 0


ATTACK_PHASES = ("charge", "maintain-possession", "shoot")  # the attack level's templates, in action order


def attack_phase(env: FootballTeamEnv) -> str:
    """Which of the attack's templates the state calls for: shoot within 0.25 of the goal, charge from
    x >= 0.5, otherwise maintain possession (the paper's A.4.1)."""
    carrier = _carrier(env)
    if carrier >= 0 and env.game.position[carrier, 0] >= CHARGE_LINE:
        return "shoot" if np.linalg.norm(env.game.position[carrier] - GOAL) < SHOOT_DISTANCE else "charge"
    return "maintain-possession"


def attack(env: FootballTeamEnv) -> np.ndarray:
    """The composition of charge, maintain possession and shoot, as :func:`attack_phase` picks them."""
    return _TEMPLATES[attack_phase(env)][1](env)


def defend(env: FootballTeamEnv) -> np.ndarray:
    """The built-in AI's play for the whole team: block attempts on goal and win the ball back."""
    return env.team_ai.act(env.game)


def play(env: FootballTeamEnv) -> np.ndarray:
    """The scripted game policy: attack when the team has the ball, else defend."""
    return attack(env) if env.in_possession() else defend(env)


def _never(env: FootballTeamEnv) -> bool:
    return False


_TEMPLATES: dict[str, tuple[str, Controller, Callable[[FootballTeamEnv], bool], Callable[[FootballTeamEnv], bool]]] = {
    # key: (name, controller, termination, precondition)
    "charge": ("charge to the goal", charge, _charged, has_ball),
    "maintain-possession": ("maintain possession", maintain_possession, _crossed_line, has_ball),
    "shoot": ("shoot", shoot, _shot_taken, has_ball),
    "defend": ("defend", defend, has_ball, _lacks_ball),
}


def _attack_task(task: str) -> str | None:
    """The difficulty of an attack: ``easy-attack`` -> ``easy``; an academy scenario (``academy-corner``) is an
    attack against the academy's opponents, GRF's 0.6 (medium); anything else -> None."""
    if task in ACADEMY_TASKS:
        return ACADEMY_LEVEL
    level, _, kind = task.partition("-")
    return level if kind == "attack" and level in DIFFICULTIES else None


def template(name: str) -> ClosedLoopTemplate:
    """The template for ``name``: a game task (``easy``), an attack task (``easy-attack``) or a controller."""
    if name in DIFFICULTIES:
        return ClosedLoopTemplate("attack or defend", _never, RULES["rules"]["full_time"], play)
    if _attack_task(name):  # an attack task, or an academy scenario: both are attacks from possession
        return ClosedLoopTemplate("attack and score goals", _lacks_ball, TIMEOUT, attack, can_start=has_ball)
    if name in _TEMPLATES:
        label, controller, termination, precondition = _TEMPLATES[name]
        return ClosedLoopTemplate(label, termination, TIMEOUT, controller, can_start=precondition)
    raise ValueError(
        f"unknown football template {name!r}; valid: {', '.join(DIFFICULTIES)}, "
        f"{', '.join(task_name(d, 'attack') for d in DIFFICULTIES)}, {', '.join(ACADEMY_TASKS)}, "
        f"{', '.join(_TEMPLATES)}"
    )


def node(task: str) -> Node | None:
    """Level 1 ``easy`` over {``easy-attack``, defend}; level 2 ``easy-attack`` over {charge, maintain, shoot};
    an academy scenario, one level over {charge, maintain, shoot}."""
    if task in DIFFICULTIES:
        gamma = HYPERPARAMETERS["level1"]["discount"][task]
        return Node(task, (task_name(task, "attack"), "defend"), primitives=False, horizon=None, gamma=gamma)
    if level := _attack_task(task):
        gamma = HYPERPARAMETERS["level2"]["discount"][level]
        # An attack's env pays the game's goals: so does an attack inside a game.
        return Node(task, ATTACK_PHASES, primitives=False, horizon=None, gamma=gamma, reward="root")
    return None


def node_hyperparameters(task: str) -> dict[str, float]:
    """Table 10's values for learning ``task`` (level 1: a difficulty; level 2: an attack), in the learners' names."""
    difficulty = _attack_task(task) or task
    table = HYPERPARAMETERS["level2" if _attack_task(task) else "level1"]
    memory = int(table["memory_size"][difficulty])
    return {
        "memory_size": memory,
        "batch_size": round(HYPERPARAMETERS["batch_fraction"] * memory),
        "learn_every": int(table["learn_every"][difficulty]),
        "learning_rate": float(table["learning_rate"][difficulty]),
    }


def hierarchy(task: str) -> Hierarchy:
    return Hierarchy.build("football", task, node)
