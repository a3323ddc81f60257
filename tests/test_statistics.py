"""agents.statistics against small cases computed by hand (rliable's definitions)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from agents import statistics as st


def test_iqm_is_the_mean_of_the_middle_half():
    # 8 values: int(0.25 * 8) = 2 cut at each end -> mean(3, 4, 5, 6) = 4.5; the outlier 100 does not count
    assert st.iqm([1, 2, 3, 4, 5, 6, 7, 100]) == pytest.approx(4.5)
    # 5 values: int(1.25) = 1 cut at each end -> mean(2, 3, 4) = 3
    assert st.iqm([[5.0], [1.0], [2.0], [3.0], [4.0]]) == pytest.approx(3.0)
    # 3 values: nothing is cut (int(0.75) = 0): the IQM is the mean
    assert st.iqm([1, 2, 4]) == pytest.approx(7 / 3)


def test_bootstrap_ci_of_three_seeds_matches_the_enumeration():
    # 3 runs, 1 task: the 27 equally likely resamples; their IQM is their mean (nothing cut).
    # P(all 1) = P(all 4) = 1/27 = 3.7 % > 2.5 %, so the 95 % percentile interval is [1, 4].
    values = [1.0, 2.0, 4.0]
    estimate = st.stratified_bootstrap_ci(values, "iqm", reps=20_000, seed=1)
    assert estimate.value == pytest.approx(7 / 3)
    assert (estimate.low, estimate.high) == (1.0, 4.0)
    # a narrower interval cuts into the enumerated distribution: its 25 % / 75 % quantiles
    means = sorted(np.mean(c) for c in itertools.product(values, repeat=3))
    quartiles = np.quantile(means, [0.25, 0.75])
    estimate = st.stratified_bootstrap_ci(values, "iqm", reps=200_000, size=0.5, seed=2)
    assert estimate.low == pytest.approx(quartiles[0], abs=0.2) and estimate.high == pytest.approx(quartiles[1], abs=0.2)


def test_bootstrap_is_stratified_per_task():
    # Two tasks whose runs are constant within the task: any resample within a task gives the same
    # scores, so the interval has zero width. An unstratified bootstrap (mixing the columns) would not.
    scores = np.array([[1.0, 10.0], [1.0, 10.0], [1.0, 10.0]])
    estimate = st.stratified_bootstrap_ci(scores, "mean", reps=1000)
    assert estimate.value == pytest.approx(5.5)
    assert estimate.low == pytest.approx(5.5) and estimate.high == pytest.approx(5.5)


def test_identical_seeds_give_a_point_interval_and_ci_covers_the_estimate():
    estimate = st.stratified_bootstrap_ci(np.full((5, 4), 2.5), "iqm", reps=500)
    assert (estimate.value, estimate.low, estimate.high) == (2.5, 2.5, 2.5)
    rng = np.random.default_rng(0)
    estimate = st.stratified_bootstrap_ci(rng.normal(size=(5, 20)), "iqm", reps=2000)
    assert estimate.low <= estimate.value <= estimate.high


def test_probability_of_improvement_by_hand():
    # lower is better; X's runs 1, 2, 3 against Y's 2 on one task: win, tie (1/2), loss -> 1.5 / 3
    assert st.probability_of_improvement([[1], [2], [3]], [[2]], lower_is_better=True) == pytest.approx(0.5)
    # two tasks, averaged: task 0 all wins (1), task 1 all losses (0)
    x, y = [[1, 5], [1, 5]], [[2, 4]]
    assert st.probability_of_improvement(x, y, lower_is_better=True) == pytest.approx(0.5)
    assert st.probability_of_improvement(x, y) == pytest.approx(0.5)
    estimate = st.probability_of_improvement_ci([[0.0], [0.0]], [[1.0]], lower_is_better=True, reps=200)
    assert (estimate.value, estimate.low, estimate.high) == (1.0, 1.0, 1.0)


def test_paired_percent_difference():
    delta = st.paired_percent_difference([[9.0, 22.0], [11.0, 18.0]], [10.0, 20.0])
    np.testing.assert_allclose(delta, [[-10.0, 10.0], [10.0, -10.0]])


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: st.stratified_bootstrap_ci([[1.0, np.nan]]), "finite"),
        (lambda: st.stratified_bootstrap_ci([1.0], "median"), "aggregate"),
        (lambda: st.stratified_bootstrap_ci([1.0], size=1.0), "size"),
        (lambda: st.probability_of_improvement([[1, 2]], [[1]]), "tasks"),
        (lambda: st.paired_percent_difference([[1.0]], [0.0]), "reference"),
    ],
)
def test_bad_input_is_a_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_the_readme_table_comes_from_the_evaluation_file(tmp_path, capsys):
    from agents.sweep_eval import main, markdown_table

    def estimate(value, low, high):
        return {"value": value, "ci_low": low, "ci_high": high}

    row = {"seeds": 5, "episodes": 20, "success": estimate(90.0, 85.0, 95.0), "analytic_success": 70.0,
           "success_iqm": estimate(92.0, 80.0, 95.0),
           "pos_rms_mm": estimate(4.0, 3.5, 4.5), "analytic_pos_rms_mm": 6.0,
           "att_rms_deg": estimate(0.2, 0.15, 0.25), "analytic_att_rms_deg": 0.3,
           "d_pos_rms_pct": estimate(-33.3, -40.0, -25.0), "d_att_rms_pct": None,
           "p_improve_pos": estimate(0.8, 0.7, 0.9), "regressions": {"count": 3, "of": 70},
           "worst_decile_pos_pct": estimate(12.5, 5.0, 20.0)}
    table = markdown_table({"study": {"configs": {"mismatch": row}}})
    assert table.splitlines()[2] == (
        "| study / mismatch | 5 × 20 | 90 [85, 95] (70) | 3/70 | 4.00 [3.50, 4.50] (6.00) | 0.200 [0.150, 0.250] (0.300) "
        "| −33.3 [−40.0, −25.0] % | +12.5 [+5.0, +20.0] % | – | 0.80 [0.70, 0.90] |"
    )
    bad = tmp_path / "sweep_evaluation.json"
    bad.write_text('{"configs": {"x": {}}}')
    assert main([str(bad)]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_a_configs_success_is_the_mean_and_the_iqm_of_the_seeds_rates():
    from agents.protocol import aggregate as aggregate_config

    def episodes(successes, error):
        return [{"success": bool(s), "pos_rms_mm": error, "att_rms_deg": error} for s in successes]

    wins = {"s0": [1, 1, 1, 1], "s1": [1, 1, 1, 0], "s2": [1, 1, 0, 0], "s3": [1, 0, 0, 0], "s4": [0, 0, 0, 0]}
    comparison = {"episodes": 4, "agents": {"analytic": {"episodes": episodes([1, 1, 1, 0], 2.0)}}}
    comparison["agents"].update({name: {"episodes": episodes(won, 1.0)} for name, won in wins.items()})
    row = aggregate_config(comparison, list(wins), reps=2000)
    assert row["success"]["value"] == pytest.approx(50.0)  # 10 of 20 episodes
    assert row["analytic_success"] == pytest.approx(75.0)
    # rates 100, 75, 50, 25, 0: the IQM trims one seed at each end (scipy's trim_mean 0.25 of 5)
    assert row["success_iqm"]["value"] == pytest.approx(50.0)
    assert row["d_pos_rms_pct"]["value"] == pytest.approx(-50.0)  # 1 mm against the controller's 2 mm
