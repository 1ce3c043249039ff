"""The stacking env: Gymnasium and stable-baselines3 checks, HER, determinism, bad input, robustness."""

import json
import os
import subprocess
import sys
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ot_bench.envs.stacking import SPEC, StackEnv, env_id

IDS = [f"ot_bench/Stack-{n}-v0" for n in range(1, 5)]


def test_ids_are_registered():
    for id_ in IDS:
        assert id_ in gym.registry
    assert env_id("stack-3-place-1") == "ot_bench/Stack-3-Place1-v0"
    env = gym.make("ot_bench/Stack-3-Place1-v0")
    assert env.unwrapped.place == 1 and env.unwrapped.n_blocks == 3


@pytest.mark.parametrize("id_", IDS)
def test_gymnasium_check_env(id_):
    check_env(gym.make(id_).unwrapped, skip_render_check=True)


def test_stable_baselines3_check_env_with_its_goal_env_checks():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(StackEnv(2), warn=True)


def test_her_replay_buffer_with_sac_runs_unmodified():
    from stable_baselines3 import SAC, HerReplayBuffer

    env = gym.make("ot_bench/Stack-1-v0")
    model = SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=SPEC.max_steps(1) + 50,
        batch_size=64,
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=300)
    assert model.replay_buffer.size() > 0


def test_spaces_and_layout():
    env = StackEnv(3)
    obs, info = env.reset(seed=0)
    assert env.observation_space["observation"].shape == (8 + 16 * 3,)
    assert obs["achieved_goal"].shape == obs["desired_goal"].shape == (9,)
    blocks = env.world.block_positions
    assert np.allclose(obs["observation"][8:11], blocks[0]) and np.allclose(obs["achieved_goal"], blocks.ravel())
    tower = obs["desired_goal"].reshape(3, 3)
    assert np.allclose(tower[:, :2], tower[0, :2]) and np.allclose(np.diff(tower[:, 2]), 0.05)
    starts = np.vstack([tower[:1, :2], blocks[:, :2]])
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(starts) for b in starts[i + 1 :]]
    assert min(gaps) >= SPEC["blocks"]["min_separation"] - 1e-9
    assert not info["is_success"]


@pytest.mark.parametrize("n_blocks", [3, 4])
def test_the_subgoal_space_is_the_gripper_workspace_then_each_block_up_to_a_tower(n_blocks):
    space = StackEnv(n_blocks=n_blocks).subgoal_space
    tower_top = {3: 0.575, 4: 0.625}[n_blocks]  # the table (0.4) + (n + 1/2) blocks of 5 cm: just over the tower
    low = [1.05, 0.4, 0.435] + [1.1, 0.5, 0.425] * n_blocks
    high = [1.55, 1.1, 0.75] + [1.5, 1.0, tower_top] * n_blocks
    assert isinstance(space, gym.spaces.Box) and space.dtype == np.float32 and space.shape == (3 + 3 * n_blocks,)
    np.testing.assert_array_equal(space.low, np.array(low, dtype=np.float32))
    np.testing.assert_array_equal(space.high, np.array(high, dtype=np.float32))
    assert StackEnv(n_blocks=n_blocks, place=1).subgoal_space == space  # the placements' envs share it


def test_compute_reward_is_vectorized_sparse_and_dense():
    env = StackEnv(2)
    env.reset(seed=0)
    goal = env.goal.ravel()
    achieved = np.stack([goal, goal + 0.04 / np.sqrt(3), goal + 0.1])
    desired = np.stack([goal] * 3)
    assert env.compute_reward(achieved, desired, {}).tolist() == [1.0, 1.0, 0.0]
    assert env.compute_reward(achieved[None], desired[None], {}).shape == (1, 3)
    dense = StackEnv(2, reward_type="dense")
    assert dense.compute_reward(achieved, desired, {}) == pytest.approx([0.0, -0.04, -0.1 * np.sqrt(3)])


def test_placement_env_starts_on_the_tower_and_scores_only_up_to_its_block():
    env = StackEnv(3, place=2)
    _, info = env.reset(seed=5)
    assert np.allclose(env.world.block_positions[:2], env.goal[:2], atol=1e-6)
    assert not info["is_success"]
    env1 = StackEnv(3, place=0)
    env1.reset(seed=5)
    achieved = env1.goal.copy()
    achieved[1:] += 0.3  # blocks above block 0 do not count
    assert env1.compute_reward(achieved.ravel(), env1.goal.ravel(), {}) == 1.0


def trajectory(seed: int, actions: np.ndarray) -> list:
    env = gym.make("ot_bench/Stack-2-v0")
    obs, _ = env.reset(seed=seed)
    trace = [obs["observation"]]
    for action in actions:
        obs, reward, _, truncated, _ = env.step(action)
        trace += [obs["observation"], reward]
        if truncated:
            trace.append(env.reset()[0]["observation"])
    return trace


def test_same_seed_same_trajectory():
    actions = np.random.default_rng(0).uniform(-1, 1, (250, 4))
    a, b, c = trajectory(3, actions), trajectory(3, actions), trajectory(4, actions)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize("n_blocks", [1, 2, 3, 4])
def test_random_steps_stay_sane(n_blocks):
    """25k random steps per size (100k in all): no NaN, no block under the table, observations in space."""
    env = StackEnv(n_blocks)
    obs, _ = env.reset(seed=n_blocks)
    rng = np.random.default_rng(n_blocks)
    surface = SPEC["table"]["height"]  # a block whose centre is below it has gone through the table
    table_x = np.array(SPEC["table"]["centre"][0]) + np.array([-1, 1]) * SPEC["table"]["half_size"][0]
    table_y = np.array(SPEC["table"]["centre"][1]) + np.array([-1, 1]) * SPEC["table"]["half_size"][1]
    for action in rng.uniform(-1.2, 1.2, (25_000, 4)):
        obs, reward, _, truncated, _ = env.step(action)
        blocks = env.world.block_positions
        over_table = (table_x[0] < blocks[:, 0]) & (blocks[:, 0] < table_x[1])
        over_table &= (table_y[0] < blocks[:, 1]) & (blocks[:, 1] < table_y[1])
        assert obs in env.observation_space and np.isfinite(obs["observation"]).all() and reward in (0.0, 1.0)
        assert (blocks[over_table, 2] > surface).all(), blocks
        assert np.abs(env.world.data.qvel).max() < 100.0  # the simulation has not blown up
        if truncated:
            obs, _ = env.reset()


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((1, 4)), [0.0, np.nan, 0.0, 0.0], [np.inf, 0, 0, 0], "up"])
def test_bad_actions_are_refused_before_the_simulator(bad):
    env = StackEnv(1)
    env.reset(seed=0)
    before = env.world.data.time
    with pytest.raises(ValueError, match=r"4 finite numbers \(Box\(-1, 1, \(4,\)\)"):
        env.step(bad)
    assert env.world.data.time == before and env.world.steps == 0


def test_out_of_range_actions_are_clipped_as_in_gymnasium_robotics():
    a, b = StackEnv(1), StackEnv(1)
    a.reset(seed=0)
    b.reset(seed=0)
    a.step(np.array([5.0, -5.0, 5.0, 3.0]))
    b.step(np.array([1.0, -1.0, 1.0, 1.0]))
    assert np.array_equal(a.world.data.qpos, b.world.data.qpos)


def test_bad_arguments_are_refused():
    for kwargs, match in [
        ({"n_blocks": 5}, "1 to 4"),
        ({"n_blocks": 2, "place": 2}, "0 to 1"),
        ({"reward_type": "shaped"}, "sparse"),
        ({"render_mode": "human"}, "render_mode"),
    ]:
        with pytest.raises(ValueError, match=match):
            StackEnv(**kwargs)


RENDER = """
import json
from ot_bench.envs.stacking import StackEnv
env = StackEnv(2, render_mode="rgb_array", width=64, height=48)
env.reset(seed=0)
frame = env.render()
env.close()
print(json.dumps({"shape": frame.shape, "dtype": str(frame.dtype), "spread": float(frame.std())}))
"""


@pytest.mark.parametrize("backend", ["osmesa", "egl"])
def test_headless_rendering_or_a_clear_error(backend):
    """MUJOCO_GL is read when mujoco is imported: each backend gets a fresh interpreter."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    result = subprocess.run([sys.executable, "-c", RENDER], env=env, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        assert "set MUJOCO_GL to one of egl, osmesa, glfw" in result.stderr, result.stderr[-2000:]
        pytest.skip(f"no {backend} OpenGL context on this machine")
    frame = json.loads(result.stdout)
    assert frame["shape"] == [48, 64, 3] and frame["dtype"] == "uint8" and frame["spread"] > 0


def test_a_deep_copy_steps_like_the_original():
    import copy

    env = StackEnv(2)
    env.reset(seed=0)
    clone = copy.deepcopy(env)
    for action in np.random.default_rng(0).uniform(-1, 1, (50, 4)):
        a, b = env.step(action), clone.step(action)
        assert np.array_equal(a[0]["observation"], b[0]["observation"]) and a[1:4] == b[1:4]
    assert clone.world.data is not env.world.data


def test_an_episode_restarts_from_a_snapshot_of_a_world_with_as_many_blocks():
    source = gym.make("ot_bench/Stack-3-v0").unwrapped
    source.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        source.step(rng.uniform(-1, 1, 4))
    snapshot = source.snapshot()
    target = gym.make("ot_bench/Stack-3-Place1-v0").unwrapped
    observation, _ = target.reset(seed=7, options={"state": snapshot})
    assert target.elapsed_steps == 0 and np.array_equal(target.goal, source.goal)
    mujoco.mj_forward(source.world.model, source.world.data)  # a restart computes positions from the state
    assert all(np.array_equal(observation[key], value) for key, value in source._observe().items())
    for _ in range(10):  # the same world from there: the same steps
        action = rng.uniform(-1, 1, 4)
        after, expected = target.step(action)[0], source.step(action)[0]
        assert all(np.array_equal(after[key], value) for key, value in expected.items())
    with pytest.raises(ValueError, match="not a snapshot of a 2-block stacking world"):
        gym.make("ot_bench/Stack-2-v0").unwrapped.reset(options={"state": snapshot})
