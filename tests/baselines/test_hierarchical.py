"""The hierarchical learners' machinery: SMDP discounting, determinism, save/load and resume."""

import copy

import numpy as np
import pytest
import torch
from gymnasium import spaces

import ot_bench
from ot_bench.baselines import LEARNERS, make_learner
from ot_bench.baselines.hierarchical import COMPOSED, CallStates
from ot_bench.baselines.smdp_dqn import SMDPDQN, DQNConfig
from ot_bench.envs.craft.env import CraftEnv
from ot_bench.evaluation import EVALUATION_SEEDS, PerEpisode, evaluate
from ot_bench.options import LearnedOption

CRAFT_HIERARCHICAL = ["ours", "ovi"]  # her needs a goal-conditioned world
FAST = {"eval_every": 1_000, "eval_episodes": 5, "gradient_steps": 2, "learn_every": 50, "memory_size": 2_000}


def test_learning_order_is_top_down_for_ours_and_bottom_up_for_ovi():
    ours = make_learner("ours", "craft/get-gold", FAST)
    ovi = make_learner("ovi", "craft/get-gold", FAST)
    assert [node.task for _, node in ours.order] == ["get-gold", "make-bridge", "get-iron", "get-wood"]
    assert [node.task for _, node in ovi.order] == ["get-iron", "get-wood", "make-bridge", "get-gold"]
    with pytest.raises(ValueError, match="valid learners: ours, ovi, flat-dqn, hac, her"):
        make_learner("sarsa", "craft/get-gold")
    with pytest.raises(ValueError, match="unknown settings"):
        make_learner("ours", "craft/get-gold", {"learning_rat": 0.1})


def test_the_update_target_uses_each_transitions_discount():
    space = ot_bench.make("craft/make-stick", level=1).observation_space
    config = DQNConfig(memory_size=4, batch_size=4, learn_every=10**9, learning_rate=0.0, gradient_steps=1)
    agent = SMDPDQN(space, 6, config, seed=0)
    obs = np.zeros(space.shape, dtype=np.float32)
    agent.observe(obs, 0, 1.0, obs, False, 0.5, 40)
    _, _, rewards, next_observations, dones, discounts, _ = agent.memory.sample(1, agent.rng)
    assert float(discounts) == 0.5 and float(rewards) == 1.0 and agent.steps_since_learning == 40
    with torch.no_grad():
        best = agent.q(next_observations).max()
    expected = 1.0 + 0.5 * best  # r + discount * max Q(s')
    assert float(rewards + discounts * (1 - dones) * best) == pytest.approx(float(expected))


def test_the_written_out_update_is_autograd_s_huber_step_and_torch_s_adam():
    space = spaces.Box(0.0, 5.0, (40,), np.float32)
    config = DQNConfig(memory_size=64, batch_size=16, learn_every=10**9, learning_rate=0.01, hidden=8)
    agent = SMDPDQN(space, 5, config, seed=0)
    rng = np.random.default_rng(1)
    for _ in range(64):  # counts, terminal states, discounts and masks of every kind
        action, reward, terminated = int(rng.integers(5)), float(rng.normal()), bool(rng.random() < 0.3)
        agent.observe(space.sample(), action, reward, space.sample(), terminated, float(rng.random()), 1,
                      next_mask=rng.random(5) < 0.6)  # fmt: skip
    reference, target = (copy.deepcopy(network) for network in (agent.q, agent.target))
    reference.requires_grad_(True)
    adam = torch.optim.Adam(reference.parameters(), lr=0.01)
    errors = []
    for _ in range(5):
        batch = agent.memory.sample(16, rng)
        observations, actions, rewards, next_observations, dones, discounts, allowed = batch
        with torch.no_grad():
            pick = reference(next_observations).masked_fill(~allowed, -torch.inf).argmax(dim=1, keepdim=True)
            goal = rewards + discounts * (1.0 - dones) * target(next_observations).gather(1, pick)
        values = reference(observations).gather(1, actions)
        errors.append((values - goal).detach().abs())
        loss = torch.nn.functional.smooth_l1_loss(values, goal)
        adam.zero_grad()
        loss.backward()
        adam.step()
        agent.step(batch)
    errors = torch.cat(errors)
    assert (errors > 1).any() and (errors < 1).any()  # both sides of the Huber loss's kink were learned from
    for ours, theirs in zip(agent.q.parameters(), reference.parameters(), strict=True):
        torch.testing.assert_close(ours, theirs.detach(), rtol=1e-5, atol=1e-6)
    assert agent.optimizer.steps == 5


@pytest.mark.parametrize("name", CRAFT_HIERARCHICAL)
def test_same_seed_and_config_give_the_same_curve(name):
    a = make_learner(name, "craft/make-stick", FAST, seed=3).learn(3_000)
    b = make_learner(name, "craft/make-stick", FAST, seed=3).learn(3_000)
    c = make_learner(name, "craft/make-stick", FAST, seed=4).learn(3_000)
    assert a.curve == b.curve and len(a.curve) >= 2
    assert a.curve != c.curve


@pytest.mark.parametrize("name", CRAFT_HIERARCHICAL)
def test_save_load_and_resume_give_the_uninterrupted_curve(name, tmp_path):
    def checkpoint_at_the_first_evaluation(learner, point):  # where `ot-bench train` checkpoints: at evaluations
        if len(learner.curve) == 1:
            learner.save(tmp_path / "checkpoint")

    whole = make_learner(name, "craft/make-stick", FAST, seed=1).learn(4_000, checkpoint_at_the_first_evaluation)
    resumed = LEARNERS[name].load(tmp_path / "checkpoint")
    assert resumed.curve == whole.curve[:1] and resumed.env_steps == whole.curve[0]["env_steps"]
    resumed.learn(4_000)
    assert resumed.curve == whole.curve and len(whole.curve) >= 3
    obs = resumed._make_env("make-stick").reset(seed=0)[0]
    for task, agent in whole.agents.items():
        assert resumed.agents[task].greedy(obs) == agent.greedy(obs)


def test_loading_refuses_another_learners_checkpoint(tmp_path):
    make_learner("ours", "craft/get-wood", FAST).learn(1_000).save(tmp_path / "run")
    with pytest.raises(ValueError, match="holds a 'ours' learner"):
        LEARNERS["ovi"].load(tmp_path / "run")


def test_once_every_level_is_learned_the_levels_keep_learning_in_turn_and_resume_exactly(tmp_path):
    config = {**FAST, "level_steps": 1_000, "promote_at": 1.01, "refine_in": "levels"}  # 1000 steps each; never solved
    whole = make_learner("ours", "craft/make-stick", config, seed=2).learn(6_000)
    tasks = [point["task"] for point in whole.curve]
    assert whole.learned == ["make-stick", "get-wood"] and not whole.solved
    assert {"make-stick", "get-wood"} <= set(tasks[tasks.index("get-wood") + 1 :])  # both refined afterwards
    first = make_learner("ours", "craft/make-stick", config, seed=2).learn(4_000)
    first.save(tmp_path / "checkpoint")
    assert LEARNERS["ours"].load(tmp_path / "checkpoint").learn(6_000).curve == whole.curve


@pytest.mark.parametrize("name", CRAFT_HIERARCHICAL)
def test_evaluations_played_at_once_score_as_played_one_by_one(name):
    config = {**FAST, "eval_epsilon": 0.3, "promote_at": 0.0, "refine": False}  # every level learned at once
    learner = make_learner(name, "craft/make-stick", config, seed=2).learn(3_000)
    seeds = EVALUATION_SEEDS[:12]

    def composed(episode, env):
        return learner.policy(env, rng=learner._episode_rng(episode.number))

    one_env = [learner._make_env("make-stick")]
    many_envs = [learner._make_env("make-stick") for _ in seeds]
    at_once = evaluate(PerEpisode(composed), many_envs, seeds)
    one_by_one = evaluate(PerEpisode(composed), one_env, seeds)
    assert at_once == one_by_one and at_once.mean_steps > 0


def test_a_level_is_promoted_at_its_own_threshold():
    config = {**FAST, "promote_at": 1.01, "refine": False, "nodes": {"make-stick": {"promote_at": 0.0}}}
    learner = make_learner("ours", "craft/make-stick", config, seed=0).learn(2_500)
    assert learner.learned[:1] == ["make-stick"]  # promoted at its first evaluation, by its own 0.0
    assert {point["task"] for point in learner.curve} - {"make-stick"}  # then the next level learned
    assert len(learner.learned) == 1  # which never reaches the top level's 1.01


def test_n_envs_keeps_the_replay_ratio_and_counts_every_world_s_steps():
    config = {**FAST, "learn_every": 4, "gradient_steps": 1, "eval_every": 10**9}
    for n_envs in (1, 4):
        learner = make_learner("ours", "craft/make-stick", {**config, "n_envs": n_envs}, seed=0).learn(2_000)
        agent = learner.agents["make-stick"]
        updates = agent.optimizer.steps
        assert agent.steps == learner.env_steps >= 2_000
        assert int(updates) == pytest.approx(learner.env_steps / 4, abs=2)  # one update per 4 steps, all envs counted
    with pytest.raises(ValueError, match="n_envs must be a whole number of envs, at least 1; got 0"):
        make_learner("ours", "craft/make-stick", {"n_envs": 0})


def test_refining_with_children_puts_the_learned_levels_in_their_templates_place():
    config = {**FAST, "level_steps": 600, "promote_at": 0.99, "refine_in": "levels", "refine_with_children": True}
    learner = make_learner("ours", "craft/make-stick", config, seed=0).learn(6_000)
    (level, top), _ = learner.order
    assert learner.learned == ["make-stick", "get-wood"] and f"train{COMPOSED}/make-stick" in learner._envs
    slot = top.subtasks.index("get-wood")
    with_children, with_templates = (
        learner._node_envs(level, top, purpose, 1)[0] for purpose in (f"train{COMPOSED}", "train")
    )
    assert isinstance(with_children.options[slot], LearnedOption)
    assert not isinstance(with_templates.options[slot], LearnedOption)
    info = {"duration": 7, "discount": 0.5}  # a child's option ran 7 steps; the template's d would say 0.5
    gamma = learner.config["primitive_gamma"]
    assert learner._discount(top, False, info, "exact") == pytest.approx(gamma**7)
    assert learner._discount(top, False, info, "duration") == pytest.approx(top.gamma**7)  # the template's gamma
    assert top.gamma != gamma and learner._discount(top, False, info) == 0.5
    with pytest.raises(ValueError, match="unknown children_discount 'none'; valid: exact, duration, template"):
        make_learner("ours", "craft/make-stick", {"children_discount": "none"})


def test_call_states_keep_the_latest_states_and_restore_from_a_checkpoint():
    calls = CallStates(capacity=3)
    for value in range(5):
        calls.add({"cells": np.full(4, value, dtype=np.uint8), "agent": np.array([value, 0])})
    assert len(calls) == 3 and sorted(calls.arrays["cells"][:, 0]) == [2, 3, 4]  # the oldest two gave way
    drawn = calls.sample(np.random.default_rng(0))
    drawn["cells"][:] = 99  # a copy: an episode cannot change the ring
    assert 99 not in calls.arrays["cells"]
    again = CallStates(capacity=3)
    again.load_state_dict(calls.state_dict())
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    for _ in range(5):
        drawn_a, drawn_b = calls.sample(rng_a), again.sample(rng_b)
        assert all(np.array_equal(drawn_a[key], drawn_b[key]) for key in drawn_a)
    with pytest.raises(ValueError, match="call_states must be a whole number of states, at least 1; got 0"):
        CallStates(0)


def test_a_level_learns_from_the_states_in_which_its_parent_called_it(monkeypatch):
    config = {**FAST, "level_steps": 1_000, "promote_at": 1.01, "refine": False, "call_starts": 1.0}
    restored = []
    reset = CraftEnv.reset

    def spied(self, *, seed=None, options=None):
        if options and "state" in options:
            restored.append((self.task_name, options["state"]))
        return reset(self, seed=seed, options=options)

    monkeypatch.setattr(CraftEnv, "reset", spied)
    learner = make_learner("ours", "craft/make-stick", config, seed=0).learn(2_000)
    calls = learner.call_states["get-wood"]
    assert "make-stick" not in learner.call_states  # the root has no parent
    assert len(calls) > 0  # the top level's training episodes called get wood
    tasks = {task for task, _ in restored}
    assert tasks == {"get-wood"}  # only the child starts from its parent's states
    assert len(restored) == learner.agents["get-wood"].episodes > 0  # call_starts 1: every one of them
    # Each starts as its parent's world was at a call: one of the kept states, grid, agent and inventory.
    kept = {tuple(np.concatenate([a[row] for a in calls.arrays.values()])) for row in range(len(calls))}
    assert all(tuple(np.concatenate(list(state.values()))) in kept for _, state in restored)
    # The child's world then plays from there, with its own step budget.
    env = learner._make_env("get-wood")
    env.reset(seed=5, options={"state": restored[0][1]})
    assert env.unwrapped.elapsed_steps == 0
    assert np.array_equal(env.unwrapped.snapshot()["inventory"], restored[0][1]["inventory"])
    # Only a successful episode's calls are kept: a failed one, exploring, may call anywhere.
    world, ring_before = env.unwrapped, (len(calls), calls.next)
    learner._called("get-wood", world)
    learner._episode_called(world, success=False)
    assert (len(calls), calls.next) == ring_before
    learner._called("get-wood", world)
    learner._episode_called(world, success=True)
    assert np.array_equal(calls.arrays["cells"][(calls.next - 1) % calls.capacity], world.snapshot()["cells"])
    none = make_learner("ours", "craft/make-stick", {**config, "call_starts": 0.0}, seed=0)
    assert none.call_states == {}
    assert make_learner("ovi", "craft/make-stick", config).call_states == {}  # bottom-up: each level from its reset
    with pytest.raises(ValueError, match="call_starts must be a share of episodes from 0 to 1; got 2"):
        make_learner("ours", "craft/make-stick", {"call_starts": 2})


def test_a_run_with_call_starts_resumes_exactly(tmp_path):
    config = {**FAST, "level_steps": 1_000, "promote_at": 1.01, "call_starts": 0.5}
    whole = make_learner("ours", "craft/make-stick", config, seed=2).learn(4_000)
    assert len(whole.call_states["get-wood"]) > 0
    first = make_learner("ours", "craft/make-stick", config, seed=2).learn(2_000)
    first.save(tmp_path / "checkpoint")
    assert LEARNERS["ours"].load(tmp_path / "checkpoint").learn(4_000).curve == whole.curve


def test_refining_in_the_composed_agent_gives_each_level_the_transitions_of_its_own_choices(monkeypatch):
    config = {**FAST, "level_steps": 600, "promote_at": 1.01, "refine": False, "refine_in": "composed",
              "children_discount": "duration"}  # fmt: skip
    learner = make_learner("ours", "craft/make-stick", config, seed=0).learn(3_000)
    assert learner.learned == ["make-stick", "get-wood"]  # each level learned; from here on, they refine
    learner.config["refine"] = True
    seen = {task: [] for task in learner.agents}
    for task, agent in learner.agents.items():
        monkeypatch.setattr(agent, "observe", lambda *args, task=task, observe=agent.observe: (
            seen[task].append(args), observe(*args)))  # fmt: skip
    start, episodes = learner.env_steps, learner.episodes
    learner.learn(start + 1_500)
    assert learner.curve[-1]["task"] == "make-stick" and learner.curve[-1]["composed_success"] is not None
    top, wood = seen["make-stick"], seen["get-wood"]
    (_, node), _ = learner.order
    calls = node.subtasks.index("get-wood")
    # Every step of the composed agent's episodes lies in one of the top level's transitions; each of its calls
    # of get wood lasted as long as get wood's own transitions in it, and is discounted over that duration.
    assert sum(t[6] for t in top) == learner.env_steps - start and learner.episodes > episodes
    assert sum(t[6] for t in top if t[1] == calls) == sum(t[6] for t in wood) > 0
    gamma = learner.config["primitive_gamma"]
    for _, action, _, _, _, discount, duration, _, _ in top:
        assert discount == pytest.approx(node.gamma**duration if action == calls else gamma)
    # Get wood learned from its own choices: primitives, rewarded by its own task's goal (wood gained).
    assert all(t[6] == 1 and t[5] == gamma and t[2] == float(t[4]) for t in wood)
    assert any(t[4] for t in wood)
    with pytest.raises(ValueError, match="unknown refine_in 'both'; valid: levels, composed"):
        make_learner("ours", "craft/make-stick", {"refine_in": "both"})


def test_refining_in_the_composed_agent_is_deterministic_and_resumes_exactly(tmp_path):
    config = {**FAST, "level_steps": 600, "promote_at": 1.01, "refine_in": "composed"}

    def checkpoint_once_refining(learner, point):  # at an evaluation of the composed refinement
        if point["env_steps"] > 2_500 and not (tmp_path / "checkpoint").exists():
            learner.save(tmp_path / "checkpoint")

    whole = make_learner("ours", "craft/make-stick", config, seed=3).learn(5_000, checkpoint_once_refining)
    again = make_learner("ours", "craft/make-stick", config, seed=3).learn(5_000)
    assert whole.curve == again.curve and whole.curve[-1]["composed_success"] is not None
    resumed = LEARNERS["ours"].load(tmp_path / "checkpoint")
    assert len(resumed.curve) < len(whole.curve)
    assert resumed.learn(5_000).curve == whole.curve


@pytest.mark.parametrize("name", CRAFT_HIERARCHICAL)
def test_the_budget_s_end_scores_the_composed_agent_though_a_level_is_short_of_its_steps(name):
    # football's shape: the last level's level_steps cannot be spent within what the budget leaves it
    config = {**FAST, "level_steps": 2_000, "promote_at": 1.01, "refine": False}
    learner = make_learner(name, "craft/make-stick", config, seed=0).learn(3_000)
    metrics = learner.metrics()
    assert metrics["levels_learned"] == 1 < metrics["levels"] == 2
    assert metrics["final_success"] is not None and metrics["final_return"] is not None
    assert learner.curve[-1]["env_steps"] >= 3_000  # the last point is at the budget's end
    assert all(point["composed_success"] is None for point in learner.curve[:-1])
    longer = make_learner(name, "craft/make-stick", config, seed=0).learn(5_000)
    assert learner.learn(5_000).curve == longer.curve  # given a larger budget, the old budget's end leaves no trace


def test_an_attack_inside_the_game_is_paid_the_goals_it_scores_not_the_loss_of_the_ball(monkeypatch):
    # Football's attack ends when the ball is lost (a goal hands it over too): its env pays the goals, not the end.
    config = {"level_steps": 3_000, "nodes": {"*-attack": {"level_steps": 3_000}}, "eval_every": 3_000,
              "eval_episodes": 1, "refine_in": "composed", "promote_at": 99.0, "n_envs": 2}  # fmt: skip
    learner = make_learner("ours", "football/easy", config, seed=0).learn(9_500)
    assert learner.learned == ["easy", "easy-attack"]
    attack, seen = learner.agents["easy-attack"], []
    monkeypatch.setattr(attack, "observe", lambda *args, observe=attack.observe: (seen.append(args), observe(*args)))
    learner.learn(learner.env_steps + 3_000)  # the composed game: both levels learn from their own choices there
    rewards = [(reward, terminated) for _, _, reward, _, terminated, *_ in seen]
    assert {reward for reward, _ in rewards} <= {0.0, 1.0}
    assert (0.0, True) in rewards  # the ball lost without a goal: nothing paid
    assert any(reward == 1.0 for reward, _ in rewards)  # a goal scored
