"""The statistics of the leaderboard and the regression check: rliable's interquartile mean and stratified
bootstrap confidence intervals (Agarwal et al. 2021), a bootstrap interval on a difference, Welch's t-test.

Bootstraps draw from a generator with a fixed seed, so a table or a CI verdict is the same every time it is
computed from the same runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy import stats

Statistic = Callable[..., np.ndarray]  # (samples, axis) -> the statistic along axis
BOOTSTRAP_SEED = 0


def iqm(scores: Sequence[float] | np.ndarray, axis: int | None = None) -> np.ndarray:
    """The interquartile mean: the mean of the middle 50% of the scores (25% trimmed off each end)."""
    return stats.trim_mean(np.asarray(scores, dtype=float), 0.25, axis=axis)


def mean(scores: Sequence[float] | np.ndarray, axis: int | None = None) -> np.ndarray:
    return np.mean(np.asarray(scores, dtype=float), axis=axis)


def _resample(strata: Sequence[np.ndarray], reps: int, rng: np.random.Generator) -> np.ndarray:
    """``reps`` bootstrap samples (axis 0), each drawing every stratum's runs (its axis 0) with replacement
    within the stratum."""
    draws = [s[rng.integers(0, len(s), size=(reps, len(s)))] for s in strata]
    return np.concatenate(draws, axis=1)


def stratified_bootstrap_ci(
    strata: Sequence[Sequence[float] | np.ndarray], statistic: Statistic = iqm, reps: int = 2000,
    confidence: float = 0.95,
) -> tuple[Any, Any, Any]:  # fmt: skip
    """The statistic of all runs and its percentile confidence interval, resampling runs within each stratum
    (rliable: one stratum per task; one task's runs are one stratum).  A stratum is a vector of scores, or an
    array of runs x points (curves): then each figure is an array over the points."""
    arrays = [np.asarray(s, dtype=float) for s in strata]
    if any(len(a) == 0 for a in arrays):
        raise ValueError("every stratum needs at least one score")
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    samples = statistic(_resample(arrays, reps, rng), axis=1)
    low, high = np.percentile(samples, [50 * (1 - confidence), 50 * (1 + confidence)], axis=0)
    centre = statistic(np.concatenate(arrays), axis=0)
    if np.ndim(centre) == 0:
        return float(centre), float(low), float(high)
    return centre, low, high


def bootstrap_difference_ci(
    new: Sequence[float], reference: Sequence[float], statistic: Statistic = mean, reps: int = 5000,
    confidence: float = 0.95,
) -> tuple[float, float, float]:  # fmt: skip
    """``statistic(new) - statistic(reference)`` and its percentile bootstrap interval (each side resampled
    on its own)."""
    a, b = np.asarray(new, dtype=float), np.asarray(reference, dtype=float)
    if len(a) == 0 or len(b) == 0:
        raise ValueError("both sides need at least one score")
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    differences = statistic(_resample([a], reps, rng), axis=1) - statistic(_resample([b], reps, rng), axis=1)
    low, high = np.percentile(differences, [50 * (1 - confidence), 50 * (1 + confidence)])
    return float(statistic(a) - statistic(b)), float(low), float(high)


def welch_worse(new: Sequence[float], reference: Sequence[float], tolerance: float) -> float:
    """The one-sided p-value of Welch's t-test that ``new``'s mean is below ``reference``'s by more than
    ``tolerance`` (small: a regression).  Needs two scores a side; equal constant sides give 1 or 0."""
    a, b = np.asarray(new, dtype=float) + tolerance, np.asarray(reference, dtype=float)
    if len(a) < 2 or len(b) < 2:
        raise ValueError("Welch's t-test needs at least two runs on each side")
    if np.ptp(a) == 0 and np.ptp(b) == 0:  # no variance: the t statistic is undefined, the answer is not
        return 0.0 if a[0] < b[0] else 1.0
    return float(stats.ttest_ind(a, b, equal_var=False, alternative="less").pvalue)
