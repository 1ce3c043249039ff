"""The worked example, ``examples/ot-bench-minigrid``: MiniGrid's DoorKey as a world built on the public API only,
installed the way a user installs it and seen by ``ot-bench list`` and ``ot-bench train``.

Skipped where minigrid is not installed (``pip install minigrid``: it is the example's dependency, not ot-bench's).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("minigrid", reason="the MiniGrid example needs minigrid (pip install minigrid)")

from minigrid.wrappers import ImgObsWrapper, OneHotPartialObsWrapper

from ot_bench import OptionTemplateWrapper, registry

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "ot-bench-minigrid"
OT_BENCH = Path(sys.executable).with_name("ot-bench")
SIZES = (8, 16)


@pytest.fixture(scope="module")
def example():
    """The example's package from its source folder, its world registered for this module's tests only."""
    saved = dict(registry._WORLDS)
    sys.path.insert(0, str(EXAMPLE / "src"))
    import ot_bench_minigrid

    yield ot_bench_minigrid
    registry._WORLDS.clear()
    registry._WORLDS.update(saved)
    sys.path.remove(str(EXAMPLE / "src"))


def subtask_id(size: int, subtask: str) -> str:
    return f"ot_bench_minigrid/DoorKey-{size}x{size}-{''.join(w.capitalize() for w in subtask.split('-'))}-v0"


def play(env: gym.Env, policy, seed: int, limit: int = 5000) -> bool:
    observation, info = env.reset(seed=seed)
    for _ in range(limit):
        observation, _, terminated, truncated, info = env.step(policy.act(observation))
        if terminated or truncated:
            break
    return bool(info["is_success"])


def test_the_observation_is_minigrid_s_own_one_hot_view_then_the_direction(example):
    for size in SIZES:
        theirs = ImgObsWrapper(OneHotPartialObsWrapper(gym.make(f"MiniGrid-DoorKey-{size}x{size}-v0")))
        ours = gym.make(f"ot_bench_minigrid/DoorKey-{size}x{size}-v0")
        rng = np.random.default_rng(size)
        for seed in range(3):
            image, _ = theirs.reset(seed=seed)
            observation, _ = ours.reset(seed=seed)
            for _ in range(400):
                direction = np.eye(4, dtype=np.uint8)[theirs.unwrapped.agent_dir]
                expected = np.concatenate([image.ravel(), direction])
                assert observation.shape == (984,) and np.array_equal(observation, expected)
                action = int(rng.integers(7))
                image, reward, terminated, truncated, _ = theirs.step(action)
                observation, our_reward, our_terminated, our_truncated, info = ours.step(action)
                assert (reward, terminated, truncated) == (our_reward, our_terminated, our_truncated)
                assert info["is_success"] == terminated
                if terminated or truncated:
                    break
        flat = example.FlatOneHotObservation(OneHotPartialObsWrapper(gym.make(f"MiniGrid-DoorKey-{size}x{size}-v0")))
        assert np.array_equal(flat.reset(seed=5)[0], ours.reset(seed=5)[0])  # what the bench gives SB3


def test_the_world_meets_the_contract_with_two_levels_of_five_templates(example):
    assert registry.check(example.WORLD) == []
    assert registry.world("minigrid") is example.WORLD
    hierarchy = example.WORLD.hierarchy("doorkey-16x16")
    level1, level2 = hierarchy.levels
    assert [example.WORLD.template(t).name for t in level1[0].subtasks] == [
        "go to the key", "pick up the key", "go to the door", "open the door", "go to the goal",
    ]  # fmt: skip
    assert [node.task for node in level2] == [f"doorkey-16x16-{sub}" for sub in example.SUBTASKS]
    assert all(node.primitives and not node.subtasks for node in level2)
    assert example.WORLD.learner_config("hierarchical")["eval_episodes"] == 30


def test_the_expert_solves_every_task_subtask_and_level(example):
    for size in SIZES:
        task = f"minigrid/doorkey-{size}x{size}"
        env = gym.make(example.env_id(task.split("/")[1]))
        assert all(play(env, example.DoorKeyExpert(env), seed) for seed in range(10))
        smdp = registry.make(task, level=1)
        assert all(play(smdp, example.DoorKeyExpert(smdp), seed) for seed in range(5))
        for subtask in example.SUBTASKS:
            env = gym.make(subtask_id(size, subtask))
            template = example.WORLD.template(env.unwrapped.task_name)
            for seed in range(5):
                env.reset(seed=seed)
                assert template.precondition(env.unwrapped), (size, subtask, seed)  # it starts where it can start
            level = OptionTemplateWrapper(env, task, 2)
            assert all(play(level, example.DoorKeyExpert(level), seed) for seed in range(5)), (size, subtask)


def test_a_snapshot_starts_an_episode_where_it_was(example):
    env = gym.make("ot_bench_minigrid/DoorKey-8x8-v0").unwrapped
    env.reset(seed=3)
    expert = example.DoorKeyExpert(env)
    for _ in range(6):
        observation, *_ = env.step(expert.act())
    snapshot = env.snapshot()
    other = gym.make(subtask_id(8, "go-to-door")).unwrapped
    restarted, _ = other.reset(seed=99, options={"state": snapshot})
    assert np.array_equal(restarted, observation) and other.elapsed_steps == 0
    assert other.minigrid.agent_pos == env.minigrid.agent_pos and other.key_pos == env.key_pos
    with pytest.raises(ValueError, match="a snapshot of a 8x8 grid cannot start a doorkey-16x16 episode"):
        gym.make("ot_bench_minigrid/DoorKey-16x16-v0").reset(seed=0, options={"state": snapshot})


def test_bad_input_is_refused_naming_what_is_allowed(example):
    with pytest.raises(ValueError, match="unknown DoorKey subtask 'fly'; valid subtasks: go-to-key, pick-up-key"):
        example.DoorKeyTask(8, "fly")
    env = gym.make("ot_bench_minigrid/DoorKey-8x8-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="unknown outcome 'gold'; the world grants: None, at-key, key"):
        env.instant_step("gold")
    with pytest.raises(ValueError, match="action 7 is outside the action space Discrete\\(7\\) \\(0=left"):
        env.step(7)
    with pytest.raises(ValueError, match="unknown DoorKey task 'doorkey-9x9'; valid: doorkey-8x8, "):
        example.WORLD.env_id("doorkey-9x9")


@pytest.mark.slow
def test_the_installed_example_is_listed_and_trains_through_the_command_line(tmp_path):
    """``pip install --target`` of the example, as a user would, then ``ot-bench list`` and ``ot-bench train``."""
    site = tmp_path / "site"
    install = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--quiet", "--target",
               str(site), str(EXAMPLE)]  # fmt: skip
    result = subprocess.run(install, capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    assert list(site.glob("ot_bench_minigrid-*.dist-info/entry_points.txt"))
    environment = {**os.environ, "PYTHONPATH": str(site), "OMP_NUM_THREADS": "1", "TQDM_DISABLE": "1"}

    def console(*argv: str) -> subprocess.CompletedProcess:
        return subprocess.run([str(OT_BENCH), *argv], capture_output=True, text=True, env=environment, cwd=tmp_path)

    listed = console("list")
    assert listed.returncode == 0 and listed.stderr == "", listed.stderr[-3000:]
    assert "minigrid/doorkey-8x8" in listed.stdout and "minigrid/doorkey-16x16" in listed.stdout
    assert "craft/get-gold" in listed.stdout  # the shipped worlds beside it
    trained = console("train", "minigrid/doorkey-8x8", "--learner", "ours", "--budget", "4000", "--out", "run")
    assert trained.returncode == 0, trained.stderr[-3000:]
    run = tmp_path / "run"
    config = json.loads((run / "config.json").read_text())
    assert config["task"] == "minigrid/doorkey-8x8" and config["hyperparameters"]["n_envs"] == 8  # the world's file
    assert len((run / "curve.csv").read_text().splitlines()) >= 2
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["env_steps"] >= 4000 and metrics["levels"] == 6
    assert "ours on minigrid/doorkey-8x8, seed 0" in trained.stdout
