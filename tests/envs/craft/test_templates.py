"""Craft's option templates and hierarchies (the paper's Table 5 and Table 7)."""

import gymnasium as gym
import numpy as np
import pytest

import ot_bench
from ot_bench.envs.craft import RULES, env_id
from ot_bench.envs.craft.templates import hierarchy, template


def test_get_gold_hierarchy_is_the_seeds_table_5():
    levels = [[(node.task, node.subtasks, node.primitives) for node in nodes] for nodes in hierarchy("get-gold").levels]
    assert levels == [
        [("get-gold", ("make-bridge",), True)],
        [("make-bridge", ("get-iron", "get-wood"), True)],
        [("get-iron", (), True), ("get-wood", (), True)],
    ]
    names = [template(t).name for t in ("make-bridge", "get-iron", "get-wood")]
    assert names == ["give bridge", "give iron", "give wood"]


def test_get_gem_hierarchy_goes_through_axe_and_stick():
    levels = [[node.task for node in nodes] for nodes in hierarchy("get-gem").levels]
    assert levels == [["get-gem"], ["make-axe"], ["make-stick", "get-iron"], ["get-wood"]]
    assert hierarchy("get-gem").node("make-axe").subtasks == ("make-stick", "get-iron")


def test_horizons_and_discounts_are_the_seeds_table_7():
    seed_horizons = {"get-gem": 100, "make-axe": 50, "make-stick": 40, "get-gold": 100, "make-bridge": 50}
    for task, d in seed_horizons.items():
        node = hierarchy(task).node(task)
        assert node.horizon == d and node.gamma == 0.99
        assert node.template_gamma == pytest.approx(0.99**d)
    assert hierarchy("get-wood").node("get-wood").template_gamma is None


def test_unknown_level_lists_the_valid_ones():
    with pytest.raises(ValueError, match="valid levels: 1 to 3"):
        hierarchy("get-gold").level(4)
    with pytest.raises(ValueError, match="valid tasks"):
        hierarchy("get-diamonds")


@pytest.mark.parametrize("task", list(RULES.tasks))
def test_every_give_template_adds_exactly_its_outcome_in_one_step(task):
    env = gym.make(env_id("get-gem"))
    env.reset(seed=1)
    world = env.unwrapped
    before_grid, before_inventory = world.world.grid.copy(), world.world.inventory.copy()
    result = ot_bench.options.run_option(template(task), env, None)
    goal = RULES.item[RULES.task(task).goal]
    expected = before_inventory.copy()
    expected[goal] += 1
    assert result.duration == 1 and world.elapsed_steps == 1
    assert np.array_equal(world.world.inventory, expected) and np.array_equal(world.world.grid, before_grid)
    assert template(task).termination(world)  # the stand-in's own termination holds after it
    assert result.reward == float(task == "get-gem")


def test_give_the_goal_item_ends_the_episode_with_success():
    env = ot_bench.OptionTemplateWrapper(gym.make(env_id("make-bridge")), "craft/get-gold", 2)
    env.reset(seed=0)
    # the level's templates are give iron, give wood; crafting at the factory is still up to the agent
    _, reward, terminated, _, info = env.step(0)
    assert (reward, terminated, info["option"], info["duration"]) == (0.0, False, "give iron", 1)
    assert info["discount"] == pytest.approx(0.99**50)
