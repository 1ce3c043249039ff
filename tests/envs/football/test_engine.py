"""The football game's rules, physics and determinism, on the pure engine and the adapters."""

import gc

import numpy as np
import pytest

from ot_bench.envs.football import FootballTeamEnv
from ot_bench.envs.football.engine import (
    CORNER,
    FREE_KICK,
    GOAL_KICK,
    KICKOFF,
    LONG_PASS,
    NORMAL,
    RELEASE_DIRECTION,
    SHORT_PASS,
    THROW_IN,
    Events,
    FootballGame,
    FootballGames,
)
from ot_bench.envs.football.match import Match
from ot_bench.envs.football.observation import Observer, observation_space
from ot_bench.envs.football.templates import play

IDLE = np.zeros(22, dtype=np.int64)


def open_play(seed: int = 0) -> FootballGame:
    """A full game in normal play with the ball loose at the centre spot and every player standing still."""
    game = FootballGame("full_game")
    game.reset(seed)
    game.mode, game.set_piece_taker, game.owner = NORMAL, -1, -1
    game.ball[:] = 0.0
    return game


def set_ball(game: FootballGame, xyz, velocity, touched_by: int) -> None:
    game.owner = -1
    game.ball[:] = xyz
    game.ball_velocity[:] = velocity
    game.last_touch_team = touched_by  # (pymunk's bodies take the arrays' state at every step)


def clear_area(game: FootballGame, centre, radius: float = 0.15) -> None:
    """Move every player away from ``centre`` (to the far touchline), so nobody takes the ball there."""
    for player in range(game.n):
        if np.linalg.norm(game.position[player] - centre) < radius:
            game._move_player(player, np.array([game.position[player, 0] * 0.5, 0.4]))


def test_a_ball_into_the_goal_scores_and_the_other_team_kicks_off():
    game = open_play()
    clear_area(game, np.array([0.97, 0.0]))
    set_ball(game, (0.93, 0.01, 0.0), (0.03, 0.0, 0.0), touched_by=0)
    for _ in range(5):
        events = game.step(IDLE)
        if events.goal >= 0:
            break
    assert events.goal == 0 and game.score.tolist() == [1, 0]
    assert game.mode == KICKOFF and game.owner_team == 1 and np.allclose(game.ball[:2], 0.0, atol=0.02)


def test_over_the_bar_is_a_goal_kick_and_a_defenders_touch_a_corner():
    game = open_play()
    clear_area(game, np.array([0.97, 0.0]))
    set_ball(game, (0.98, 0.0, 0.1), (0.03, 0.0, 0.0), touched_by=0)  # above the crossbar
    game.step(IDLE)
    assert game.score.tolist() == [0, 0] and game.mode == GOAL_KICK and game.owner_team == 1
    assert game.roles[game.owner] == 0  # the goalkeeper takes it

    game = open_play()
    clear_area(game, np.array([0.97, 0.2]))
    set_ball(game, (0.98, 0.2, 0.0), (0.04, 0.0, 0.0), touched_by=1)  # the defenders put it out
    game.step(IDLE)
    assert game.mode == CORNER and game.owner_team == 0
    assert np.allclose(np.abs(game.ball[:2]), [1.0, 0.42], atol=0.03)


def test_over_the_touchline_is_a_throw_in_for_the_other_team():
    game = open_play()
    clear_area(game, np.array([0.2, 0.4]))
    set_ball(game, (0.2, 0.41, 0.0), (0.0, 0.03, 0.0), touched_by=0)
    game.step(IDLE)
    assert game.mode == THROW_IN and game.owner_team == 1 and abs(game.ball[1]) == pytest.approx(0.42, abs=0.02)


def test_a_pass_to_a_player_in_an_offside_position_gives_a_free_kick():
    game = open_play()
    for i, player in enumerate(game.team_players[1]):
        if game.roles[player] != 0:  # every outfield defender well upfield, out of the pass's way
            game._move_player(player, np.array([0.3 + 0.02 * i, 0.35]))
    passer, receiver = 9, 10
    game._move_player(passer, np.array([0.2, 0.0]))
    game._move_player(receiver, np.array([0.7, 0.0]))
    game._gain(passer, Events())
    game.facing[passer] = [1.0, 0.0]
    actions = IDLE.copy()
    actions[passer] = LONG_PASS
    for _ in range(40):
        game.step(actions)
        actions = IDLE
        if game.mode != NORMAL:
            break
    assert game.mode == FREE_KICK and game.owner_team == 1


def test_set_pieces_time_out_into_a_short_pass_and_half_time_restarts_with_the_other_team():
    game = FootballGame("full_game")
    game.reset(0)
    assert game.mode == KICKOFF and game.owner_team == 0
    kicks = [game.step(IDLE).kicks for _ in range(25)]
    assert kicks[-1] and kicks[-1][0][1] == SHORT_PASS and not any(kicks[:-1])
    while game.steps < 1500:
        game.step(IDLE)
    assert game.mode == KICKOFF and game.owner_team == 1
    while not game.done:
        game.step(IDLE)
    assert game.steps == 3000
    with pytest.raises(RuntimeError, match="game is over"):
        game.step(IDLE)


def test_a_ball_in_the_air_cannot_be_controlled_until_it_comes_down():
    game = open_play()
    clear_area(game, np.zeros(2))
    player = 5
    game._move_player(player, np.array([0.0, 0.0]))
    set_ball(game, (-0.01, 0.0, 0.2), (0.005, 0.0, 0.0), touched_by=1)
    game.step(IDLE)
    assert game.owner == -1  # it flies over his head
    set_ball(game, (-0.01, 0.0, 0.0), (0.005, 0.0, 0.0), touched_by=1)
    game.step(IDLE)
    assert game.owner == player


def test_directions_are_sticky_until_released():
    game = open_play()
    actions = IDLE.copy()
    actions[5] = 5  # right
    game.step(actions)
    for _ in range(10):
        game.step(IDLE)
    assert game.velocity[5, 0] > 0.01 and game.direction[5] == 5
    actions = IDLE.copy()
    actions[5] = RELEASE_DIRECTION
    game.step(actions)
    for _ in range(10):
        game.step(IDLE)
    assert np.linalg.norm(game.velocity[5]) < 1e-6


def test_the_right_team_sees_the_game_mirrored():
    game = FootballGame("full_game")
    game.reset(0)
    left, right = Observer(game, 0).simple115(), Observer(game, 1).simple115()
    np.testing.assert_allclose(left[:22], game.position[:11].ravel(), atol=1e-6)
    np.testing.assert_allclose(right[:22], -game.position[11:].ravel(), atol=1e-6)
    np.testing.assert_allclose(right[44:66], -game.position[:11].ravel(), atol=1e-6)
    assert left[95] == 1.0 and right[96] == 1.0  # the left team holds the ball at its kickoff


def test_small_teams_are_padded_with_minus_one():
    game = FootballGame("academy_empty_goal")  # GRF's: our keeper and a CB; their keeper
    game.reset(0)
    vector = Observer(game, 0).simple115()
    assert np.all(vector[4:22] == -1.0) and np.all(vector[46:66] == -1.0)


def test_same_seed_same_game_and_another_seed_another():
    def trajectory(seed):
        env = FootballTeamEnv("medium")
        observations = [env.reset(seed=seed)[0]]
        for _ in range(400):
            observations.append(env.step(play(env))[0])
        return np.array(observations)

    first = trajectory(7)
    np.testing.assert_array_equal(first, trajectory(7))
    assert not np.array_equal(first, trajectory(8))


def test_a_snapshot_restored_with_the_games_seed_plays_on_as_the_game_did():
    def steps(env, count):
        return np.array([env.step(play(env))[0] for _ in range(count)])

    env = FootballTeamEnv("hard")
    env.reset(seed=5)
    steps(env, 150)  # mid-game: players moving, the ball in play
    snapshot = env.snapshot()
    ahead = steps(env, 200)
    other = FootballTeamEnv("hard")
    _, info = other.reset(seed=5, options={"state": snapshot})
    assert other.game.steps == 150 and info["score"] == tuple(snapshot["score"])
    restored = steps(other, 200)
    # pymunk's contact impulses of the last step are not state: they start afresh, a difference of float rounding
    # at first (a field left out of the snapshot, the players' fatigue or sticky directions, is 1e-4 in 2 steps)
    np.testing.assert_allclose(restored[:10], ahead[:10], rtol=0, atol=1e-5)
    assert not np.allclose(restored, ahead, rtol=0, atol=1e-5)  # then the game's chaos takes over
    other.reset(seed=5, options={"state": snapshot})
    np.testing.assert_array_equal(steps(other, 200), restored)  # but a restored game is as deterministic as any


def test_a_snapshot_restores_into_a_game_of_a_batch_and_bad_ones_are_refused():
    from ot_bench.envs.football.team import FootballTeamEnvs

    lone = FootballTeamEnv("easy")
    lone.reset(seed=1)
    for _ in range(80):
        lone.step(play(lone))
    snapshot = lone.snapshot()
    batch = FootballTeamEnvs(3, difficulty="easy")
    for index, env in enumerate(batch):
        env.reset(seed=index)
    first = batch[0].snapshot()
    observation, _ = batch[2].reset(seed=4, options={"state": snapshot})
    np.testing.assert_array_equal(observation, FootballTeamEnv("easy").reset(seed=4, options={"state": snapshot})[0])
    assert all(np.array_equal(value, first[key]) for key, value in batch[0].snapshot().items())  # others untouched
    with pytest.raises(ValueError, match=r"not a football snapshot: missing .*'ball'"):
        lone.reset(seed=0, options={"state": {k: v for k, v in snapshot.items() if k != "ball"}})
    assert lone.game.steps == 80  # a refused state leaves the game as it was
    with pytest.raises(ValueError, match="a snapshot of another scenario"):
        FootballTeamEnv("easy", scenario="academy_empty_goal").reset(seed=0, options={"state": snapshot})
    with pytest.raises(ValueError, match="finished game"):
        lone.reset(seed=0, options={"state": {**snapshot, "done": np.array(True)}})
    with pytest.raises(TypeError, match="must be a snapshot"):
        lone.reset(seed=0, options={"state": [1, 2]})


def test_random_play_stays_sane_for_100k_steps():
    match = Match("full_game", "easy", (11, 11))
    match.reset(0)
    rng = np.random.default_rng(0)
    space = observation_space("simple115", 11, 11)
    observers = [Observer(match.game, team) for team in (0, 1)]
    game = match.game
    for actions in rng.integers(0, 19, (100_000, 2, 11)):
        match.step(actions[0], actions[1])
        for observer in observers:
            vector = observer.simple115()
            assert space.contains(vector), vector
        assert np.all(np.abs(game.position) <= [1.1, 0.5])
        assert abs(game.ball[0]) <= 1.0 + 1e-9 and abs(game.ball[1]) <= 0.42 + 1e-9 and game.ball[2] >= 0
        if game.done:
            match.reset(int(rng.integers(1000)))


def test_a_games_spaces_are_emptied_before_they_are_dropped():
    # pymunk frees a dropped space's bodies and shapes in the garbage collector's order; a shape freed after its
    # body while still in the space aborts the process, so the engine empties each space before letting it go
    games = FootballGames("academy_3_vs_1_with_keeper", n_games=2)
    games.reset(seeds=[0, 1])
    replaced, kept = games.spaces
    games.reset(games=[0], seeds=[2])  # a new game in the first space's place
    assert not replaced.shapes and not replaced.bodies and len(kept.bodies) == games.n + 2
    games.cycle = games  # dropped in a reference cycle: freed by the garbage collector, not at its last reference
    del games
    gc.collect()
    assert not kept.shapes and not kept.bodies
