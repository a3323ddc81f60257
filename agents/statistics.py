"""Aggregate statistics over training seeds, as rliable defines them (Agarwal et al., NeurIPS 2021).

Scores are a ``(runs, tasks)`` matrix: a row per training seed, a column per task (here a held-out
episode, the same ``reset(seed=...)`` for every run, so the columns pair across runs and with the
controller). :func:`iqm` is rliable's ``aggregate_iqm`` (``scipy.stats.trim_mean(x, 0.25)`` of all
scores); :func:`stratified_bootstrap_ci` its ``StratifiedBootstrap`` (``task_bootstrap=False``: the
runs resampled independently in each task) with the percentile interval; :func:`probability_of_improvement`
its P(X > Y) (per task the Mann-Whitney statistic over ``n_x n_y``, ties 1/2, averaged over tasks).

``rliable`` itself is no dependency: it imports ``arch``, which does not import with the pandas
that Ray needs (``arch`` 7.2 against pandas 3); these definitions are a few lines of NumPy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats

IQM_CUT = 0.25  # proportion cut at each end: the interquartile mean
CI_SIZE = 0.95
# rliable's default number of bootstrap replicates; vectorized, it takes well under a second for 10 x 100 scores
BOOTSTRAP_REPS = 50_000
# replicates are aggregated in blocks of this many, so that memory stays bounded for large matrices
BLOCK_VALUES = 4_000_000


def _matrix(scores, key: str = "scores") -> np.ndarray:
    array = np.asarray(scores, dtype=float)
    if array.ndim == 1:
        array = array[:, None]  # one task
    if array.ndim != 2 or array.shape[0] < 1 or array.shape[1] < 1:
        raise ValueError(f"{key}: expected a (runs, tasks) matrix, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{key}: scores must be finite")
    return array


def iqm(scores, axis=None) -> float | np.ndarray:
    """Interquartile mean of all the values (``axis=None``) or along ``axis``."""
    return stats.trim_mean(np.asarray(scores, dtype=float), IQM_CUT, axis=axis)


def mean(scores, axis=None) -> float | np.ndarray:
    return np.mean(np.asarray(scores, dtype=float), axis=axis)


AGGREGATES: dict[str, Callable] = {"iqm": iqm, "mean": mean}


@dataclass
class Estimate:
    value: float
    low: float
    high: float

    def to_json(self) -> dict[str, float]:
        return {"value": float(self.value), "ci_low": float(self.low), "ci_high": float(self.high)}


def _resample(rng: np.random.Generator, matrix: np.ndarray, count: int) -> np.ndarray:
    """``count`` replicates of ``matrix`` (runs, tasks), each task's runs resampled on their own: (count, runs, tasks)."""
    runs, tasks = matrix.shape
    return matrix[rng.integers(0, runs, size=(count, runs, tasks)), np.arange(tasks)]


def _percentile_interval(replicates: Callable[[np.random.Generator, int], np.ndarray], values_per_replicate: int,
                         reps: int, size: float, seed: int) -> tuple[float, float]:
    """The percentile interval of ``reps`` bootstrap replicates, drawn in blocks of bounded memory."""
    rng = np.random.default_rng(seed)
    block = max(1, BLOCK_VALUES // values_per_replicate)
    values = np.concatenate([replicates(rng, min(block, reps - start)) for start in range(0, reps, block)])
    low, high = np.quantile(values, [(1.0 - size) / 2.0, (1.0 + size) / 2.0])
    return float(low), float(high)


def stratified_bootstrap_ci(scores, aggregate: str = "iqm", reps: int = BOOTSTRAP_REPS, size: float = CI_SIZE,
                            seed: int = 0) -> Estimate:
    """The aggregate of ``scores`` (runs, tasks) and its stratified-bootstrap percentile interval."""
    matrix = _matrix(scores)
    if aggregate not in AGGREGATES:
        raise ValueError(f"aggregate: {aggregate!r} is not one of {sorted(AGGREGATES)}")
    if not 0.0 < size < 1.0:
        raise ValueError(f"size: {size} must be in (0, 1)")
    if reps < 1:
        raise ValueError(f"reps: {reps} must be >= 1")
    function = AGGREGATES[aggregate]

    def replicates(rng: np.random.Generator, count: int) -> np.ndarray:
        return function(_resample(rng, matrix, count).reshape(count, -1), axis=1)

    return Estimate(float(function(matrix)), *_percentile_interval(replicates, matrix.size, reps, size, seed))


def _pair(x, y, lower_is_better: bool) -> tuple[np.ndarray, np.ndarray]:
    """The two score matrices over the same tasks, negated where lower is better."""
    a, b = _matrix(x, "x"), _matrix(y, "y")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"y: {b.shape[1]} tasks, x has {a.shape[1]}")
    return (-a, -b) if lower_is_better else (a, b)


def probability_of_improvement(x, y, lower_is_better: bool = False) -> float:
    """P(X beats Y) over tasks: ``x`` (runs_x, tasks), ``y`` (runs_y, tasks), the same tasks."""
    a, b = _pair(x, y, lower_is_better)
    wins = (a[:, None, :] > b[None, :, :]).astype(float) + 0.5 * (a[:, None, :] == b[None, :, :])
    return float(np.mean(wins.mean(axis=(0, 1))))


def probability_of_improvement_ci(x, y, lower_is_better: bool = False, reps: int = BOOTSTRAP_REPS,
                                  size: float = CI_SIZE, seed: int = 0) -> Estimate:
    """:func:`probability_of_improvement` and its interval, both ``x``'s and ``y``'s runs resampled per task."""
    a, b = _pair(x, y, lower_is_better)

    def replicates(rng: np.random.Generator, count: int) -> np.ndarray:
        ra, rb = _resample(rng, a, count), _resample(rng, b, count)
        wins = (ra[:, :, None, :] > rb[:, None, :, :]) + 0.5 * (ra[:, :, None, :] == rb[:, None, :, :])
        return wins.mean(axis=(1, 2, 3))

    interval = _percentile_interval(replicates, a.shape[0] * b.shape[0] * a.shape[1], reps, size, seed)
    return Estimate(probability_of_improvement(a, b), *interval)  # a, b already signed


def paired_percent_difference(policy, reference) -> np.ndarray:
    """``100 (x - ref) / |ref|`` per run and task: ``policy`` (runs, tasks) against ``reference`` (tasks,)."""
    x = _matrix(policy, "policy")
    ref = np.asarray(reference, dtype=float).reshape(-1)
    if ref.shape[0] != x.shape[1]:
        raise ValueError(f"reference: {ref.shape[0]} tasks, the policy has {x.shape[1]}")
    if np.any(ref == 0) or not np.all(np.isfinite(ref)):
        raise ValueError("reference: every task's reference value must be finite and non-zero")
    return 100.0 * (x - ref[None, :]) / np.abs(ref)[None, :]


__all__ = ["Estimate", "iqm", "paired_percent_difference", "probability_of_improvement", "probability_of_improvement_ci",
           "stratified_bootstrap_ci"]
