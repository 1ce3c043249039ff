"""Stacking's controller templates, the hierarchy, and the scripted composition."""

import gymnasium as gym
import numpy as np
import pytest

import ot_bench
from ot_bench.envs.stacking import HYPERPARAMETERS, StackEnv, StackingExpert
from ot_bench.envs.stacking.templates import MOTIONS, hierarchy, template


def test_hierarchy_levels_and_the_seeds_table_8():
    levels = hierarchy("stack-3").levels
    assert [node.task for node in levels[0]] == ["stack-3"]
    assert levels[0][0].subtasks == ("stack-3-place-0", "stack-3-place-1", "stack-3-place-2")
    assert [node.task for node in levels[1]] == ["stack-3-place-0", "stack-3-place-1", "stack-3-place-2"]
    assert levels[1][1].subtasks == ("move-above-1", "grasp-1", "lift-1", "carry-1", "release-1")
    assert len(levels) == 2 and not levels[0][0].primitives
    assert (levels[0][0].template_gamma, levels[1][0].template_gamma) == (0.2, 0.8)
    assert HYPERPARAMETERS["memory_size"] == 100 and HYPERPARAMETERS["batch_fraction"] == 0.2
    assert HYPERPARAMETERS["learn_every"] == {"3": 1500, "4": 2000} and HYPERPARAMETERS["learning_rate"] == 0.001
    names = [template(t).name for t in levels[1][0].subtasks]
    assert names == [
        "move above block 0", "descend and grasp block 0", "lift block 0",
        "move block 0 above its goal", "lower and release block 0",
    ]  # fmt: skip
    assert template("stack-3-place-2").timeout == 80 and template("grasp-2").timeout == 30
    with pytest.raises(ValueError, match="unknown stacking template"):
        template("juggle-1")


def run_expert(env: gym.Env, seed: int) -> bool:
    obs, info = env.reset(seed=seed)
    expert = StackingExpert(env)
    while True:
        obs, _, terminated, truncated, info = env.step(expert.act(obs))
        if info["is_success"] or terminated or truncated:
            return info["is_success"]


@pytest.mark.parametrize(("n_blocks", "seeds"), [(1, 20), (2, 20), (3, 60), (4, 60)])
def test_scripted_composition_stacks_from_at_least_95_percent_of_seeds(n_blocks, seeds):
    env = gym.make(f"ot_bench/Stack-{n_blocks}-v0")
    assert sum(run_expert(env, seed) for seed in range(seeds)) >= 0.95 * seeds


def test_the_composition_acts_through_each_level_with_templates_that_end_by_termination():
    for level, nodes in enumerate(hierarchy("stack-3").levels, start=1):
        for node in nodes:
            env = ot_bench.OptionTemplateWrapper(
                gym.make(ot_bench.envs.stacking.env_id(node.task)), "stacking/stack-3", level
            )
            for seed in range(3):
                obs, _ = env.reset(seed=seed)
                expert = StackingExpert(env)
                while True:
                    action = expert.act(obs)
                    obs, _, _, truncated, info = env.step(action)
                    assert not info["precondition_failed"]
                    assert env.options[action].termination(env.unwrapped), (node.task, info["option"])
                    if info["is_success"] or truncated:
                        break
                assert info["is_success"], (node.task, seed)


def test_a_motion_whose_precondition_fails_is_one_still_step():
    env = ot_bench.make("stacking/stack-2", level=2)
    env.reset(seed=0)
    world = env.unwrapped.world
    gripper = world.gripper_position
    names = [m.key for m in MOTIONS]
    for key in ("grasp", "lift", "carry", "release"):  # none can start from the start state
        _, _, _, _, info = env.step(names.index(key))
        assert info["precondition_failed"] and info["duration"] == 1
    assert np.allclose(world.gripper_position, gripper, atol=2e-3) and world.steps == 4
    with pytest.raises(ValueError, match="cannot grant"):
        StackEnv(1).instant_step("a tower")


def test_composition_of_level_policies_acts_on_the_raw_env():
    """Scripted level policies composed by the core, run on the raw env with continuous actions only."""
    from ot_bench.envs.stacking.templates import first_unplaced, phase

    raw = gym.make("ot_bench/Stack-3-v0")
    world = raw.unwrapped
    keys = [m.key for m in MOTIONS]
    policies = {"stack-3": lambda obs: first_unplaced(world) or 0}
    policies |= {f"stack-3-place-{i}": (lambda obs, i=i: keys.index(phase(world, i))) for i in range(3)}
    agent = ot_bench.OptionPolicy(ot_bench.compose("stacking/stack-3", policies, raw), raw)
    for seed in range(3):
        obs, info = raw.reset(seed=seed)
        truncated = False
        while not (info["is_success"] or truncated):
            action = agent.act(obs)
            assert action in raw.action_space
            obs, _, _, truncated, info = raw.step(action)
        assert info["is_success"], seed
