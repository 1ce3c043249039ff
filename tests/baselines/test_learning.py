"""Long learning checks (``pytest -m learning``): the SMDP DQN learns a Craft task."""

import pytest

from ot_bench.baselines import make_learner

pytestmark = pytest.mark.learning


def test_ours_learns_get_wood_within_100k_steps():
    learner = make_learner("ours", "craft/get-wood", {"eval_every": 20_000}, seed=0).learn(100_000)
    successes = [point["success"] for point in learner.curve]
    assert successes[-1] >= 0.5 and successes[-1] > successes[0], successes
