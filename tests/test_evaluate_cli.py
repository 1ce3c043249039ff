"""`ot-bench evaluate`: a user's policy or learner scored on a task's protocol into a record; crashes and timeouts
are results, --resume carries on, bad input is one line and exit code 2."""

import json
import textwrap

import pytest

from ot_bench import records
from ot_bench.cli import main


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a default --out lands here, never in the checkout


def agent_file(tmp_path, name, source):
    path = tmp_path / f"{name}.py"
    path.write_text(textwrap.dedent(source))
    return f"{path}:make"


def evaluate(capsys, *argv):
    code = main(["evaluate", *argv])
    out, err = capsys.readouterr()
    return code, out, err


# -- the policy protocol --------------------------------------------------------------------------


def test_the_scripted_expert_solves_every_episode_and_is_ranked(tmp_path, capsys):
    out = tmp_path / "expert.json"
    code, stdout, _ = evaluate(
        capsys, "craft/get-wood", "--agent", "ot_bench.agents:scripted_expert", "--out", str(out)
    )
    assert code == 0
    record = records.load(out)
    assert record["task"] == "craft/get-wood" and record["method"] == "scripted_expert"
    assert record["protocol"]["kind"] == "policy" and record["protocol"]["episodes"] == 30
    assert record["protocol"]["budget"] is None and record["config"] == {"agent": "ot_bench.agents:scripted_expert"}
    (run,) = record["runs"]
    assert run["seed"] == 0 and run["status"] == "complete"
    assert len(run["episodes"]) == 30 and all(e["status"] == "ok" and e["success"] for e in run["episodes"])
    assert len({e["seed"] for e in run["episodes"]}) == 30
    assert run["final"]["success"] == 1.0 and run["final"]["failed"] == 0 and run["auc"] is None
    assert "the policy protocol, 30 evaluation episodes" in stdout
    assert "seed 0: success 1.00" in stdout and f"record: {out}" in stdout
    header, *rows = stdout[stdout.index("\nrank ") + 1 :].splitlines()
    assert "final success rate IQM [95% CI]" in header
    mine = [row for row in rows if "scripted_expert <- yours" in row]
    assert len(mine) == 1 and "1.00 [1.00, 1.00]" in mine[0]


def test_marl_eval_json_holds_the_last_evaluations_episodes(tmp_path, capsys):
    marl = tmp_path / "marl.json"
    argv = ["--agent", "ot_bench.agents:scripted_expert", "--out", str(tmp_path / "r.json"), "--marl-eval", str(marl)]
    code, stdout, _ = evaluate(capsys, "craft/get-wood", "--name", "expert", *argv)
    assert code == 0 and f"marl-eval JSON: {marl}" in stdout
    exported = json.loads(marl.read_text())
    seed = exported["craft"]["get-wood"]["expert"]["seed_0"]
    assert list(seed) == ["absolute_metrics"]  # a policy has no curve
    assert seed["absolute_metrics"]["success_rate"] == [1.0] * 30 and len(seed["absolute_metrics"]["return"]) == 30


CRASHING = """
    from ot_bench.agents import scripted_expert

    def make(env, task):
        expert = scripted_expert(env, task)
        calls = [0]

        def act(observation):
            calls[0] += 1
            if calls[0] <= 2:  # the first step of the first two episodes
                raise RuntimeError(f"boom {calls[0]}")
            return expert.act(observation)

        return act
"""


def test_episodes_that_crash_are_recorded_and_the_evaluation_goes_on(tmp_path, capsys):
    out = tmp_path / "crashing.json"
    code, stdout, _ = evaluate(
        capsys, "craft/get-wood", "--agent", agent_file(tmp_path, "crashing", CRASHING), "--out", str(out)
    )
    assert code == 0
    (run,) = records.load(out)["runs"]
    episodes = run["episodes"]
    assert run["status"] == "complete" and len(episodes) == 30
    assert [e["status"] for e in episodes[:2]] == ["crashed", "crashed"]
    assert episodes[0]["error"].startswith("RuntimeError: boom 1") and "crashing.py" in episodes[0]["error"]
    assert episodes[1]["error"].startswith("RuntimeError: boom 2")
    assert not any(e["success"] for e in episodes[:2])
    assert all(e["status"] == "ok" and e["success"] and "error" not in e for e in episodes[2:])
    assert run["final"]["failed"] == 2 and run["final"]["success"] == pytest.approx(28 / 30)
    assert "2 episodes failed" in stdout


SLOW = """
    import time
    from pathlib import Path

    from ot_bench.agents import scripted_expert

    def make(env, task):
        expert = scripted_expert(env, task)
        calls = [0]

        def act(observation):
            calls[0] += 1
            if calls[0] == 1:  # the first episode's first step hangs
                time.sleep(3)
                Path(__file__).with_name("slept-through").touch()
            return expert.act(observation)

        return act
"""


def test_an_episode_past_the_timeout_is_cut_short_and_recorded(tmp_path, capsys):
    out = tmp_path / "slow.json"
    agent = agent_file(tmp_path, "slow", SLOW)
    code, _, _ = evaluate(capsys, "craft/get-wood", "--agent", agent, "--out", str(out), "--episode-timeout", "0.2")
    assert code == 0
    assert not (tmp_path / "slept-through").exists()  # interrupted, not waited for
    (run,) = records.load(out)["runs"]
    first, *others = run["episodes"]
    assert first["status"] == "timeout" and not first["success"] and "0.2 s limit" in first["error"]
    assert len(others) == 29 and all(e["status"] == "ok" and e["success"] for e in others)
    assert run["final"]["failed"] == 1 and run["status"] == "complete"


# -- the learning protocol ------------------------------------------------------------------------

LEARNER = """
    class Random:
        def __init__(self, env, seed):
            self.space, self.seed = env.action_space, seed
            self.space.seed(seed)

        def act(self, observation):
            return self.space.sample()

        def learn(self, env, budget, callback):
            env.reset(seed=self.seed)
            steps = 0
            while True:
                _, _, terminated, truncated, _ = env.step(self.space.sample())
                steps += 1
                if CRASH_AT is not None and self.seed == 1 and steps == CRASH_AT:
                    raise ValueError("diverged")
                if not callback(self):
                    return
                if terminated or truncated:
                    env.reset()

    CRASH_AT = None

    def make(env, seed):
        return Random(env, seed)
"""


def test_a_learner_is_evaluated_along_its_budget_seed_by_seed(tmp_path, capsys):
    out = tmp_path / "learner.json"
    agent = agent_file(tmp_path, "learner", LEARNER)
    code, stdout, _ = evaluate(
        capsys, "craft/get-wood", "--agent", agent, "--budget", "2000", "--seeds", "0", "1", "--out", str(out)
    )
    assert code == 0
    record = records.load(out)
    protocol = record["protocol"]
    assert protocol["kind"] == "learning" and protocol["budget"] == 2000  # chosen by the agent's learn()
    assert protocol["eval_every"] == 5000 and protocol["episodes"] == 30
    assert [run["seed"] for run in record["runs"]] == [0, 1]
    for run in record["runs"]:
        assert run["status"] == "complete" and run["budget"] == 2000
        assert run["curve"] and run["curve"][-1]["env_steps"] <= 2000 + 5
        assert run["curve"][-1]["env_steps"] >= 1990  # it learned until the budget was spent
        assert run["final"]["env_steps"] == run["curve"][-1]["env_steps"] and run["final"]["episodes"] > 0
        assert len(run["episodes"]) == 30 and 0.0 <= run["auc"] <= 1.0
    assert "the learning protocol" in stdout and "budget 2,000 steps" in stdout
    assert "learner <- yours" not in stdout and "make <- yours" in stdout


def test_a_learner_that_raises_crashes_its_seed_only(tmp_path, capsys):
    out = tmp_path / "crashing-learner.json"
    agent = agent_file(tmp_path, "crashing_learner", LEARNER.replace("CRASH_AT = None", "CRASH_AT = 300"))
    code, stdout, _ = evaluate(
        capsys, "craft/get-wood", "--agent", agent, "--budget", "1000", "--seeds", "0", "1", "--out", str(out)
    )
    assert code == 0
    done, crashed = records.load(out)["runs"]
    assert done["seed"] == 0 and done["status"] == "complete" and done["curve"][-1]["env_steps"] <= 1000
    assert crashed["seed"] == 1 and crashed["status"] == "crashed" and crashed["error"] == "ValueError: diverged"
    assert crashed["curve"] == [] and crashed["final"]["success"] is None
    assert "seed 1: crashed: ValueError: diverged" in stdout


# -- resuming -------------------------------------------------------------------------------------


def test_resume_skips_finished_seeds_and_an_existing_record_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "random.json"
    agent = ["--agent", "ot_bench.agents:random_agent", "--out", str(out)]
    code, _, _ = evaluate(capsys, "craft/get-wood", *agent, "--seeds", "0")
    assert code == 0
    before = out.read_text()
    first = json.loads(before)["runs"][0]

    code, _, err = evaluate(capsys, "craft/get-wood", *agent, "--seeds", "0", "1")
    assert code == 2 and "holds a record already" in err and "--resume" in err and len(err.strip().splitlines()) == 1
    assert out.read_text() == before

    code, stdout, _ = evaluate(capsys, "craft/get-wood", *agent, "--seeds", "0", "1", "--resume")
    assert code == 0 and f"seed 0: already in {out}, skipped" in stdout and "seed 1: success" in stdout
    runs = records.load(out)["runs"]
    assert [run["seed"] for run in runs] == [0, 1] and runs[0] == first  # seed 0 untouched
    assert all(run["status"] == "complete" and len(run["episodes"]) == 30 for run in runs)

    code, _, err = evaluate(capsys, "craft/get-wood", *agent, "--name", "other", "--resume")
    assert code == 2 and "different method" in err
    code, _, err = evaluate(
        capsys,
        "craft/get-wood",
        "--agent",
        "ot_bench.agents:random_agent",
        "--out",
        str(tmp_path / "no.json"),
        "--resume",
    )
    assert code == 2 and "nothing to resume" in err and not (tmp_path / "no.json").exists()


# -- bad input ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["craft/nope"], "unknown task 'craft/nope'; valid tasks: craft/get-wood"),
        (["craft/get-wood", "--agent", "nomodule:x"], "importing 'nomodule' failed: ModuleNotFoundError"),
        (["craft/get-wood", "--agent", "ot_bench.agents:nope"], "has no callable 'nope'; its callables: "),
        (["craft/get-wood", "--agent", "noseparator"], "'noseparator': use MODULE:FACTORY or FILE.py:FACTORY"),
        (["craft/get-wood", "--agent", "ot_bench.agents:"], "use MODULE:FACTORY"),
        (["craft/get-wood", "--agent", "missing/agent.py:make"], "file 'missing/agent.py' does not exist"),
        (["craft/get-wood", "--protocol", "bogus"], "argument --protocol: invalid choice: 'bogus'"),
        (["craft/get-wood", "--episode-timeout", "-1"], "invalid time '-1'"),
        (["craft/get-wood", "--episode-timeout", "0"], "invalid time '0'"),
        (["craft/get-wood", "--budget", "0"], "invalid budget '0'"),
        (["craft/get-wood", "--seeds", "-2"], "invalid seed '-2'"),
    ],
)
def test_bad_input_is_one_line_naming_the_problem_and_exit_code_2(tmp_path, capsys, argv, expected):
    out = tmp_path / "never.json"
    if "--agent" not in argv:
        argv = [*argv, "--agent", "ot_bench.agents:random_agent"]
    code, _, err = evaluate(capsys, *argv, "--out", str(out))
    assert code == 2 and expected in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_an_agent_module_that_fails_to_import_is_bad_input(tmp_path, capsys):
    agent = agent_file(tmp_path, "broken", "raise ImportError('needs a GPU')\n")
    code, _, err = evaluate(capsys, "craft/get-wood", "--agent", agent, "--out", str(tmp_path / "r.json"))
    assert code == 2 and "ImportError: needs a GPU" in err and len(err.strip().splitlines()) == 1
    other = agent_file(tmp_path, "other", "def make():\n    pass\n").replace(":make", ":other")
    code, _, err = evaluate(capsys, "craft/get-wood", "--agent", other, "--out", str(tmp_path / "r.json"))
    assert code == 2 and "has no callable 'other'; its callables: make" in err


def test_the_learning_protocol_for_an_agent_that_cannot_learn_is_bad_input(tmp_path, capsys):
    out = tmp_path / "r.json"
    argv = ["--agent", "ot_bench.agents:random_agent", "--protocol", "learning", "--budget", "1000", "--out", str(out)]
    code, _, err = evaluate(capsys, "craft/get-wood", *argv)
    assert code == 2 and "has no learn(env, budget, callback) method" in err and not out.exists()


# -- stable-baselines3 models ---------------------------------------------------------------------

SB3 = """
    import stable_baselines3

    def make(env, seed):
        return stable_baselines3.DQN("MlpPolicy", env, seed=seed)
"""


def test_an_sb3_model_is_a_policy_scored_through_predict(tmp_path, capsys):
    out = tmp_path / "dqn.json"
    code, stdout, _ = evaluate(capsys, "craft/get-wood", "--agent", agent_file(tmp_path, "dqn", SB3), "--out", str(out))
    assert code == 0 and "the policy protocol" in stdout  # an sb3 model has learn() but is scored as a policy
    (run,) = records.load(out)["runs"]
    assert run["status"] == "complete" and len(run["episodes"]) == 30
    assert all(e["status"] == "ok" for e in run["episodes"])  # predict's actions are accepted by the env


def test_an_sb3_model_learns_under_the_learning_protocol(tmp_path, capsys):
    out = tmp_path / "dqn-learning.json"
    agent = agent_file(tmp_path, "dqn_learning", SB3)
    argv = ["--agent", agent, "--protocol", "learning", "--budget", "1500", "--seeds", "0", "--out", str(out)]
    code, _, _ = evaluate(capsys, "craft/get-wood", *argv)
    assert code == 0
    record = records.load(out)
    (run,) = record["runs"]
    assert record["protocol"]["kind"] == "learning" and run["status"] == "complete", run.get("error")
    assert run["curve"][-1]["env_steps"] == 1500 and run["final"]["episodes"] > 0


def test_every_task_s_protocol_plays_as_many_world_seeds_as_it_says():
    from ot_bench.evaluation import Protocol
    from ot_bench.registry import resolve, task_ids

    for task in task_ids():
        world, name = resolve(task)
        protocol = world.protocol_of(name)
        assert len(protocol.seeds) == protocol.episodes == len(set(protocol.seeds)), task  # (academy: 200)
    with pytest.raises(ValueError, match="a protocol plays 1 to 1000 evaluation episodes, not 1001"):
        Protocol(episodes=1001, eval_every=1, budget=1, threshold=0.9)
