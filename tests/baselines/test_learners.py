"""Every reference learner on every world it applies to: smoke runs, checkpoints, and what each one promises."""

import tempfile

import gymnasium as gym
import numpy as np
import pytest
import torch

import ot_bench
from ot_bench import OptionPolicy, compose
from ot_bench.baselines import LEARNERS, make_learner
from ot_bench.baselines.flat import _EvaluationPolicy
from ot_bench.baselines.smdp_dqn import SMDPDQN, DQNConfig
from ot_bench.envs.football.observation import ownership_view
from ot_bench.evaluation import EVALUATION_SEEDS, PerEpisode, evaluate
from ot_bench.options import Choice, decide
from ot_bench.rollout import Chooser
from ot_bench.validation import InvalidActionError

# Tiny budgets: a few evaluations of a few episodes each.
SMOKE = {
    ("ours", "stacking/stack-2"): {"eval_every": 1_000, "eval_episodes": 2},
    ("ovi", "stacking/stack-2"): {"eval_every": 1_000, "eval_episodes": 2},
    ("her", "stacking/stack-2"): {"eval_every": 1_000, "eval_episodes": 2},
    ("ours", "football/easy"): {"eval_every": 1_000, "eval_episodes": 1, "level_steps": 1_500, "n_envs": 1},
    ("ovi", "football/easy"): {
        "eval_every": 1_000,
        "eval_episodes": 1,
        "n_envs": 1,
        "nodes": {"*-attack": {"level_steps": 500}},
    },
    ("flat-dqn", "craft/make-stick"): {"eval_every": 1_000, "eval_episodes": 3},
    ("flat-dqn", "stacking/stack-1"): {"eval_every": 1_000, "eval_episodes": 2, "arguments": {"learning_starts": 1800}},
    ("flat-dqn", "football/easy"): {"eval_every": 1_500, "eval_episodes": 1, "arguments": {"learning_starts": 200}},
    ("hac", "stacking/stack-2"): {"eval_every": 1_000, "eval_episodes": 2, "gradient_steps": 5},
}


@pytest.mark.parametrize(("name", "task"), list(SMOKE))
def test_each_learner_runs_on_each_world_it_applies_to(name, task):
    budget = 3_000 if task.startswith("football") else 2_000  # a football episode is a 3000-step game
    learner = make_learner(name, task, SMOKE[name, task], seed=0).learn(budget)
    assert learner.env_steps >= budget and learner.episodes >= 1
    assert learner.curve and set(learner.curve[0]) == set(learner.curve_columns)
    assert learner.curve[-1]["env_steps"] <= learner.env_steps
    metrics = learner.metrics()
    assert {"env_steps", "episodes", "final_success", "final_return", "solved"} <= set(metrics)


def test_a_learner_names_the_worlds_it_applies_to():
    with pytest.raises(ValueError, match="'hac' does not apply to the craft world; it learns in: stacking"):
        make_learner("hac", "craft/get-gold")
    with pytest.raises(ValueError, match="'her' does not apply to the football world; it learns in: stacking"):
        make_learner("her", "football/easy")
    with pytest.raises(ValueError, match="unknown settings"):
        make_learner("flat-dqn", "craft/get-wood", {"gama": 0.9})
    with pytest.raises(ValueError, match="unknown algorithm 'ppo'"):
        make_learner("flat-dqn", "craft/get-wood", {"algorithm": "ppo"})


def test_football_level_one_sees_ownership_only_and_composes_on_the_full_observation():
    full = gym.make("ot_bench/FootballTeam-Easy-v2")  # the task env's default observation (simple115)
    masked = gym.make("ot_bench/FootballTeam-Easy-v2", observation_type="ownership")
    for seed in (0, 1):
        obs, _ = full.reset(seed=seed)
        reference, _ = masked.reset(seed=seed)
        for _ in range(200):
            assert np.array_equal(ownership_view(obs), reference)
            obs, *_ = full.step(np.full(11, 5))
            reference, *_ = masked.step(np.full(11, 5))
    learner = make_learner("ours", "football/easy", SMOKE["ours", "football/easy"])
    assert learner.world.level_view("easy", 1) is ownership_view and learner.world.level_view("easy", 2) is None
    assert learner.world.level_env_kwargs("easy-attack", 1) == {"observation_type": "simple115"}


def test_flat_dqn_checkpoint_round_trip_and_resume(tmp_path):
    config = {"eval_every": 1_000, "eval_episodes": 3}
    learner = make_learner("flat-dqn", "craft/get-wood", config, seed=2).learn(2_000)
    learner.save(tmp_path / "checkpoint")
    loaded = LEARNERS["flat-dqn"].load(tmp_path / "checkpoint")
    assert loaded.curve == learner.curve and loaded.env_steps == 2_000 and loaded.episodes == learner.episodes
    before, after = learner.model.policy.state_dict(), loaded.model.policy.state_dict()
    assert all(torch.equal(before[key], after[key]) for key in before)
    assert np.array_equal(loaded.model.replay_buffer.observations, learner.model.replay_buffer.observations)
    obs, _ = gym.make("ot_bench/Craft-GetWood-v0", coarse=True).reset(seed=0)
    assert loaded.act(obs) == learner.act(obs)
    loaded.learn(3_000)
    assert loaded.curve[:2] == learner.curve and loaded.curve[-1]["env_steps"] == 3_000
    again = LEARNERS["flat-dqn"].load(tmp_path / "checkpoint").learn(3_000)
    assert again.curve == loaded.curve  # resuming is deterministic too


SMALL_SAC = {"learning_starts": 100, "batch_size": 32, "buffer_size": 2_000, "policy_kwargs": {"net_arch": [32, 32]}}


@pytest.mark.parametrize(
    ("task", "config", "budget"),
    [
        ("craft/get-wood", {"eval_every": 1_000, "eval_episodes": 3}, 3_000),  # DQN, its random actions among them
        ("stacking/stack-1", {"eval_every": 130, "eval_episodes": 2, "arguments": SMALL_SAC}, 390),  # SAC + HER
    ],
)
def test_flat_dqn_resumed_from_a_checkpoint_in_an_episode_gives_the_uninterrupted_run(task, config, budget, tmp_path):
    whole = make_learner("flat-dqn", task, config, seed=2).learn(budget)

    def save_at_the_second_evaluation(learner, point):  # as ot-bench train does
        if len(learner.curve) == 2:
            learner.save(tmp_path / "checkpoint")

    make_learner("flat-dqn", task, config, seed=2).learn(budget, save_at_the_second_evaluation)
    resumed = LEARNERS["flat-dqn"].load(tmp_path / "checkpoint")
    assert resumed._episode.running and resumed._episode.actions  # taken in an episode
    resumed.learn(budget)
    assert resumed.curve == whole.curve and len(whole.curve) == 3 and resumed.episodes == whole.episodes
    before, after = whole.model.policy.state_dict(), resumed.model.policy.state_dict()
    assert all(torch.equal(before[key], after[key]) for key in before)


def test_flat_dqn_leaves_nothing_in_the_temp_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # sb3's default logger makes its folder there
    learner = make_learner("flat-dqn", "craft/get-wood", {"eval_every": 500, "eval_episodes": 2}, seed=0)
    learner.learn(600).learn(1_200)  # twice: sb3 configures its logger at every learn()
    assert learner.env_steps >= 1_200 and not list(tmp_path.glob("SB3-*"))


def test_flat_dqn_is_deterministic():
    config = {"eval_every": 1_000, "eval_episodes": 3}
    runs = [make_learner("flat-dqn", "craft/get-wood", config, seed=s).learn(2_000).curve for s in (5, 5)]
    assert runs[0] == runs[1]


def test_flat_dqn_plays_one_football_player():
    learner = make_learner("flat-dqn", "football/easy", SMOKE["flat-dqn", "football/easy"])
    assert learner.env.action_space == gym.spaces.Discrete(19)
    env = gym.make("ot_bench/FootballTeam-Easy-v2", control="player")
    env.reset(seed=0)
    env.step(np.int64(5))
    with pytest.raises(InvalidActionError, match=r"the active player takes one action id in 0\.\.18"):
        env.step([1, 2])
    with pytest.raises(InvalidActionError, match="is not a valid action id"):
        env.step(19)
    with pytest.raises(ValueError, match="unknown control 'coach'; use one of team, player"):
        gym.make("ot_bench/FootballTeam-Easy-v2", control="coach")


def test_hac_resume_gives_the_uninterrupted_curve_and_values_stay_bounded(tmp_path):
    config = {"eval_every": 500, "eval_episodes": 2, "gradient_steps": 3, "horizon": 10}
    whole = make_learner("hac", "stacking/stack-1", config, seed=1).learn(1_000)
    first = make_learner("hac", "stacking/stack-1", config, seed=1).learn(500)
    first.save(tmp_path / "checkpoint")
    resumed = LEARNERS["hac"].load(tmp_path / "checkpoint")
    assert resumed.curve == first.curve
    resumed.learn(1_000)
    assert resumed.curve == whole.curve
    level = whole.levels[0]
    inputs = torch.randn(64, level.actor[0].in_features) * 10
    values = level.value(level.critic_layers, inputs, level.policy(level.actor_layers, inputs)[2])[2]
    assert (values <= 0).all() and (values >= -config["horizon"]).all()
    assert len(whole.levels) == 2 and whole.levels[1].low.shape == (3 * 2,)  # subgoals: gripper + one block


def test_hac_acts_within_the_action_space():
    learner = make_learner("hac", "stacking/stack-2", {"eval_episodes": 1})
    env = gym.make("ot_bench/Stack-2-v0")
    agent = learner.policy(env)
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        action = agent.act(obs)
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)


def test_hac_s_subgoals_are_the_env_s_subgoal_space(monkeypatch):
    learner = make_learner("hac", "stacking/stack-3", {"eval_episodes": 1})
    space = learner.env.unwrapped.subgoal_space
    assert np.array_equal(learner.subgoal_low, space.low) and np.array_equal(learner.subgoal_high, space.high)
    assert np.array_equal(learner.levels[1].low, space.low) and learner.levels[1].high[-1] == np.float32(0.575)
    from ot_bench.envs.stacking.env import StackEnv

    built = StackEnv.__init__

    def without_subgoals(self, *args, **kwargs):  # a world that does not say where its subgoals lie
        built(self, *args, **kwargs)
        del self.subgoal_space

    monkeypatch.setattr(StackEnv, "__init__", without_subgoals)
    with pytest.raises(ValueError, match="hac needs an env whose unwrapped world has subgoal_space"):
        make_learner("hac", "stacking/stack-3", {"eval_episodes": 1})


def test_hindsight_memory_keeps_each_transitions_discount():
    env = ot_bench.make("stacking/stack-1", level=2)
    config = DQNConfig(memory_size=100, batch_size=16, learn_every=10**9, learning_rate=0.0, gradient_steps=1)
    her = {"n_sampled_goal": 4, "goal_selection_strategy": "future"}
    agent = SMDPDQN(env.observation_space, env.action_space.n, config, 0, hindsight=(env, her))
    obs, _ = env.reset(seed=0)
    for step, discount in enumerate((0.5, 0.25, 0.125)):
        next_obs, reward, _, _, info = env.step(step)
        agent.observe(obs, step, reward, next_obs, False, discount, info["duration"], truncated=step == 2)
        obs = next_obs
    batch = agent.memory.sample(16)
    assert batch.discounts.shape == (16, 1)
    by_action = {int(a): float(d) for a, d in zip(batch.actions.ravel(), batch.discounts.ravel(), strict=True)}
    assert by_action == {a: d for a, d in enumerate((0.5, 0.25, 0.125)) if a in by_action}
    assert agent._inputs(batch.observations).shape == (16, agent.q[0].in_features)


def test_a_composed_option_that_cannot_start_idles_on_the_raw_env():
    raw = gym.make("ot_bench/Stack-1-v0")
    lift_first = {"stack-1": lambda obs: 0, "stack-1-place-0": lambda obs: 2}  # "lift block 0": nothing held
    agent = OptionPolicy(compose("stacking/stack-1", lift_first, raw), raw)
    obs, _ = raw.reset(seed=0)
    action = agent.act(obs)
    assert np.array_equal(action, raw.unwrapped.idle_action())


def test_football_nodes_learn_with_table_10_unless_the_user_says_otherwise():
    learner = make_learner("ours", "football/medium")
    level1, level2 = (learner.node_config(node) for _, node in learner.order)
    assert (level1["memory_size"], level1["batch_size"], level1["learn_every"]) == (6000, 2400, 3000)
    assert (level2["memory_size"], level2["batch_size"], level2["learn_every"]) == (3000, 1200, 30000)
    assert (level1["learning_rate"], level2["learning_rate"]) == (0.001, 0.01)
    # Table 9's 0.3M + 1.8M is ovi's schedule; ours' own table learns the attack 0.3M, then both in the composed game
    assert (level1["level_steps"], level2["level_steps"]) == (300_000, 300_000)
    ovi = make_learner("ovi", "football/medium")
    assert {node.task: ovi.node_config(node)["level_steps"] for _, node in ovi.order} == {
        "medium": 300_000, "medium-attack": 1_800_000,
    }  # fmt: skip
    overridden = make_learner("ours", "football/medium", {"learning_rate": 0.5})
    assert [overridden.node_config(node)["learning_rate"] for _, node in overridden.order] == [0.5, 0.5]
    shorter = make_learner("ours", "football/medium", {"nodes": {"*-attack": {"level_steps": 5}}})  # tables merge
    attack = shorter.node_config(shorter.order[1][1])
    assert attack["level_steps"] == 5 and attack["epsilon_decay"] == level2["epsilon_decay"] == 0.999


def test_a_loaded_learner_keeps_its_per_node_settings(tmp_path):
    learner = make_learner("ours", "football/medium", {"eval_every": 10**9})
    learner.save(tmp_path / "checkpoint")
    loaded = LEARNERS["ours"].load(tmp_path / "checkpoint")
    assert loaded.config == learner.config
    for (_, node), (_, same) in zip(learner.order, loaded.order, strict=True):
        assert loaded.node_config(same) == learner.node_config(node)


def test_the_curve_records_training_success_and_promotion_follows_the_chosen_measure():
    config = {"eval_every": 1_000, "eval_episodes": 3, "promote_on": "training", "promote_at": 0.0}
    learner = make_learner("ours", "craft/make-stick", config, seed=0).learn(50_000)
    assert len(learner.learned) == 2 and all(0 <= point["train_success"] <= 1 for point in learner.curve)
    assert learner.curve[-1]["composed_success"] is not None  # both levels promoted at once: the composed agent scored
    with pytest.raises(ValueError, match="unknown promote_on 'luck'; valid: evaluation, training"):
        make_learner("ours", "craft/make-stick", {"promote_on": "luck"})


def test_bottom_up_composes_placements_that_are_no_tasks_of_their_own():
    config = {"eval_every": 500, "eval_episodes": 1, "promote_at": 0.0}  # every level promoted at once
    learner = make_learner("ovi", "stacking/stack-2", config, seed=0).learn(3_000)
    assert learner.learned == ["stack-2-place-0", "stack-2-place-1", "stack-2"]
    assert learner.curve[-1]["composed_success"] is not None


def test_level_policies_act_greedily_or_as_the_protocol_evaluates():
    learner = make_learner("ours", "craft/make-stick", {"eval_every": 500, "eval_episodes": 2, "eval_epsilon": 1.0})
    learner.learn(1_000)
    env = gym.make(learner.world.env_id("make-stick"), **learner.config["env"])
    observation, _ = env.reset(seed=0)
    greedy, evaluated = learner.level_policies(env), learner.level_policies(env, rng=np.random.default_rng(0))
    assert set(greedy) == set(evaluated) == set(learner.agents) >= {"make-stick"}

    def ask(policy):  # as a learned option asks its policy
        return decide([Choice(policy, observation, env.unwrapped)])[0]

    assert len({ask(greedy["make-stick"]) for _ in range(30)}) == 1
    assert len({ask(evaluated["make-stick"]) for _ in range(30)}) > 1  # epsilon 1: any allowed action


def test_flat_dqn_s_evaluations_played_at_once_score_as_played_one_by_one():
    config = {"eval_every": 500, "eval_episodes": 4, "eval_epsilon": 0.5}
    learner = make_learner("flat-dqn", "craft/get-wood", config, seed=0).learn(1_000)
    seeds = EVALUATION_SEEDS[:16]

    def evaluated(episode, env):
        return Chooser(_EvaluationPolicy(learner, 0.5, learner._episode_rng(episode.number)), env)

    at_once = evaluate(PerEpisode(evaluated), [learner._make_env() for _ in seeds], seeds)
    one_by_one = evaluate(PerEpisode(evaluated), [learner._make_env()], seeds)
    assert at_once == one_by_one and 0 < at_once.success_rate < 1  # some random walks find wood, some do not
