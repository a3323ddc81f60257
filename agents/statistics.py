"""Aggregate statistics over training seeds and episodes.

The test protocol (:mod:`agents.protocol`) reports every row with :func:`two_level_bootstrap_ci`: the
training seeds resampled, then the episodes within each resampled seed, so that the interval covers
both which policies were trained and which episodes were drawn. The rliable estimators below
(Agarwal et al., NeurIPS 2021) resample the seeds alone, the episodes held fixed.

Scores are a ``(runs, tasks)`` matrix: a row per training seed, a column per task (here a held-out
episode, the same ``reset(seed=...)`` for every run, so the columns pair across runs and with the
controller). :func:`iqm` is rliable's ``aggregate_iqm`` (``scipy.stats.trim_mean(x, 0.25)`` of all
scores); :func:`stratified_bootstrap_ci` its ``StratifiedBootstrap`` (``task_bootstrap=False``: the
runs resampled independently in each task) with the percentile interval; :func:`probability_of_improvement`
its P(X > Y) (per task the Mann-Whitney statistic over ``n_x n_y``, ties 1/2, averaged over tasks).

``rliable`` itself is no dependency: its ``arch`` (7.2) does not import with the pandas (3) that Ray needs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

IQM_CUT = 0.25  # proportion cut at each end: the interquartile mean
CI_SIZE = 0.95
# rliable's default number of bootstrap replicates; vectorized, it takes well under a second for 10 x 100 scores
BOOTSTRAP_REPS = 50_000
# replicates are aggregated in blocks of this many, so that memory stays bounded for large matrices
BLOCK_VALUES = 4_000_000
WORST_QUANTILE = 0.9  # the worst decile's edge of a lower-is-better change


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


AGGREGATES: dict[str, Callable] = {"iqm": iqm, "mean": np.mean}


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


def _resample_two_level(rng: np.random.Generator, matrix: np.ndarray, count: int) -> np.ndarray:
    """``count`` replicates of ``matrix`` (seeds, episodes): the seeds drawn with replacement, then each drawn
    seed's episodes drawn with replacement, its own draw: (count, seeds, episodes)."""
    runs, tasks = matrix.shape
    drawn_seeds = rng.integers(0, runs, size=(count, runs, 1))
    drawn_episodes = rng.integers(0, tasks, size=(count, runs, tasks))
    return matrix[drawn_seeds, drawn_episodes]


def _percentile_interval(statistic: Callable[..., np.ndarray], matrices: Sequence[np.ndarray], reps: int, size: float,
                         seed: int, resample=_resample) -> tuple[float, float]:
    """The percentile interval of ``statistic`` over ``reps`` bootstrap replicates of the (runs, tasks) ``matrices``,
    each drawn by ``resample`` (default: per task), in blocks of bounded memory (a replicate's statistic pairs the
    runs of all matrices)."""
    rng = np.random.default_rng(seed)
    block = max(1, BLOCK_VALUES // (math.prod(m.shape[0] for m in matrices) * matrices[0].shape[1]))
    values = np.concatenate([statistic(*(resample(rng, m, min(block, reps - start)) for m in matrices))
                             for start in range(0, reps, block)])
    low, high = np.quantile(values, [(1.0 - size) / 2.0, (1.0 + size) / 2.0])
    return float(low), float(high)


def stratified_bootstrap_ci(scores, aggregate: str = "iqm", reps: int = BOOTSTRAP_REPS, size: float = CI_SIZE,
                            seed: int = 0) -> Estimate:
    """The aggregate of ``scores`` (runs, tasks) and its stratified-bootstrap percentile interval."""
    return _bootstrap_estimate(scores, aggregate, reps, size, seed, _resample)


def _bootstrap_estimate(scores, aggregate: str, reps: int, size: float, seed: int, resample) -> Estimate:
    """The aggregate of all of ``scores`` and its percentile interval over replicates drawn by ``resample``."""
    matrix = _matrix(scores)
    if aggregate not in AGGREGATES:
        raise ValueError(f"aggregate: {aggregate!r} is not one of {sorted(AGGREGATES)}")
    if not 0.0 < size < 1.0:
        raise ValueError(f"size: {size} must be in (0, 1)")
    if reps < 1:
        raise ValueError(f"reps: {reps} must be >= 1")
    function = AGGREGATES[aggregate]
    interval = _percentile_interval(lambda r: function(r.reshape(len(r), -1), axis=1), [matrix], reps, size, seed,
                                    resample)
    return Estimate(float(function(matrix)), *interval)


def worst_decile(values, axis=None) -> float | np.ndarray:
    """The 90th percentile of per-episode changes where lower is better: a tenth of the episodes are worse."""
    return np.quantile(np.asarray(values, dtype=float), WORST_QUANTILE, axis=axis)


AGGREGATES["worst_decile"] = worst_decile


def two_level_bootstrap_ci(scores, aggregate: str = "iqm", reps: int = BOOTSTRAP_REPS, size: float = CI_SIZE,
                           seed: int = 0) -> Estimate:
    """The aggregate of all of ``scores`` (seeds, episodes) and its two-level bootstrap percentile interval.

    Each replicate draws ``seeds`` training seeds with replacement, then, within each drawn seed, its
    ``episodes`` episodes with replacement (each seed's draw its own), and aggregates the ``seeds x episodes``
    values. With one seed it is the episode bootstrap; with one episode, the seed bootstrap."""
    return _bootstrap_estimate(scores, aggregate, reps, size, seed, _resample_two_level)


def _pair(x, y, lower_is_better: bool) -> tuple[np.ndarray, np.ndarray]:
    """The two score matrices over the same tasks, negated where lower is better."""
    a, b = _matrix(x, "x"), _matrix(y, "y")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"y: {b.shape[1]} tasks, x has {a.shape[1]}")
    return (-a, -b) if lower_is_better else (a, b)


def _win_rate(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """P(a > b), ties 1/2, over every pair of runs in every task: ``a`` (..., runs_a, tasks), ``b`` (..., runs_b, tasks).
    (Every task has the same pairs, so this is the mean over tasks of the per-task Mann-Whitney statistics.)"""
    a, b = a[..., :, None, :], b[..., None, :, :]
    return ((a > b) + 0.5 * (a == b)).mean(axis=(-3, -2, -1))


def probability_of_improvement(x, y, lower_is_better: bool = False) -> float:
    """P(X beats Y) over tasks: ``x`` (runs_x, tasks), ``y`` (runs_y, tasks), the same tasks."""
    return float(_win_rate(*_pair(x, y, lower_is_better)))


def probability_of_improvement_ci(x, y, lower_is_better: bool = False, reps: int = BOOTSTRAP_REPS,
                                  size: float = CI_SIZE, seed: int = 0) -> Estimate:
    """:func:`probability_of_improvement` and its interval, both ``x``'s and ``y``'s runs resampled per task."""
    a, b = _pair(x, y, lower_is_better)
    return Estimate(float(_win_rate(a, b)), *_percentile_interval(_win_rate, [a, b], reps, size, seed))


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
           "stratified_bootstrap_ci", "two_level_bootstrap_ci", "worst_decile"]
