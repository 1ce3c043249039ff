"""The one checkpoint format: a learner's nested state back as it was, optimizer state included, and no pickle."""

import json

import numpy as np
import pytest
import torch
from torch import nn

from ot_bench.baselines import LEARNERS, checkpoint, make_learner


def test_a_nested_state_comes_back_as_it_was(tmp_path):
    rng = np.random.default_rng(7)
    rng.random(3)
    state = {
        "curve": [{"success": 0.5, "composed_success": None}],
        "memory": {"arrays": {"observations": np.arange(6, dtype=np.float32).reshape(2, 3)}, "pos": 2},
        "masks": np.array([True, False]),
        "weights": torch.ones(2, 2),
        "rng": checkpoint.generator_state(rng),
        "count": np.int64(3),
    }
    checkpoint.write(tmp_path / "ck", state)
    back = checkpoint.read(tmp_path / "ck")
    assert back["curve"] == state["curve"] and back["count"] == 3 and back["memory"]["pos"] == 2
    assert np.array_equal(back["memory"]["arrays"]["observations"], state["memory"]["arrays"]["observations"])
    assert back["masks"].dtype == bool and np.array_equal(back["masks"], state["masks"])
    assert torch.equal(back["weights"], state["weights"])
    again = np.random.default_rng(0)
    checkpoint.set_generator_state(again, back["rng"])
    assert again.random() == rng.random()
    json.loads((tmp_path / "ck" / checkpoint.STATE).read_text())  # plain JSON beside the tensors
    torch.load(tmp_path / "ck" / checkpoint.TENSORS, weights_only=True)  # loadable without unpickling objects


@pytest.mark.parametrize("fused", [True, False])
def test_an_optimizer_goes_on_exactly_as_it_would_have(tmp_path, fused):
    torch.manual_seed(0)
    x = torch.randn(8, 4)

    def trained(model, optimizer, steps):
        for _ in range(steps):
            optimizer.zero_grad()
            model(x).pow(2).sum().backward()
            optimizer.step()

    model = nn.Linear(4, 2)
    optimizer = torch.optim.Adam(model.parameters(), lr=0.01, fused=fused)
    trained(model, optimizer, 3)
    checkpoint.write(tmp_path / "ck", {"model": model.state_dict(), "optimizer": optimizer.state_dict()})
    state = checkpoint.read(tmp_path / "ck")
    copy = nn.Linear(4, 2)
    copy_optimizer = torch.optim.Adam(copy.parameters(), lr=0.01, fused=fused)
    copy.load_state_dict(state["model"])
    copy_optimizer.load_state_dict(state["optimizer"])
    trained(model, optimizer, 3)
    trained(copy, copy_optimizer, 3)
    assert torch.equal(model.weight, copy.weight)


def test_a_write_killed_between_its_renames_or_before_its_cleanup_leaves_a_checkpoint_to_go_on_from(tmp_path):
    path, retired = tmp_path / "ck", tmp_path / ".ck.old"
    checkpoint.write(path, {"step": 1})
    path.rename(retired)  # killed after moving the old copy aside, before the new one took its place
    assert checkpoint.read(path) == {"step": 1} and not retired.exists()
    checkpoint.write(path, {"step": 2})
    retired.mkdir()
    (retired / "state.json").write_text("{}")  # killed while removing the retired copy: it is left behind
    checkpoint.write(path, {"step": 3})
    assert checkpoint.read(path) == {"step": 3} and not retired.exists()


def test_a_folder_without_a_checkpoint_or_with_an_old_one_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="holds no checkpoint"):
        checkpoint.read(tmp_path)
    (tmp_path / "learner.json").write_text("{}")  # the format before state.json and tensors.pt
    with pytest.raises(ValueError, match="checkpoint of an older ot-bench"):
        checkpoint.read(tmp_path)


@pytest.mark.parametrize(
    ("name", "task", "config", "added"),
    [
        ("flat-dqn", "craft/get-wood", {"eval_every": 500, "eval_episodes": 2}, ("episode", "action_space_rng")),
        ("ippo", "football/academy-pass-and-shoot-with-keeper-agents",
         {"num_envs": 2, "num_steps": 32, "eval_every": 48, "eval_episodes": 2, "eval_envs": 2, "update_epochs": 1},
         ("episodes_running", "rollout", "rollout_step")),
        ("ovi", "football/academy-3-vs-1-with-keeper-agents",
         {"eval_every": 150, "eval_episodes": 2, "eval_envs": 2, "learn_every": 100, "gradient_steps": 1},
         ("episode", "started")),
    ],
)  # fmt: skip
def test_a_checkpoint_from_before_episodes_were_kept_resumes_with_a_fresh_episode(name, task, config, added, tmp_path):
    first = make_learner(name, task, config, seed=1).learn(300)
    first.save(tmp_path / "checkpoint")
    state = json.loads((tmp_path / "checkpoint" / checkpoint.STATE).read_text())
    assert set(added) <= set(state)
    for key in added:  # as an earlier ot-bench wrote it
        del state[key]
    (tmp_path / "checkpoint" / checkpoint.STATE).write_text(json.dumps(state))
    resumed = LEARNERS[name].load(tmp_path / "checkpoint").learn(1_000)
    assert resumed.env_steps >= 1_000 and len(resumed.curve) > len(first.curve)
