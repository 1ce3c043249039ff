"""The option-template SMDP wrapper, the option driver and composition (on the Craft world)."""

import gymnasium as gym
import numpy as np
import pytest

import ot_bench
from ot_bench import ClosedLoopTemplate, InstantTemplate, OptionPolicy, OptionTemplateWrapper, compose
from ot_bench.envs.craft import RULES, CraftExpert, env_id
from ot_bench.envs.craft.engine import RIGHT
from ot_bench.envs.craft.templates import Gained
from ot_bench.options import run_option
from ot_bench.registry import UnknownNameError
from ot_bench.validation import InvalidActionError


def expert_controller(task: str, env: gym.Env) -> ClosedLoopTemplate:
    """A closed-loop template for ``task``: the scripted expert, stepped until the goal item is gained."""
    expert = CraftExpert(env, task=task, templates=())
    return ClosedLoopTemplate(f"do {task}", Gained(RULES.item[RULES.task(task).goal]), 60, expert.act)


def never(world) -> bool:
    return False


def test_action_space_is_templates_then_primitives():
    env = ot_bench.make("craft/get-gold", level=2)
    assert env.action_space == gym.spaces.Discrete(7)
    assert env.action_names == ("give iron", "give wood", "DOWN", "UP", "LEFT", "RIGHT", "USE")
    assert env.observation_space == gym.make(env_id("make-bridge")).observation_space


def test_primitive_step_is_one_step_discounted_by_gamma():
    env = ot_bench.make("craft/get-gold", level=1)
    env.reset(seed=0)
    _, _, _, _, info = env.step(1 + RIGHT)
    assert (info["duration"], info["option"], info["discount"]) == (1, "RIGHT", 0.99)
    assert not info["precondition_failed"]


def test_on_call_sees_each_subtask_call_before_its_option_runs():
    env = ot_bench.make("craft/get-gold", level=2)
    env.reset(seed=0)
    calls = []
    env.on_call = lambda subtask, world: calls.append((subtask, world.snapshot()["inventory"].copy()))
    env.step(1 + RIGHT)  # a primitive calls no subtask
    env.step(0)  # give iron
    env.step(1)  # give wood
    iron, wood = RULES.item["iron"], RULES.item["wood"]
    assert [subtask for subtask, _ in calls] == ["get-iron", "get-wood"]
    assert calls[0][1][iron] == 0 and calls[1][1][iron] == 1 and calls[1][1][wood] == 0  # the state before each


def test_closed_loop_template_runs_to_termination_and_sums_rewards():
    env = OptionTemplateWrapper(gym.make(env_id("make-stick")), "craft/make-stick", 1)
    obs, _ = env.reset(seed=3)
    env.replace("get-wood", expert_controller("get-wood", env))
    obs, reward, terminated, _, info = env.step(0)
    world = env.unwrapped
    assert world.world.inventory[RULES.item["wood"]] == 1 and not terminated and reward == 0.0
    assert info["duration"] == world.elapsed_steps > 1 and info["option"] == "do get-wood"
    assert np.array_equal(obs, world._observe())  # the observation at the option's end
    # the goal itself, run as one option: its reward is the sum over its primitive steps
    env.replace("get-wood", expert_controller("make-stick", env))
    _, reward, terminated, _, info = env.step(0)
    assert reward == 1.0 and terminated and info["is_success"]


def test_closed_loop_template_times_out():
    env = gym.make(env_id("get-wood"))
    obs, _ = env.reset(seed=0)
    result = run_option(ClosedLoopTemplate("walk", never, 7, lambda world: RIGHT), env, obs)
    assert result.duration == 7 and not (result.terminated or result.truncated)


def test_episode_end_stops_an_option():
    env = gym.make(env_id("get-wood"))
    obs, _ = env.reset(seed=0)
    result = run_option(ClosedLoopTemplate("walk", never, 1000, lambda world: RIGHT), env, obs)
    assert result.duration == 100 and result.truncated


def test_a_template_whose_precondition_fails_is_one_step_of_nothing():
    env = ot_bench.make("craft/get-gold", level=1)
    env.reset(seed=0)
    env.replace("make-bridge", InstantTemplate("give bridge", never, 300, outcome="bridge", can_start=never))
    world = env.unwrapped
    grid, inventory = world.world.grid.copy(), world.world.inventory.copy()
    _, reward, terminated, truncated, info = env.step(0)
    assert info["precondition_failed"] and info["duration"] == 1 and world.elapsed_steps == 1
    assert (reward, terminated, truncated) == (0.0, False, False)
    assert np.array_equal(world.world.grid, grid) and np.array_equal(world.world.inventory, inventory)


def test_bad_actions_and_misuse_are_refused():
    env = ot_bench.make("craft/get-gold", level=1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"Discrete\(6\).*0=give bridge"):
        env.step(6)
    with pytest.raises(ValueError, match="templates stand for"):
        env.replace("get-wood", expert_controller("get-wood", env))
    with pytest.raises(ValueError, match="learns make-bridge, but env is a 'get-gold' env"):
        OptionTemplateWrapper(gym.make(env_id("get-gold")), "craft/get-gold", 2)
    with pytest.raises(UnknownNameError, match="valid tasks: craft/get-wood"):
        ot_bench.make("craft/get-diamonds")


def expert_policies(task: str, env: gym.Env) -> dict:
    hierarchy = ot_bench.resolve(f"craft/{task}")[0].hierarchy(task)
    return {t: CraftExpert(env, task=t, templates=hierarchy.node(t).subtasks).act for t in hierarchy.tasks}


@pytest.mark.parametrize("task", ["get-gold", "get-gem"])
def test_composed_agent_acts_on_the_raw_env_with_primitives_only(task):
    raw = gym.make(env_id(task))
    agent = OptionPolicy(compose(f"craft/{task}", expert_policies(task, raw), raw), raw)
    for seed in range(20):
        obs, _ = raw.reset(seed=seed)
        while True:
            action = agent.act(obs)
            assert action in raw.action_space
            obs, _, terminated, truncated, _ = raw.step(action)
            if terminated or truncated:
                break
        assert terminated, seed


def test_partly_composed_agent_keeps_its_templates():
    raw = gym.make(env_id("get-gold"))
    policies = expert_policies("get-gold", raw)
    del policies["make-bridge"]
    option = compose("craft/get-gold", policies, raw)
    assert [choice.name for choice in option.choices][:1] == ["give bridge"]
    # on the SMDP the same option runs, template and all
    smdp = ot_bench.make("craft/get-gold", level=1)
    smdp.reset(seed=0)
    smdp.replace("make-bridge", compose("craft/make-bridge", expert_policies("get-gold", smdp.env), smdp.env))
    _, _, _, _, info = smdp.step(0)
    assert info["option"] == "give bridge" and info["duration"] > 1
    assert smdp.unwrapped.world.inventory[RULES.item["bridge"]] == 1
    # a raw env cannot grant: acting there names the missing piece
    obs, _ = raw.reset(seed=0)
    agent = OptionPolicy(option, raw)
    with pytest.raises(RuntimeError, match="reached 'give bridge', a template only the world can carry out"):
        for _ in range(400):
            raw.step(agent.act(obs))
    with pytest.raises(ValueError, match="no policy for the root task"):
        compose("craft/get-gold", {}, raw)
