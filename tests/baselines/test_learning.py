"""Long learning checks (``pytest -m learning``, minutes each): the reference learners learn, with their defaults."""

import pytest

from ot_bench.baselines import make_learner

pytestmark = pytest.mark.learning


def test_ours_solves_make_stick_top_down():
    learner = make_learner("ours", "craft/make-stick", seed=0).learn(200_000)
    assert learner.learned == ["make-stick", "get-wood"]
    assert learner.solved, learner.curve[-1]  # the composed agent, primitives only, at 0.9


def test_ours_learns_both_levels_of_stack_2():
    learner = make_learner("ours", "stacking/stack-2", seed=0).learn(300_000)
    assert len(learner.learned) == 3, learner.curve[-1]
    assert learner.metrics()["final_success"] >= 0.7


def test_flat_dqn_learns_get_wood():
    learner = make_learner("flat-dqn", "craft/get-wood", {"eval_every": 25_000}, seed=0).learn(100_000)
    successes = [point["success"] for point in learner.curve]
    assert successes[-1] >= 0.5 and successes[-1] > successes[0], successes
