"""Long learning checks (``pytest -m learning``): an unmodified stable-baselines3 learner improves on Craft."""

import gymnasium as gym
import numpy as np
import pytest

pytestmark = pytest.mark.learning


def success_rate(policy, seeds) -> float:
    env = gym.make("ot_bench/Craft-GetWood-v0")
    wins = 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            if terminated or truncated:
                wins += terminated
                break
    return wins / len(seeds)


def test_dqn_learns_get_wood_well_beyond_random():
    from stable_baselines3 import DQN

    model = DQN(
        "MlpPolicy",
        gym.make("ot_bench/Craft-GetWood-v0"),
        learning_starts=1_000,
        exploration_fraction=0.3,
        train_freq=4,
        target_update_interval=1_000,
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=60_000)
    seeds = range(10_000, 10_100)
    rng = np.random.default_rng(0)
    random_rate = success_rate(lambda obs: int(rng.integers(5)), seeds)
    learned_rate = success_rate(lambda obs: int(model.predict(obs, deterministic=True)[0]), seeds)
    assert learned_rate >= 0.9 and learned_rate > random_rate + 0.2, (learned_rate, random_rate)
