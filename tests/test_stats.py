"""The leaderboard's statistics: rliable's IQM and stratified bootstrap, its aggregate metrics across tasks
(checked by hand and against scipy's Mann-Whitney U and bootstrap), the difference CI, Welch's test."""

import numpy as np
import pytest
from scipy import stats

from ot_bench.stats import (
    aggregate_iqm,
    aggregate_mean,
    aggregate_median,
    bootstrap_ci,
    bootstrap_difference_ci,
    iqm,
    optimality_gap,
    probability_of_improvement,
    score_distribution,
    stratified_bootstrap_ci,
    welch_worse,
)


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


# -- rliable's aggregate metrics, against hand-worked cases and scipy ---------------------------------------


def tasks_of(*columns):
    return [np.asarray(column, dtype=float) for column in columns]


def test_aggregate_metrics_of_a_small_case_worked_by_hand():
    # two tasks of four runs: pooled, 0.0 0.2 0.4 0.6 0.8 1.0 1.2 3.0
    scores = tasks_of([0.6, 0.0, 0.4, 0.2], [3.0, 0.8, 1.2, 1.0])
    assert aggregate_iqm(scores) == pytest.approx((0.4 + 0.6 + 0.8 + 1.0) / 4)  # 2 of 8 trimmed off each end
    assert aggregate_mean(scores) == pytest.approx((0.3 + 1.5) / 2)
    assert aggregate_median(tasks_of([0.0], [1.0], [0.2, 0.2, 0.8])) == pytest.approx(0.4)  # task means 0, 1, 0.4
    # shortfalls below 1: 1, 0.8, 0.6, 0.4, 0.2, 0, 0, 0 (above 1 counts 0)
    assert optimality_gap(scores) == pytest.approx(3.0 / 8)
    assert optimality_gap(scores, gamma=0.5) == pytest.approx((0.5 + 0.3 + 0.1) / 8)
    profile = score_distribution(scores, np.array([-1.0, 0.0, 0.5, 1.0, 3.0]))
    assert profile == pytest.approx([1.0, 7 / 8, 5 / 8, 2 / 8, 0.0])  # strictly above tau


def test_the_probability_of_improvement_is_mann_whitneys_u_over_n_m_averaged_over_tasks():
    x = tasks_of([1, 2, 2], [0.5, 0.5])
    y = tasks_of([2, 0], [0.5, 0.2, 0.9])
    # task 1: pairs (1,2) 0, (1,0) 1, (2,2) 1/2 twice, (2,0) 1 twice: 4 of 6; task 2: each 0.5 ties one, beats one
    assert probability_of_improvement(x, y) == pytest.approx((4 / 6 + 3 / 6) / 2)
    rng = np.random.default_rng(7)
    x = [rng.integers(0, 4, size=n).astype(float) for n in (5, 3, 6)]  # small integers: many ties
    y = [rng.integers(0, 4, size=n).astype(float) for n in (4, 5, 6)]
    expected = np.mean([stats.mannwhitneyu(a, b).statistic / (len(a) * len(b)) for a, b in zip(x, y, strict=True)])
    assert probability_of_improvement(x, y) == pytest.approx(expected)
    assert probability_of_improvement(x, y) + probability_of_improvement(y, x) == pytest.approx(1.0)


def scipy_interval(samples, statistic, reps):
    result = stats.bootstrap(samples, statistic, n_resamples=reps, method="percentile", vectorized=True,
                             random_state=np.random.default_rng(12))  # fmt: skip
    return result.confidence_interval.low, result.confidence_interval.high


def test_stratified_bootstrap_intervals_match_scipys_bootstrap_of_independent_samples():
    # scipy's bootstrap of several samples resamples each within itself: rliable's strata, one per task.  Tasks
    # far apart, so that resampling the runs pooled (not within each task) would widen every interval ~5 times
    rng = np.random.default_rng(5)
    scores = [rng.uniform(0, 0.3, size=6), rng.uniform(0.9, 1.3, size=5), rng.uniform(0.4, 0.6, size=3)]
    reps = 20_000
    for ours, pooled in (
        (aggregate_iqm, lambda *t, axis: iqm(np.concatenate(t, axis=axis), axis=axis)),
        (aggregate_mean, lambda *t, axis: np.mean([np.mean(s, axis=axis) for s in t], axis=0)),
        (optimality_gap, lambda *t, axis: np.mean(np.maximum(1 - np.concatenate(t, axis=axis), 0), axis=axis)),
    ):
        figure, low, high = bootstrap_ci([scores], ours, reps)
        assert figure == pytest.approx(float(pooled(*scores, axis=0)))
        assert (low, high) == pytest.approx(scipy_interval(scores, pooled, reps), abs=0.01)  # Monte-Carlo error


def test_the_probability_of_improvements_interval_matches_scipys_bootstrap():
    rng = np.random.default_rng(6)
    x = [rng.uniform(0.2, 1.0, size=5), rng.uniform(0.0, 0.8, size=5)]
    y = [rng.uniform(0.0, 0.9, size=4), rng.uniform(0.0, 0.7, size=6)]

    def by_mann_whitney(x1, x2, y1, y2, axis):
        pairs = ((x1, y1), (x2, y2))
        return np.mean([stats.mannwhitneyu(a, b, axis=axis).statistic / (a.shape[axis] * b.shape[axis])
                        for a, b in pairs], axis=0)  # fmt: skip

    reps = 20_000
    figure, low, high = bootstrap_ci([x, y], probability_of_improvement, reps)
    assert figure == pytest.approx(float(by_mann_whitney(*x, *y, axis=0)))
    assert (low, high) == pytest.approx(scipy_interval((*x, *y), by_mann_whitney, reps), abs=0.015)


def test_bootstraps_are_seeded_and_an_empty_task_is_refused():
    scores = tasks_of([0.1, 0.5, 0.9], [0.2, 0.3])
    assert bootstrap_ci([scores], aggregate_iqm) == bootstrap_ci([scores], aggregate_iqm)
    with pytest.raises(ValueError, match="every stratum needs at least one score"):
        bootstrap_ci([tasks_of([0.1], [])], aggregate_iqm)


def test_the_aggregates_agree_with_rliable_where_it_imports():
    try:  # rliable 1.2.0 needs arch < 8, which fails to import with pandas 3 (a TypeError, not an ImportError)
        from rliable import library, metrics
    except Exception as error:
        pytest.skip(f"rliable does not import here: {type(error).__name__}: {error}")
    rng = np.random.default_rng(8)
    matrix = np.round(rng.uniform(-0.1, 1.2, size=(5, 3)), 1)  # rliable's runs x tasks, with ties
    other = np.round(rng.uniform(0, 1, size=(4, 3)), 1)
    tasks, other_tasks = list(matrix.T), list(other.T)
    assert aggregate_iqm(tasks) == pytest.approx(metrics.aggregate_iqm(matrix))
    assert aggregate_mean(tasks) == pytest.approx(metrics.aggregate_mean(matrix))
    assert aggregate_median(tasks) == pytest.approx(metrics.aggregate_median(matrix))
    assert optimality_gap(tasks) == pytest.approx(metrics.aggregate_optimality_gap(matrix))
    assert probability_of_improvement(tasks, other_tasks) == pytest.approx(
        metrics.probability_of_improvement(matrix, other)
    )
    taus = np.linspace(-0.2, 1.3, 16)
    profiles, _ = library.create_performance_profile({"x": matrix}, taus, reps=10)
    assert score_distribution(tasks, taus) == pytest.approx(profiles["x"])
    np.random.seed(0)  # rliable's resampling draws from numpy's global generator
    reps, smooth = 20_000, rng.uniform(0, 0.3, size=(6, 3)) + np.array([0.0, 0.5, 1.0])  # tasks apart, no ties
    _, intervals = library.get_interval_estimates(
        {"x": smooth}, lambda m: np.array([metrics.aggregate_iqm(m)]), reps=reps
    )
    _, low, high = bootstrap_ci([list(smooth.T)], aggregate_iqm, reps)
    assert (low, high) == pytest.approx(tuple(intervals["x"][:, 0]), abs=0.01)
