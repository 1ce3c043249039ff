"""`ot-bench train`: a run directory that resumes to the uninterrupted curve, killed at any point; bad input is one
line, exit 2."""

import json
import os
import subprocess
import time

import pytest

from ot_bench.cli import main

FAST = {"eval_every": 1_000, "eval_episodes": 5, "gradient_steps": 2, "learn_every": 50, "memory_size": 2_000}


@pytest.fixture
def config_file(tmp_path):
    path = tmp_path / "fast.json"
    path.write_text(json.dumps(FAST))
    return path


def train(*argv: str) -> int:
    return main(["train", "craft/make-stick", "--learner", "ours", *argv])


def test_a_run_directory_records_config_curve_metrics_and_a_checkpoint(tmp_path, config_file, capsys):
    out = tmp_path / "run"
    assert train("--budget", "3000", "--out", str(out), "--config", str(config_file)) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["task"] == "craft/make-stick" and config["learner"] == "ours" and config["seed"] == 0
    assert config["torch_threads"] == 1
    assert config["hyperparameters"]["gradient_steps"] == 2 and config["hyperparameters"]["memory_size"] == 2000
    assert config["git_commit"] and config["hardware"]["cpus"] and config["suite_version"]
    rows = (out / "curve.csv").read_text().splitlines()
    assert rows[0].startswith("env_steps,episodes,level,task,success") and len(rows) >= 3
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["env_steps"] >= 3000 and metrics["levels"] == 2 and "wall_clock_s" in metrics
    assert (out / "checkpoint" / "state.json").exists() and (out / "checkpoint" / "tensors.pt").exists()
    printed = capsys.readouterr().out
    assert "ours on craft/make-stick, seed 0: 0/2 levels learned, no composed agent yet" in printed


def test_a_run_that_ends_before_its_first_evaluation_says_so(tmp_path, capsys):
    argv = ["train", "craft/get-wood", "--learner", "flat-dqn", "--budget", "500", "--out", str(tmp_path / "run")]
    assert main(argv) == 0  # flat-dqn evaluates every 5,000 steps
    printed = capsys.readouterr().out
    assert "not evaluated (the budget ended before the first evaluation)" in printed and "None" not in printed


def test_resume_continues_to_the_uninterrupted_curve(tmp_path, config_file):
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    assert train("--budget", "4000", "--out", str(whole), "--config", str(config_file)) == 0
    assert train("--budget", "2000", "--out", str(parts), "--config", str(config_file)) == 0
    assert train("--budget", "4000", "--out", str(parts), "--config", str(config_file), "--resume") == 0
    assert (parts / "curve.csv").read_text() == (whole / "curve.csv").read_text()


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--learner", "sarsa"], "unknown learner 'sarsa'; valid learners: flat-dqn, hac, her, ippo, mappo, ours, ovi"),
        (["--learner", "hac"], "learner 'hac' does not apply to the craft world; it learns in: stacking"),
        (["--budget", "0"], "invalid budget '0'"),
        (["--resume"], "nothing to resume"),
        (["--config", "missing.toml"], "cannot read --config"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(tmp_path, capsys, argv, expected):
    argv = ["--out", str(tmp_path / "run"), *argv]
    code = main(["train", "craft/make-stick", *(["--learner", "ours"] if "--learner" not in argv else []), *argv])
    err = capsys.readouterr().err
    assert code == 2 and expected in err and len(err.strip().splitlines()) == 1


def test_an_existing_run_is_not_overwritten(tmp_path, config_file, capsys):
    out = tmp_path / "run"
    assert train("--budget", "1000", "--out", str(out), "--config", str(config_file)) == 0
    before = (out / "curve.csv").read_text()
    assert train("--budget", "1000", "--out", str(out), "--config", str(config_file)) == 2
    assert "already holds a run: pass --resume" in capsys.readouterr().err
    assert (out / "curve.csv").read_text() == before


def test_a_run_s_config_json_replays_it_with_every_node_s_settings(tmp_path):
    """Football's nodes learn with the world's Table 10: fed back, a record must not flatten them to the top level's."""
    short = tmp_path / "short.json"
    short.write_text(json.dumps({"eval_every": 2_000, "eval_episodes": 1, "n_envs": 1}))
    first, replay = tmp_path / "first", tmp_path / "replay"
    command = ["ot-bench", "train", "football/hard", "--learner", "ours", "--budget", "4000", "--seed", "3"]
    environment = {**os.environ, "TQDM_DISABLE": "1"}
    subprocess.run([*command, "--config", str(short), "--out", str(first)], check=True, env=environment)
    recorded = json.loads((first / "config.json").read_text())["hyperparameters"]
    top, nodes = recorded["learning_rate"], recorded["nodes"]
    assert nodes["hard-attack"]["learning_rate"] == 0.005 != top  # Table 10's, not the top level's
    assert nodes["hard-attack"]["learn_every"] == 30_000  # Table 10's
    assert nodes["*-attack"]["level_steps"] == 300_000  # ours' own: the attack's 0.3M before the composed game
    subprocess.run(
        [*command, "--config", str(first / "config.json"), "--out", str(replay)], check=True, env=environment
    )
    assert json.loads((replay / "config.json").read_text())["hyperparameters"] == recorded
    curve = (first / "curve.csv").read_bytes()
    assert curve == (replay / "curve.csv").read_bytes() and len(curve.splitlines()) >= 2
    refused = subprocess.run(
        ["ot-bench", "train", "football/hard", "--learner", "ovi", "--config", str(first / "config.json"),
         "--out", str(tmp_path / "other")], capture_output=True, text=True, env=environment,
    )  # fmt: skip
    assert refused.returncode == 2 and "records a run of 'ours', not 'ovi'" in refused.stderr


@pytest.mark.parametrize(("every", "saves"), [("0", "each evaluation and the end"), ("1e9", "the end only")])
def test_checkpoints_come_at_most_every_checkpoint_every_seconds(tmp_path, config_file, monkeypatch, every, saves):
    from ot_bench.baselines.learner import Learner

    written = []
    monkeypatch.setattr(Learner, "save", lambda self, path: written.append(self.env_steps))
    out = tmp_path / "run"
    assert train("--budget", "3000", "--out", str(out), "--config", str(config_file), "--checkpoint-every", every) == 0
    evaluations = len((out / "curve.csv").read_text().splitlines()) - 1
    assert evaluations >= 3 and len(written) == (evaluations + 1 if saves.startswith("each") else 1)


@pytest.mark.parametrize(
    ("task", "learner", "config", "budget"),
    [
        ("craft/get-wood", "flat-dqn", {"eval_every": 1_000, "eval_episodes": 3}, 6_000),  # between sb3's rollouts
        ("football/academy-3-vs-1-with-keeper-agents", "mappo",  # within a rollout and the envs' episodes
         {"eval_every": 1_500, "eval_episodes": 2, "eval_envs": 2, "num_envs": 2, "num_steps": 64}, 9_000),
    ],
)  # fmt: skip
def test_a_run_killed_in_an_episode_resumes_to_the_uninterrupted_curve(tmp_path, task, learner, config, budget):
    short = tmp_path / "short.json"
    short.write_text(json.dumps(config))
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    command = ["ot-bench", "train", task, "--learner", learner, "--budget", str(budget), "--config", str(short)]
    environment = {**os.environ, "TQDM_DISABLE": "1"}
    subprocess.run([*command, "--out", str(whole)], check=True, env=environment, capture_output=True)
    run = subprocess.Popen([*command, "--out", str(killed), "--checkpoint-every", "0"], env=environment,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    curve = killed / "curve.csv"
    while run.poll() is None and not (curve.exists() and len(curve.read_text().splitlines()) >= 3):
        time.sleep(0.05)
    run.kill()  # after the second evaluation's checkpoint, most likely in the middle of an episode
    run.wait()
    assert not (killed / "metrics.json").exists()
    subprocess.run([*command, "--out", str(killed), "--resume"], check=True, env=environment, capture_output=True)
    assert curve.read_bytes() == (whole / "curve.csv").read_bytes()
