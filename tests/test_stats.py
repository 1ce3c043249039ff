"""The leaderboard's statistics: rliable's IQM and stratified bootstrap, the difference CI, Welch's test."""

import numpy as np
import pytest

from ot_bench.stats import bootstrap_difference_ci, iqm, stratified_bootstrap_ci, welch_worse


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm([0, 1, 2, 3, 4, 5, 6, 100]) == pytest.approx(3.5)  # 0, 1 and 6, 100 trimmed
    assert iqm([1, 2, 3, 4, 1000]) == pytest.approx(3.0)


def test_the_bootstrap_interval_brackets_the_figure_and_is_reproducible():
    scores = [0.9, 0.8, 0.95, 0.7, 1.0]
    figure, low, high = stratified_bootstrap_ci([scores])
    assert low <= figure <= high and high - low > 0
    assert stratified_bootstrap_ci([scores]) == (figure, low, high)
    assert stratified_bootstrap_ci([[1.0, 1.0, 1.0]]) == (1.0, 1.0, 1.0)


def test_strata_resample_within_themselves():
    # one task always 0, the other always 1: every resample keeps half of each, so the mean cannot move
    assert stratified_bootstrap_ci([[0.0] * 4, [1.0] * 4], statistic=lambda x, axis=None: np.mean(x, axis=axis)) == (
        0.5, 0.5, 0.5,
    )  # fmt: skip


def test_curves_give_an_interval_at_every_point():
    curves = np.random.default_rng(1).uniform(size=(7, 5))
    centre, low, high = stratified_bootstrap_ci([curves])
    for point in range(curves.shape[1]):
        assert (centre[point], low[point], high[point]) == pytest.approx(stratified_bootstrap_ci([curves[:, point]]))


def test_the_difference_interval_and_welchs_test_see_a_drop():
    difference, low, high = bootstrap_difference_ci([0.1, 0.2, 0.15], [0.8, 0.9, 0.85])
    assert difference == pytest.approx(-0.7) and low <= difference <= high < 0
    assert welch_worse([0.1, 0.2, 0.15], [0.8, 0.9, 0.85], tolerance=0.1) < 0.05
    assert welch_worse([0.8, 0.9, 0.85], [0.8, 0.9, 0.85], tolerance=0.1) > 0.5
    with pytest.raises(ValueError, match="at least two runs on each side"):
        welch_worse([0.1], [0.8, 0.9], tolerance=0.1)
