"""Football's option templates, hierarchy, scripted policy and the strength of the built-in AI."""

import numpy as np
import pytest

from ot_bench.envs.football import FootballExpert, FootballTeamEnv
from ot_bench.envs.football.expert import goal_differences
from ot_bench.envs.football.templates import GOAL, play, template
from ot_bench.registry import make, resolve
from ot_bench.wrappers import OptionPolicy, compose


def test_the_hierarchy_is_the_papers():
    world, task = resolve("football/easy")
    levels = world.hierarchy(task).levels
    assert [(n.task, n.subtasks) for n in levels[0]] == [("easy", ("easy-attack", "defend"))]
    assert [(n.task, n.subtasks) for n in levels[1]] == [("easy-attack", ("charge", "maintain-possession", "shoot"))]
    assert levels[0][0].gamma == 0.9 and world.hierarchy("hard").levels[1][0].gamma == 0.96  # Table 10
    assert not any(node.primitives for level in levels for node in level)


def test_level_one_offers_attack_and_defend_with_their_preconditions():
    env = make("football/easy", level=1)
    observation, _ = env.reset(seed=0)  # our kickoff: we have the ball
    assert observation.tolist() == [0.0, 1.0, 0.0]  # level 1 sees ball ownership only (the paper's A.4.1)
    assert make("football/easy", level=2).reset(seed=0)[0].shape == (115,)
    _, _, _, _, info = env.step(1)  # defend cannot start
    assert info["precondition_failed"] and info["duration"] == 1
    _, _, _, _, info = env.step(0)
    assert not info["precondition_failed"] and info["option"] == "attack and score goals"
    assert 1 <= info["duration"] <= 200 and info["discount"] == 0.9
    assert not env.unwrapped.in_possession() or info["duration"] == 200


def test_charge_runs_at_the_goal_until_within_0_3():
    env = FootballTeamEnv("easy", scenario="academy_empty_goal")
    env.reset(seed=0)
    charge = template("charge")
    for _ in range(charge.timeout):
        env.step(charge.controller(env))
        if charge.termination(env):
            break
    carrier = env.game.owner
    assert carrier == 1 and np.linalg.norm(env.game.position[carrier] - GOAL) < 0.3  # GRF's CB, next to the ball


def test_shoot_releases_the_ball_towards_the_goal_in_one_step():
    env = FootballTeamEnv("easy", scenario="academy_3_vs_1_with_keeper")
    env.reset(seed=0)
    shoot = template("shoot")
    env.step(shoot.controller(env))
    assert shoot.termination(env) and env.game.ball_velocity[0] > 0.05


def test_the_attack_template_scores_on_an_empty_goal():
    goals = 0
    for seed in range(5):
        env = FootballTeamEnv("easy", scenario="academy_empty_goal")
        env.reset(seed=seed)
        terminated = truncated = False
        while not (terminated or truncated):
            _, _, terminated, truncated, info = env.step(template("easy-attack").controller(env))
        goals += info["is_success"]
    assert goals >= 4


def test_academy_episodes_end_at_a_goal_the_ball_out_or_lost():
    for seed in range(3):
        env = FootballTeamEnv("hard", scenario="academy_3_vs_1_with_keeper")
        env.reset(seed=seed)
        steps, terminated = 0, False
        while not terminated:
            _, _, terminated, _, info = env.step(template("easy-attack").controller(env))
            steps += 1
        game = env.game
        ended = info["goal"] >= 0 or game.owner_team == 1 or abs(game.ball[0]) > 1 or abs(game.ball[1]) > 0.42
        assert steps < 400 and ended


def test_the_attack_task_ends_when_the_ball_is_lost_or_a_goal_scored():
    env = FootballTeamEnv("hard", task="attack")
    env.reset(seed=0)
    steps, terminated = 0, False
    while not terminated:
        _, _, terminated, _, info = env.step(np.zeros(11, dtype=np.int64))  # standing still loses the ball
        steps += 1
    assert steps < 3000 and not info["is_success"] and not env.in_possession()


def test_an_attack_from_a_games_state_ends_when_the_team_loses_the_ball():
    game = FootballTeamEnv("hard")
    game.reset(seed=2)
    while game.in_possession():  # our kickoff: play on until the opponents have the ball,
        game.step(np.zeros(11, dtype=np.int64))
    while game.game.owner_team != 0:  # then until we win it back: where level 1 calls the attack
        game.step(play(game))
    state = game.snapshot()
    attack = FootballTeamEnv("hard", task="attack")
    attack.reset(seed=0, options={"state": state})
    assert attack.game.steps == state["steps"] > 0 and attack.in_possession()
    np.testing.assert_array_equal(attack.game.position, state["position"])
    terminated, steps = False, 0
    while not terminated:
        _, _, terminated, _, info = attack.step(np.zeros(11, dtype=np.int64))  # standing still loses it
        steps += 1
    assert not info["is_success"] and not attack.in_possession() and steps < 3000 - state["steps"]


def test_a_composed_agent_acts_on_the_raw_env_with_eleven_actions():
    env = make("football/easy")
    agent = compose(
        "football/easy",
        {"easy": lambda observation: 0 if observation[95] or observation[94] else 1, "easy-attack": lambda o: 1},
        env,
    )
    policy = OptionPolicy(agent, env)
    observation, _ = env.reset(seed=0)
    for _ in range(300):
        action = policy.act(observation)
        assert env.action_space.contains(np.asarray(action))
        observation, *_ = env.step(action)


def test_the_expert_picks_each_levels_template():
    level2 = make("football/easy", level=2)
    level2.reset(seed=0)
    assert FootballExpert(level2).act() == 1  # at the kickoff: far from goal, maintain possession
    level1 = make("football/easy", level=1)
    level1.reset(seed=0)
    assert FootballExpert(level1).act() == 0


def test_hard_beats_easy_and_the_scripted_policy_beats_easy_and_random_loses():
    assert sum(goal_differences("hard", "easy", range(3))) > 0
    assert sum(goal_differences("scripted", "easy", range(2))) > 0
    assert sum(goal_differences("random", "easy", range(2))) < 0


@pytest.mark.parametrize("left", ["medium", "random"])
def test_matches_played_together_report_as_each_game_played_alone(left):
    from ot_bench.envs.football.expert import play_match, play_matches

    together = [stats.report() for stats in play_matches(left, "easy", [3, 4])]
    alone = [play_match(left, "easy", seed).report() for seed in (3, 4)]
    assert repr(together) == repr(alone)  # (repr: a report's NaN, a side with no shot, equals itself)
    assert together[0] != together[1]
