"""The Gymnasium adapter: API checks, determinism, bad input, rendering."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ot_bench.envs.craft import RULES, CraftEnv, env_id
from ot_bench.validation import InvalidActionError

ALL_IDS = [env_id(task) for task in RULES.tasks]


def test_every_task_is_registered_under_its_versioned_id():
    assert env_id("get-gold") == "ot_bench/Craft-GetGold-v0"
    for id_ in ALL_IDS:
        assert id_ in gym.registry


@pytest.mark.parametrize("full_map", [False, True])
def test_gymnasium_check_env_passes(full_map):
    env = gym.make("ot_bench/Craft-GetGold-v0", full_map=full_map, render_mode="rgb_array").unwrapped
    check_env(env)


def test_stable_baselines3_check_env_passes_without_warnings():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(CraftEnv("make-axe"), warn=True)


def rollout(env: gym.Env, seed: int, actions: list[int]) -> list:
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        trace += [obs, reward, terminated, truncated]
        if terminated or truncated:
            obs, _ = env.reset()
            trace.append(obs)
    return trace


def test_same_seed_same_trajectory_and_other_seeds_differ():
    actions = np.random.default_rng(3).integers(0, 5, 2000).tolist()
    a = rollout(gym.make("ot_bench/Craft-GetGem-v0"), 11, actions)
    b = rollout(gym.make("ot_bench/Craft-GetGem-v0"), 11, actions)
    c = rollout(gym.make("ot_bench/Craft-GetGem-v0"), 12, actions)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize("id_", ALL_IDS)
def test_random_steps_stay_in_the_observation_space(id_):
    env = gym.make(id_, full_map=True)
    obs, _ = env.reset(seed=0)
    space = env.observation_space
    rng = np.random.default_rng(0)
    episodes = 0
    for action in rng.integers(0, 5, 100_000 // len(ALL_IDS)).tolist():
        obs, reward, terminated, truncated, info = env.step(action)
        assert obs in space and reward in (0.0, 1.0) and reward == float(terminated) == float(info["is_success"])
        if terminated or truncated:
            episodes += 1
            obs, _ = env.reset()
    assert episodes > 0


def test_truncation_at_max_steps():
    env = CraftEnv("get-gem")
    env.reset(seed=0)
    for step in range(1, 501):
        _, _, terminated, truncated, _ = env.step(1 if step % 2 else 0)  # up, down: never reaches the gem
        assert not terminated and truncated == (step == 500)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)


def test_observation_layout():
    env = CraftEnv("make-stick", full_map=True)
    obs, _ = env.reset(seed=4)
    world, observer = env.world, env.observer
    window = obs[: observer.window_end].reshape(5, 5, RULES.n_kinds - 1)
    row, col = world.row_col
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            r, c = row + dy, col + dx
            kind = world.grid[r, c] if 0 <= r < RULES.size and 0 <= c < RULES.size else RULES.kind["boundary"]
            expected = np.zeros(RULES.n_kinds - 1)
            if kind:
                expected[kind - 1] = 1
            assert (window[dy + 2, dx + 2] == expected).all()
    assert (obs[observer.window_end : observer.inventory_end] == 0).all()
    facing = obs[observer.inventory_end : observer.facing_end]
    assert facing[world.facing] == 1 and facing.sum() == 1
    assert obs[observer.map_end + world.position] == 1
    assert obs.shape == env.observation_space.shape == (293 + 1100 + 100,)
    assert CraftEnv("make-stick").observation_space.shape == (293,)


def test_coarse_view_pools_the_region_around_the_agent():
    env = CraftEnv("get-gold", coarse=True)
    obs, _ = env.reset(seed=2)
    observer, world = env.observer, env.world
    pooled = obs[observer.facing_end : observer.coarse_end].reshape(5, 5, RULES.n_kinds - 1)
    row, col = world.row_col
    for block_row in range(5):
        for block_col in range(5):
            expected = np.zeros(RULES.n_kinds - 1)
            for r in range(row - 12 + 5 * block_row, row - 7 + 5 * block_row):
                for c in range(col - 12 + 5 * block_col, col - 7 + 5 * block_col):
                    inside = 0 <= r < RULES.size and 0 <= c < RULES.size
                    kind = world.grid[r, c] if inside else RULES.kind["boundary"]
                    if kind:
                        expected[kind - 1] = 1
            assert (pooled[block_row, block_col] == expected).all(), (block_row, block_col)
    assert obs.shape == (293 + 275,) and obs in env.observation_space


@pytest.mark.parametrize("bad", [5, -1, 2.0, True, "UP", np.array([1, 2]), None])
def test_an_action_outside_the_space_is_refused_naming_the_space(bad):
    env = CraftEnv("get-wood")
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"outside the action space Discrete\(5\)"):
        env.step(bad)


def test_numpy_integer_actions_are_accepted():
    env = CraftEnv("get-wood")
    env.reset(seed=0)
    env.step(np.int64(4))
    env.step(np.array(2))


def test_unknown_task_and_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="valid tasks: get-wood"):
        CraftEnv("get-diamond")
    with pytest.raises(ValueError, match="odd"):
        CraftEnv("get-wood", window=4)
    with pytest.raises(ValueError, match="render_mode"):
        CraftEnv("get-wood", render_mode="human")


def test_rendering():
    env = CraftEnv("get-gold", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (264, 240, 3) and len(np.unique(frame.reshape(-1, 3), axis=0)) > 5
    text = CraftEnv("get-gold", render_mode="ansi")
    text.reset(seed=0)
    lines = text.render().splitlines()
    assert len(lines) == RULES.size + 1 and lines[0] == "#" * RULES.size and "$" in lines[1]
    assert "step 0/400" in lines[-1]
    assert CraftEnv("get-gold").render() is None


def test_trains_with_an_unmodified_stable_baselines3_algorithm():
    from stable_baselines3 import DQN

    model = DQN("MlpPolicy", gym.make("ot_bench/Craft-GetWood-v0"), learning_starts=200, seed=0, device="cpu")
    model.learn(total_timesteps=1_000)
    action, _ = model.predict(CraftEnv("get-wood").reset(seed=0)[0], deterministic=True)
    assert 0 <= int(action) < 5


def test_copies_and_pickles_step_on_their_own_grid():
    import copy
    import pickle

    actions = np.random.default_rng(5).integers(0, 5, 100).tolist()
    for duplicate in (copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))):
        env = CraftEnv("get-wood")
        env.reset(seed=0)
        clone = duplicate(env)
        for action in actions:
            a, b = env.step(action), clone.step(action)
            assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
            if a[2] or a[3]:
                break
        assert a[2], "the episode should have picked up wood, changing the grid"
        assert clone.world.grid is not env.world.grid
        assert np.array_equal(clone.world.flat, np.frombuffer(clone.world.cells, dtype=np.uint8))


def test_an_episode_restarts_from_a_snapshot_of_any_task_s_world():
    source = gym.make("ot_bench/Craft-GetGold-v0").unwrapped
    source.reset(seed=3)
    for action in (0, 3, 3, 4, 1, 2, 4):
        observation, *_ = source.step(action)
    snapshot = source.snapshot()
    target = gym.make("ot_bench/Craft-MakeBridge-v0").unwrapped
    restored, info = target.reset(seed=9, options={"state": snapshot})
    assert np.array_equal(restored, observation) and target.elapsed_steps == 0 and not info["is_success"]
    for action in (2, 2, 4, 0, 4):  # the same world from there: the same steps
        assert np.array_equal(source.step(action)[0], target.step(action)[0])
    snapshot["cells"][:] = 0  # a snapshot is a copy
    assert target.snapshot()["cells"].any()
    with pytest.raises(ValueError, match="not a snapshot of a 10x10 Craft world"):
        target.reset(options={"state": {**snapshot, "cells": np.zeros(7, dtype=np.uint8)}})
