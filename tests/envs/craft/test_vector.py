"""The vector env gives the single env's transitions, world for world."""

import gymnasium as gym
import numpy as np
import pytest

from ot_bench.envs.craft import CraftEnv, CraftVectorEnv
from ot_bench.validation import InvalidActionError


@pytest.mark.parametrize(
    ("task", "views"),
    [
        ("get-gold", {}),
        ("get-gem", {"full_map": True, "coarse": True}),
        ("make-bridge", {"coarse": True}),
        ("get-wood", {}),
    ],
)
def test_same_transitions_as_the_single_env_for_the_same_seeds(task, views):
    n, steps = 8, 1500
    vector = CraftVectorEnv(n, task, **views)
    singles = [CraftEnv(task, **views) for _ in range(n)]
    obs, _ = vector.reset(seed=100)
    assert np.array_equal(obs, np.stack([env.reset(seed=100 + i)[0] for i, env in enumerate(singles)]))
    ended = [False] * n
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(steps):
        actions = rng.integers(0, 5, n)
        obs, rewards, terminated, truncated, info = vector.step(actions)
        for i, env in enumerate(singles):
            # next-step autoreset: the step after an episode's end resets the world
            expected = (env.reset()[0], 0.0, False, False) if ended[i] else env.step(int(actions[i]))[:4]
            assert np.array_equal(obs[i], expected[0])
            assert (rewards[i], terminated[i], truncated[i]) == expected[1:]
            ended[i] = expected[2] or expected[3]
            episodes += ended[i]
        assert np.array_equal(info["is_success"], terminated)
    assert episodes >= n


def test_seed_list_and_make_vec():
    vector = gym.make_vec("ot_bench/Craft-MakeAxe-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(vector.unwrapped, CraftVectorEnv)
    obs, _ = vector.reset(seed=[5, 9, 5])
    assert np.array_equal(obs[0], obs[2]) and not np.array_equal(obs[0], obs[1])
    assert obs in vector.observation_space
    with pytest.raises(ValueError, match="list of 3 seeds"):
        vector.reset(seed=[1, 2])


@pytest.mark.parametrize("bad", [np.array([0, 5]), np.array([0.0, 1.0]), np.array([1, 2, 3]), [0, -1]])
def test_bad_actions_are_refused_naming_the_space(bad):
    vector = CraftVectorEnv(2, "get-wood")
    vector.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"MultiDiscrete"):
        vector.step(bad)


def test_step_before_reset_is_refused():
    with pytest.raises(RuntimeError, match="reset"):
        CraftVectorEnv(2, "get-wood").step(np.zeros(2, dtype=int))


def test_same_seed_same_batch_trajectory():
    actions = np.random.default_rng(2).integers(0, 5, (600, 16))
    runs = []
    for _ in range(2):
        vector = CraftVectorEnv(16, "get-gem")
        trace = [vector.reset(seed=3)[0]]
        for a in actions:
            trace.extend(vector.step(a)[:4])
        runs.append(trace)
    assert all(np.array_equal(x, y) for x, y in zip(*runs, strict=True))
