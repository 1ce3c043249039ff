"""Long learning checks (``pytest -m learning``): an unmodified stable-baselines3 learner improves on Craft."""

import gymnasium as gym
import numpy as np
import pytest

pytestmark = pytest.mark.learning


def evaluate(policy, seeds) -> tuple[float, float]:
    """Success rate and mean episode length of ``policy`` on get-wood."""
    env = gym.make("ot_bench/Craft-GetWood-v0")
    wins, steps = 0, 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            if terminated or truncated:
                wins += terminated
                steps += env.unwrapped.elapsed_steps
                break
    return wins / len(seeds), steps / len(seeds)


def test_ppo_learns_get_wood_well_beyond_random():
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make("ot_bench/Craft-GetWood-v0"), n_steps=1024, batch_size=256, seed=0, device="cpu")
    model.learn(total_timesteps=50_000)
    seeds = range(10_000, 10_100)
    rng = np.random.default_rng(0)
    random_success, random_steps = evaluate(lambda obs: int(rng.integers(5)), seeds)
    success, steps = evaluate(lambda obs: int(model.predict(obs, deterministic=False)[0]), seeds)
    assert success >= 0.95 and steps < random_steps / 2, (success, steps, random_success, random_steps)
