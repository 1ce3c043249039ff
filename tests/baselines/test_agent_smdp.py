"""ours and ovi on a multi-agent task: one SMDP DQN shared by every agent over the per-player templates, each
agent's transitions its own (ovi's discounted by their exact duration, ours' per decision); the greedy choice
played with primitive actions as the wrapper plays it; the same run for the same seed; checkpoints; the CLI."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from ot_bench.agent_options import AgentOptionsPolicy
from ot_bench.baselines import make_learner
from ot_bench.baselines.agent_smdp import OursAgents, OviAgents
from ot_bench.baselines.ours import OptionTemplates
from ot_bench.cli import main
from ot_bench.envs.football.player_templates import PLAYER_TEMPLATES, player_options_env

TASK = "football/academy-3-vs-1-with-keeper-agents"
FAST = {"eval_every": 300, "eval_episodes": 2, "eval_envs": 2, "learn_every": 100, "gradient_steps": 2}


def parameters(learner) -> np.ndarray:
    return torch.cat([p.detach().flatten() for p in learner.dqn.q.parameters()]).numpy()


def test_ours_and_ovi_on_a_multi_agent_task_are_the_shared_per_agent_learner():
    ours, ovi = make_learner("ours", TASK, FAST), make_learner("ovi", TASK, FAST)
    assert type(ours) is OursAgents and type(ovi) is OviAgents and (ours.name, ovi.name) == ("ours", "ovi")
    assert ours.dqn.n_actions == len(PLAYER_TEMPLATES) and ours.dqn.q[0].in_features == 115 + 3  # + the one-hot
    assert type(make_learner("ours", "football/academy-3-vs-1-with-keeper", {})) is OptionTemplates


@pytest.mark.parametrize("name", ["ours", "ovi"])
def test_every_agents_transitions_are_its_own_discounted_as_the_learner_says(name, monkeypatch):
    learner = make_learner(name, TASK, FAST)
    seen = []
    observe = learner.dqn.observe

    def recording(inputs, option, reward, following, terminated, discount, duration, truncated, mask):
        seen.append((int(np.argmax(inputs[115:])), discount, duration))
        observe(inputs, option, reward, following, terminated, discount, duration, truncated, mask)

    monkeypatch.setattr(learner.dqn, "observe", recording)
    learner.learn(200)
    gamma = learner.gamma
    assert {agent for agent, _, _ in seen} == {0, 1, 2}
    for agent in range(3):  # each agent's options cover every step it played
        assert sum(d for a, _, d in seen if a == agent) == learner.env_steps
    if name == "ovi":
        assert all(discount == pytest.approx(gamma**duration) for _, discount, duration in seen)
    else:
        assert all(discount == gamma for _, discount, _ in seen)


def test_the_greedy_policy_plays_on_the_gymnasium_env_the_episode_the_wrapper_plays():
    def first_allowed(agents, observations, masks):
        return [int(np.flatnonzero(mask)[-1]) for mask in masks]

    wrapper = player_options_env(TASK.partition("/")[2])
    _, infos = wrapper.reset(seed=7)
    while wrapper.agents:
        deciding = [a for a in wrapper.agents if infos[a]["deciding"]]
        choices = first_allowed(deciding, None, [infos[a]["action_mask"] for a in deciding])
        *_, infos = wrapper.step(dict(zip(deciding, choices, strict=True)))
    env = gym.make("ot_bench/FootballAgents-Academy3Vs1WithKeeper-v2")
    observations, _ = env.reset(seed=7)
    policy, done = AgentOptionsPolicy(env.unwrapped, PLAYER_TEMPLATES, first_allowed), False
    while not done:
        observations, _, terminated, truncated, _ = env.step(policy.act(observations))
        done = terminated or truncated
    assert env.unwrapped.game.steps == wrapper.elapsed_steps and env.unwrapped.game.score.tolist() == [
        int(x) for x in wrapper.world.game.score
    ]


def test_the_same_seed_gives_the_same_run():
    runs = []
    for _ in range(2):
        learner = make_learner("ovi", TASK, FAST, seed=2)
        learner.learn(300)
        runs.append((learner.curve, parameters(learner)))
    assert runs[0][0] == runs[1][0] and np.array_equal(runs[0][1], runs[1][1]) and len(runs[0][0]) == 1


@pytest.mark.parametrize("name", ["ours", "ovi"])
def test_a_checkpoint_taken_in_an_episode_resumes_as_the_uninterrupted_run(name, tmp_path):
    whole = make_learner(name, TASK, FAST, seed=2).learn(1_200)

    def save_at_the_second_evaluation(learner, point):  # as ot-bench train does, in the middle of an episode
        if len(learner.curve) == 2:
            learner.save(tmp_path / "checkpoint")

    make_learner(name, TASK, FAST, seed=2).learn(1_200, save_at_the_second_evaluation)
    resumed = type(whole).load(tmp_path / "checkpoint")
    assert resumed._episode.running and resumed._episode.actions and len(resumed.curve) == 2
    resumed.learn(1_200)
    assert resumed.curve == whole.curve and len(whole.curve) == 4
    assert (resumed.episodes, resumed.env_steps) == (whole.episodes, whole.env_steps)
    assert np.array_equal(parameters(resumed), parameters(whole))


def test_ot_bench_train_runs_ovi_on_a_multi_agent_task(tmp_path, capsys):
    config = tmp_path / "fast.json"
    config.write_text(json.dumps(FAST))
    out = tmp_path / "run"
    assert main(["train", TASK, "--learner", "ovi", "--budget", "300", "--out", str(out), "--config", str(config)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["env_steps"] >= 300 and (out / "checkpoint" / "state.json").exists()
    assert f"ovi on {TASK}, seed 0" in capsys.readouterr().out
