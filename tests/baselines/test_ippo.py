"""ippo: parameter-shared PPO on the multi-agent football tasks: offered as a learner, the same run for the same
seed, a checkpoint that resumes as the uninterrupted run, `ot-bench train` through the CLI, a single-agent task
refused."""

import json

import numpy as np
import pytest
import torch

from ot_bench.baselines.ippo import IPPO, MAPPO
from ot_bench.cli import main
from ot_bench.learners import learner_class, learner_names

TASK = "football/academy-pass-and-shoot-with-keeper-agents"
FAST = {"num_envs": 2, "num_steps": 32, "eval_every": 128, "eval_episodes": 2, "eval_envs": 2, "update_epochs": 2}


def parameters(learner: IPPO) -> np.ndarray:
    return torch.cat([p.detach().flatten() for p in learner.network.parameters()]).numpy()


def test_ippo_and_mappo_are_entry_point_learners():
    assert "ippo" in learner_names() and learner_class("ippo") is IPPO and learner_class("mappo") is MAPPO


def test_mappos_critic_sees_every_agents_observation_and_its_actor_its_own():
    ippo, mappo = IPPO(TASK, FAST, seed=0), MAPPO(TASK, FAST, seed=0)
    assert ippo.network.critic[0].in_features == ippo.network.actor[0].in_features == 115 + 2
    assert mappo.network.actor[0].in_features == 115 + 2 and mappo.network.critic[0].in_features == 2 * 115 + 2
    rows = torch.from_numpy(np.stack([mappo._inputs(env.reset(seed=i)[0]) for i, env in enumerate(mappo.envs)]))
    seen = mappo.critic_view(rows)  # (envs, agents, 2 * 115 + 2)
    assert torch.equal(seen[:, 0, :230], seen[:, 1, :230]) and torch.equal(seen[:, 1, 115:230], rows[:, 1, :115])
    assert seen[:, :, 230:].tolist() == rows[:, :, 115:].tolist()  # then each agent's own one-hot
    mappo.learn(128)
    assert mappo.updates == 2 and len(mappo.curve) == 1


def test_the_same_seed_gives_the_same_run_and_another_seed_another():
    runs = []
    for seed in (0, 0, 1):
        learner = IPPO(TASK, FAST, seed=seed)
        learner.learn(256)
        runs.append((learner.curve, parameters(learner), learner.episodes))
    assert runs[0][0] == runs[1][0] and np.array_equal(runs[0][1], runs[1][1]) and runs[0][2] == runs[1][2]
    assert not np.array_equal(runs[0][1], runs[2][1])
    assert [point["env_steps"] for point in runs[0][0]] == [128, 256]


def test_the_batch_is_every_agent_of_every_env_and_the_network_sees_the_agent(monkeypatch):
    learner = IPPO(TASK, FAST, seed=0)
    seen = []
    forward = learner.network.get_action_and_value
    monkeypatch.setattr(
        learner.network,
        "get_action_and_value",
        lambda x, critic_x, a=None: seen.append(x.shape) or forward(x, critic_x, a),
    )
    learner.learn(64)
    n_agents = len(learner.agents)
    assert n_agents == 2 and seen[0] == (FAST["num_envs"] * n_agents, 115 + n_agents)  # one row per agent, its one-hot
    rows = learner._inputs(learner.envs[0].reset(seed=0)[0])
    assert rows[:, 115:].tolist() == np.eye(n_agents).tolist()


@pytest.mark.parametrize("learner_class", [IPPO, MAPPO])
def test_a_checkpoint_taken_in_a_rollout_resumes_as_the_uninterrupted_run(learner_class, tmp_path):
    config = {**FAST, "eval_every": 48}  # evaluations (and ot-bench train's checkpoints) within rollouts of 64 steps
    whole = learner_class(TASK, config, seed=3).learn(256)

    def save_at_the_second_evaluation(learner, point):
        if len(learner.curve) == 2:
            learner.save(tmp_path / "checkpoint")

    learner_class(TASK, config, seed=3).learn(256, save_at_the_second_evaluation)
    resumed = []
    for _ in range(2):  # one after the other: loading restores the global generators the learner samples from
        run = learner_class.load(tmp_path / "checkpoint")
        assert run.env_steps == 96 and run._rollout_step == 16 and all(log.actions for log in run._episodes)
        resumed.append(run.learn(256))
    for run in resumed:
        assert run.curve == whole.curve and len(whole.curve) == 5
        assert (run.episodes, run.updates) == (whole.episodes, whole.updates)
        assert np.array_equal(parameters(run), parameters(whole))


def test_a_single_agent_task_is_refused_naming_the_multi_agent_ones():
    with pytest.raises(ValueError, match=r"ippo learns multi-agent tasks.*football/academy-3-vs-1-with-keeper-agents"):
        IPPO("football/academy-3-vs-1-with-keeper", FAST)


def test_ot_bench_train_runs_ippo_into_a_run_directory(tmp_path, capsys):
    config = tmp_path / "fast.json"
    config.write_text(json.dumps(FAST))
    out = tmp_path / "run"
    argv = ["train", TASK, "--learner", "ippo", "--budget", "256", "--out", str(out), "--config", str(config)]
    assert main(argv) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["env_steps"] == 256 and metrics["steps_per_s"] > 0
    assert (out / "curve.csv").read_text().splitlines()[0] == "env_steps,episodes,success,mean_return"
    assert f"ippo on {TASK}, seed 0" in capsys.readouterr().out


def test_a_single_agent_learner_on_a_multi_agent_task_is_one_line_and_exit_code_2(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["train", TASK, "--learner", "flat-dqn", "--budget", "100", "--out", str(out)])
    err = capsys.readouterr().err
    assert (
        code == 2
        and f"flat-dqn learns single-agent tasks; {TASK} has 2 agents: learn it with ippo, mappo, ours, ovi" in err
    )
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_sweep_leaves_out_the_pairs_of_the_wrong_kind_saying_why():
    from ot_bench.sweep import grid

    single = "football/academy-3-vs-1-with-keeper"
    cells, left_out = grid([TASK, single], ["flat-dqn", "ippo", "ours"], [0], 100, "runs")
    pairs = [(cell.task, cell.learner) for cell in cells]
    assert pairs == [(TASK, "ippo"), (TASK, "ours"), (single, "flat-dqn"), (single, "ours")]
    assert len(left_out) == 2 and "flat-dqn learns single-agent tasks" in left_out[0]
    assert "ippo learns multi-agent tasks" in left_out[1]
