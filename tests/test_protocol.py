"""agents.protocol and the two-level bootstrap on synthetic data: the ranges, the conditions, the row."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from agents import protocol
from agents import statistics as st
from agents.config import load_config
from odquad_gym.config import CONFIG_DIR, load_yaml
from odquad_gym.envs.env_config import ENV_CONFIG_DIR


# ------------------------------------------------------------------ the two-level bootstrap
def test_one_seed_is_the_episode_bootstrap_by_enumeration():
    # 1 seed, 3 episodes: the 27 resamples of the episodes; P(all 1) = P(all 4) = 3.7 % > 2.5 %: interval [1, 4]
    estimate = st.two_level_bootstrap_ci([[1.0, 2.0, 4.0]], "mean", reps=20_000, seed=1)
    assert estimate.value == pytest.approx(7 / 3) and (estimate.low, estimate.high) == (1.0, 4.0)
    means = sorted(np.mean(c) for c in itertools.product([1.0, 2.0, 4.0], repeat=3))
    quartiles = np.quantile(means, [0.25, 0.75])
    estimate = st.two_level_bootstrap_ci([[1.0, 2.0, 4.0]], "mean", reps=100_000, size=0.5, seed=2)
    assert (estimate.low, estimate.high) == pytest.approx(tuple(quartiles), abs=0.2)


def test_seeds_constant_within_are_the_seed_bootstrap():
    # each seed's episodes all equal its level: only the seed draw matters, as with one episode per seed
    levels = np.array([1.0, 2.0, 4.0])
    scores = np.repeat(levels[:, None], 7, axis=1)
    two_level = st.two_level_bootstrap_ci(scores, "mean", reps=20_000, seed=3)
    assert (two_level.low, two_level.high) == (1.0, 4.0)


def test_the_interval_covers_which_episodes_were_drawn():
    # identical seeds over varied episodes: resampling the seeds alone (episodes fixed) gives a point, the
    # two-level interval the spread of the episodes' mean
    rng = np.random.default_rng(0)
    episodes = rng.normal(10.0, 2.0, 50)
    scores = np.tile(episodes, (5, 1))
    seeds_only = st.stratified_bootstrap_ci(scores, "mean", reps=2000)
    assert seeds_only.low == pytest.approx(seeds_only.high)
    two_level = st.two_level_bootstrap_ci(scores, "mean", reps=20_000, seed=4)
    # each seed draws its own 50 episodes: the mean of 5 x 50 independent draws, halfwidth ~1.96 standard errors
    standard_error = episodes.std() / np.sqrt(scores.size)
    assert (two_level.high - two_level.low) / 2 == pytest.approx(1.96 * standard_error, rel=0.2)
    assert two_level.low < episodes.mean() < two_level.high


def test_each_seed_draws_its_own_episodes():
    # 2 seeds with episodes {0, 100}: each seed's own draw of 2 gives a mean of 4 coin flips (P(0) = 1/16), one
    # draw shared by the seeds a mean of 2 (P(0) = 1/4); the 15 % quantile tells them apart: 25 against 0
    estimate = st.two_level_bootstrap_ci([[0.0, 100.0], [0.0, 100.0]], "mean", reps=20_000, size=0.7, seed=5)
    assert (estimate.low, estimate.high) == (25.0, 75.0)


def test_the_worst_decile_is_the_ninetieth_percentile():
    assert st.worst_decile(np.arange(11.0)) == pytest.approx(9.0)
    assert st.two_level_bootstrap_ci(np.full((3, 4), 2.0), "worst_decile", reps=100).to_json() == {
        "value": 2.0, "ci_low": 2.0, "ci_high": 2.0}


@pytest.mark.parametrize("call, message", [
    (lambda: st.two_level_bootstrap_ci([[1.0]], "median"), "aggregate"),
    (lambda: st.two_level_bootstrap_ci([[1.0]], size=1.0), "size"),
    (lambda: st.two_level_bootstrap_ci([[1.0]], reps=0), "reps"),
    (lambda: st.two_level_bootstrap_ci([[np.nan]]), "scores"),
])
def test_bad_bootstrap_input_is_a_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# ------------------------------------------------------------------ the regression count
def _comparison(controller: list[int], policies: dict[str, list[int]], seeds: list[int]) -> dict:
    def episodes(successes, error):
        return [{"success": bool(s), "pos_rms_mm": error if s else np.nan, "att_rms_deg": error if s else np.nan}
                for s in successes]

    agents = {"analytic": {"episodes": episodes(controller, 2.0)}}
    agents.update({name: {"episodes": episodes(won, 1.0)} for name, won in policies.items()})
    return {"episodes": len(controller), "seeds": seeds, "agents": agents}


def test_regressions_are_the_episodes_lost_that_the_controller_flies():
    controller = [1, 1, 0, 1, 1]
    policies = {"s0": [1, 0, 0, 1, 1],   # loses episode 1: a regression
                "s1": [1, 1, 1, 1, 0],   # flies the controller's loss (no credit), loses 4: a regression
                "s2": [1, 1, 0, 1, 1]}   # the controller's own record: none
    seeds = [100_000 + i for i in range(5)]
    row = protocol.aggregate(_comparison(controller, policies, seeds), list(policies), reps=2000)
    assert row["regressions"]["count"] == 2 and row["regressions"]["of"] == 3 * 4
    assert row["regressions"]["where"] == [{"run": "s0", "seed": 100_001}, {"run": "s1", "seed": 100_004}]
    assert row["regressions"]["rate_pct"]["value"] == pytest.approx(100 * 2 / 15)  # of all seeds x episodes
    assert row["per_seed"]["regressions"] == [1, 1, 0]
    assert row["split"] == "test" and row["analytic_success"] == pytest.approx(80.0)
    # the paired changes use the episodes every agent flew past the skipped start: 0 and 3
    assert row["pos_rms_mm_episodes"] == 2 and row["d_pos_rms_pct"]["value"] == pytest.approx(-50.0)
    assert row["p_improve_pos"]["value"] == pytest.approx(1.0)
    matrix = protocol.regression_matrix(np.array([[1, 0, 0, 1, 1]]), controller)
    assert matrix.tolist() == [[0, 100, 0, 0, 0]]
    with pytest.raises(ValueError, match="policy_success"):
        protocol.regression_matrix([[1, 0]], controller)


def test_the_row_in_text_shows_the_regressions_and_the_worst_decile():
    controller, policies = [1, 1, 1, 1], {"s0": [1, 1, 1, 0], "s1": [1, 1, 1, 1]}
    row = protocol.aggregate(_comparison(controller, policies, [1000, 1001, 1002, 1003]), list(policies), reps=500)
    cells = protocol.protocol_cells(row, markdown=True)
    assert cells[1] == "1/8" and cells[2].startswith("−50.0 [") and row["split"] == "validation"
    assert "1/8" in protocol.format_rows({"nominal": row})


# ------------------------------------------------------------------ ranges
def test_the_ranges_are_disjoint_and_checked():
    assert not set(range(1000)) & set(protocol.VALIDATION) and protocol.VALIDATION.stop == protocol.TEST.start
    assert protocol.split_of(1000, 50) == "validation" and protocol.split_of(100_000, 100) == "test"
    assert protocol.split_of(99_990, 20) == "other" and protocol.split_of(0, 5) == "other"
    assert protocol.check_split("test", None, 100) == protocol.TEST.start
    assert protocol.check_split(None, None, 20) == protocol.VALIDATION.start
    with pytest.raises(ValueError, match="seed: episodes 99990..100009 are not all in the validation range"):
        protocol.check_split("validation", 99_990, 20)
    with pytest.raises(ValueError, match="split"):
        protocol.check_split("train", None, 1)


@pytest.mark.parametrize("key, value", [("seed", 99_999), ("eval", {"seed": 100_000}),
                                        ("comparison", {"seed": 99_999})])
def test_a_training_config_that_reaches_into_the_test_range_is_refused(tmp_path, key, value):
    raw = load_yaml(CONFIG_DIR / "ppo_residual_hover.yaml")
    raw[key] = {**raw[key], **value} if isinstance(value, dict) else value
    path = tmp_path / "config.yaml"
    path.write_text(__import__("yaml").safe_dump(raw))
    with pytest.raises(ValueError, match=f"{key if key == 'seed' else key + '.seed'}: episodes .* test range"):
        load_config(path)


def test_every_shipped_config_trains_outside_the_test_range():
    for path in sorted(CONFIG_DIR.glob("ppo_*.yaml")):
        load_config(path)  # check_training_seeds runs inside


# ------------------------------------------------------------------ conditions
def test_the_neutral_block_is_every_envs_default():
    neutral, conditions = protocol.load_conditions()
    for path in sorted(ENV_CONFIG_DIR.glob("*.yaml")):
        defaults = load_yaml(path)
        for key, value in neutral.items():
            if key not in defaults:
                continue
            if isinstance(value, dict):  # the mapping keys the neutral plant names
                assert all(defaults[key][k] == v for k, v in value.items()), (path.name, key)
            else:
                assert defaults[key] == value, (path.name, key)
    assert {"nominal", "mismatch", "rotor_lag_45ms", "mocap_30ms", "object_1250g", "rotor_fault"} <= set(conditions)


def test_a_condition_is_its_own_plant_whatever_the_run_was_trained_on():
    overrides = protocol.condition_overrides("rotor_lag_45ms", "ODQuad-GraspTransport-v0")
    assert overrides["fault_rotor_probability"] == 0.0 and overrides["fault_object_probability"] == 0.0
    assert overrides["model_mismatch"] == {"enabled": True, "rotor_time_constant": [0.045, 0.045]}
    hover = protocol.condition_overrides("nominal", "ODQuad-Hover-v0")
    assert "fault_object_probability" not in hover and hover["model_mismatch"] == {"enabled": False}
    with pytest.raises(protocol.NotApplicable, match="fault_object"):
        protocol.condition_overrides("object_1250g", "ODQuad-Hover-v0")
    with pytest.raises(ValueError, match="condition: 'gusty'"):
        protocol.condition_overrides("gusty", "ODQuad-Hover-v0")
    assert protocol.condition_names(["mismatch", "all"])[0] == "mismatch"
    assert len(protocol.condition_names(["all", "nominal"])) == len(protocol.load_conditions()[1])


def test_every_condition_builds_its_plant_on_every_env():
    import gymnasium as gym

    import odquad_gym

    for env_id in ("ODQuad-Hover-v0", "ODQuad-GraspTransport-v0"):
        assert env_id in odquad_gym.ENVIRONMENTS
        for name in protocol.condition_names(["all"]):
            try:
                overrides = protocol.condition_overrides(name, env_id)
            except protocol.NotApplicable:
                continue
            env = gym.make(env_id, episode_duration=0.1, **overrides)
            env.reset(seed=protocol.TEST.start)
            env.close()


# ------------------------------------------------------------------ the CLI
ZOO_HOVER = [f"zoo/ppo_residual_hover_mismatch/seed_{k}" for k in range(2)]


@pytest.mark.parametrize("arguments, message", [
    (["--split", "validation", "--seed", "99999", "--episodes", "2"], "seed: episodes 99999..100000"),
    (["--condition", "gusty"], "condition: 'gusty'"),
])
def test_evaluate_refuses_a_bad_split_or_condition_in_one_line(arguments, message, tmp_path, capsys):
    from agents.evaluate import main

    assert main(["--runs", *ZOO_HOVER, "--out", str(tmp_path / "out"), *arguments]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_evaluate_flies_each_condition_on_the_named_range(tmp_path, capsys):
    from agents.evaluate import main

    out = tmp_path / "out"
    assert main(["--runs", *ZOO_HOVER, "--split", "test", "--episodes", "2", "--override", "episode_duration=1.0",
                 "--condition", "nominal", "--condition", "object_1250g", "--no-plots", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "skipped: condition 'object_1250g' is not applicable to ODQuad-Hover-v0" in captured.err
    result = __import__("json").loads((out / protocol.PROTOCOL_FILE).read_text())
    assert result["split"] == "test" and result["seed"] == protocol.TEST.start and list(result["rows"]) == ["nominal"]
    row = result["rows"]["nominal"]
    assert row["seeds"] == 2 and row["episodes"] == 2 and row["split"] == "test"
    comparison = __import__("json").loads((out / "nominal" / "comparison.json").read_text())
    assert comparison["condition"] == "nominal"
    assert comparison["seeds"] == [protocol.TEST.start, protocol.TEST.start + 1]


def test_a_users_conditions_file_is_read_and_checked(tmp_path, capsys):
    from agents.evaluate import main

    path = tmp_path / "plants.yaml"
    path.write_text("neutral: {model_mismatch: {enabled: false}}\nconditions:\n  heavy: {vehicle_mas: 3.0}\n")
    with pytest.raises(ValueError, match="conditions.heavy.vehicle_mas: not an env config key"):
        protocol.condition_overrides("heavy", "ODQuad-Hover-v0", path)
    path.write_text("neutral: {model_mismatch: {enabled: false}}\nconditions:\n"
                    "  late: {sensor_noise: {pose_latency: 0.02}}\n")
    assert protocol.condition_overrides("late", "ODQuad-Hover-v0", path) == {
        "model_mismatch": {"enabled": False}, "sensor_noise": {"pose_latency": 0.02}}
    out = tmp_path / "out"
    assert main(["--runs", ZOO_HOVER[0], "--episodes", "1", "--override", "episode_duration=1.0", "--no-plots",
                 "--conditions-file", str(path), "--condition", "all", "--out", str(out)]) == 0
    assert list(__import__("json").loads((out / protocol.PROTOCOL_FILE).read_text())["rows"]) == ["late"]
    assert main(["--runs", ZOO_HOVER[0], "--conditions-file", str(tmp_path / "none.yaml"), "--condition", "all"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_two_commands_checking_sibling_output_folders_at_once_both_pass(tmp_path, monkeypatch):
    """check_writable: a parent that another command made between the look and the mkdir is no error."""
    from pathlib import Path

    from odquad_gym.outputs import check_writable

    parent = tmp_path / "shared"
    parent.mkdir()
    real_exists = Path.exists
    monkeypatch.setattr(Path, "exists", lambda self: False if self == parent else real_exists(self))
    check_writable(parent / "nominal")  # the look says "missing", the mkdir finds it made
    assert parent.is_dir() and not (parent / "nominal").exists()
