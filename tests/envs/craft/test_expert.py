"""The scripted expert proves every task solvable, with primitives and at every hierarchy level."""

import gymnasium as gym
import pytest

import ot_bench
from ot_bench.envs.craft import RULES, CraftExpert, env_id

SEEDS = range(1000, 1300)


def solved(env: gym.Env, seed: int) -> tuple[bool, int]:
    obs, _ = env.reset(seed=seed)
    expert = CraftExpert(env)
    while True:
        obs, _, terminated, truncated, _ = env.step(expert.act(obs))
        if terminated or truncated:
            return terminated, env.unwrapped.elapsed_steps


@pytest.mark.parametrize("task", list(RULES.tasks))
def test_expert_solves_the_task_from_at_least_99_percent_of_seeds(task):
    env = gym.make(env_id(task))
    results = [solved(env, seed) for seed in SEEDS]
    assert sum(ok for ok, _ in results) >= 0.99 * len(SEEDS)
    assert max(steps for _, steps in results) <= RULES.task(task).max_steps


@pytest.mark.parametrize("task", ["get-gold", "get-gem", "make-bed"])
def test_expert_solves_every_level_with_its_templates(task):
    hierarchy = ot_bench.resolve(f"craft/{task}")[0].hierarchy(task)
    for level, nodes in enumerate(hierarchy.levels, start=1):
        for node in nodes:
            env = ot_bench.OptionTemplateWrapper(gym.make(env_id(node.task)), f"craft/{task}", level)
            assert all(solved(env, seed)[0] for seed in range(50)), (level, node.task)


def test_templates_shorten_the_expert_episode():
    raw = [solved(gym.make(env_id("get-gem")), seed)[1] for seed in range(50)]
    top = [solved(ot_bench.make("craft/get-gem", level=1), seed)[1] for seed in range(50)]
    assert sum(top) < sum(raw)
