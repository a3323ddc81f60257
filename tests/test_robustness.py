"""Robustness of the envs (issue #7): input validation, physics faults, a short soak.

Each fault runs one short episode with the baseline (zero residual) and must end either
survived or with ``terminated`` and a termination reason, with finite observations and
no MuJoCo warning left unreported.
"""

from __future__ import annotations

import shutil

import gymnasium as gym
import numpy as np
import pytest
import yaml

import odquad_gym
from odquad_gym.envs import env_config
from odquad_gym.faults import FaultPlan, RotorFault, ServoFault, sample_faults
from odquad_gym.trajectories import Hover

IDS = list(odquad_gym.ENVIRONMENTS)
REASONS = {"plant_instability", "non_finite_state", "crash", "collision", "position_error", "attitude_error"}


def make(env_id: str = "ODQuad-Hover-v0", mode: str = "residual", **overrides) -> gym.Env:
    return gym.make(env_id, action_mode=mode, **{"episode_duration": 1.0, **overrides})


# ------------------------------------------------------------------ actions
@pytest.mark.parametrize("mode", ["residual", "full"])
def test_out_of_range_finite_actions_act_as_their_clipped_values(mode):
    wild = np.array([5.0, -2.0, 1.5, -1.0001, 40.0, -0.3], dtype=np.float32)
    results = []
    for action in (wild, np.clip(wild, -1.0, 1.0)):
        env = make(mode=mode)
        env.reset(seed=3)
        results.append([env.step(action) for _ in range(3)])
    for (obs_a, rew_a, *_), (obs_b, rew_b, *_) in zip(*results):
        np.testing.assert_array_equal(obs_a, obs_b)
        assert rew_a == rew_b


# ------------------------------------------------------------------ config
@pytest.mark.parametrize(
    "key, value, allowed",
    [
        ("residual_scale", "0.1", r"allowed: a number in \(0.0, 1.0\]"),
        ("motor_lag", 1, "allowed: true or false"),
        ("joint_friction_range", [0.01], r"allowed: \[a, b\] with 0.0 <= a <= b <= 1.0"),
        ("hover_attitude_max_deg", [1.0, 2.0], r"allowed: 3 numbers, each in \[0.0, 180.0\]"),
        ("render_width", 320.0, r"allowed: an integer in \[16, 1280\]"),
        ("episode_duration", "long", r"allowed: null or a number in \(0.0, 3600.0\]"),
        ("fault_rotor_probability", 1.5, r"outside the allowed range \[0.0, 1.0\]"),
        ("fault_rotor_loss_range", [0.5, 0.2], r"low <= high.*allowed: \[a, b\]"),
        ("hover_attitude_max_deg", [30.0, 0.0, 0.0], r"outside the allowed range \[0, 25\] deg"),
    ],
)
def test_mistyped_or_out_of_range_override_names_the_key_and_range(key, value, allowed):
    with pytest.raises(ValueError, match=rf"^{key}: .*{allowed}"):
        gym.make("ODQuad-Hover-v0", **{key: value})


@pytest.mark.parametrize("limit_key", ["object_mass_range", "fault_object_mass_range"])
def test_object_mass_above_the_carried_limit_is_refused(limit_key):
    with pytest.raises(ValueError, match=rf"{limit_key}: .*allowed.*1.25"):
        gym.make("ODQuad-GraspTransport-v0", **{limit_key: [1.0, 1.3]})
    gym.make("ODQuad-GraspTransport-v0", **{limit_key: [1.25, 1.25]}).close()


@pytest.mark.parametrize(
    "edit, message",
    [
        ({"gust_force_maxx": 1.0}, r"unknown key 'gust_force_maxx'.*allowed keys"),
        ({"gust_force_max": "strong"}, r"gust_force_max: .*allowed: a number in \[0.0, 20.0\]"),
        ({"policy_rate_hz": 0}, r"policy_rate_hz: 0 is outside the allowed range \[1, 1000\]"),
    ],
)
def test_bad_yaml_file_names_the_key_and_range(tmp_path, monkeypatch, edit, message):
    data = yaml.safe_load((env_config.ENV_CONFIG_DIR / "hover.yaml").read_text())
    data.update(edit)
    (tmp_path / "hover.yaml").write_text(yaml.safe_dump(data))
    monkeypatch.setattr(env_config, "ENV_CONFIG_DIR", tmp_path)
    with pytest.raises(ValueError, match=message):
        gym.make("ODQuad-Hover-v0")


def test_yaml_file_missing_a_key_is_refused(tmp_path, monkeypatch):
    shutil.copy(env_config.ENV_CONFIG_DIR / "hover.yaml", tmp_path / "hover.yaml")
    text = (tmp_path / "hover.yaml").read_text().replace("fault_servo_probability: 0.0", "")
    (tmp_path / "hover.yaml").write_text(text)
    monkeypatch.setattr(env_config, "ENV_CONFIG_DIR", tmp_path)
    with pytest.raises(ValueError, match="missing key 'fault_servo_probability'"):
        gym.make("ODQuad-Hover-v0")


# ------------------------------------------------------------- trajectories
@pytest.mark.parametrize(
    "output, message",
    [
        ((np.zeros(3),) * 5, "6 arrays"),
        ((np.zeros(3), np.zeros(3), np.zeros(2), np.zeros(3), np.zeros(3), np.zeros(3)), r"shape \(3,\), got \(2,\)"),
        ((np.zeros(3), np.full(3, np.nan), *(np.zeros(3),) * 4), "non-finite"),
    ],
)
def test_bad_trajectory_output_raises_at_reset(output, message):
    env = make(trajectory=lambda t: output)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0)
    with pytest.raises(RuntimeError, match="reset"):  # no half-made episode to step
        env.unwrapped.step(np.zeros(6))


def test_bad_trajectory_output_mid_episode_raises_at_that_step_then_needs_reset():
    hover = Hover([0.0, 0.0, 1.0])
    broken = {"on": False}

    def trajectory(t):
        p, v, a, phi, phid, phidd = hover(t)
        return (np.full(3, np.inf) if broken["on"] else p), v, a, phi, phid, phidd

    env = make(trajectory=trajectory)
    env.reset(seed=0)
    env.step(np.zeros(6))
    broken["on"] = True
    with pytest.raises(ValueError, match=r"ODQuadEnv.step at t=0.020 s: .*non-finite.*call reset"):
        env.step(np.zeros(6))
    with pytest.raises(RuntimeError, match="bad trajectory output.*call reset"):
        env.unwrapped.step(np.zeros(6))
    broken["on"] = False
    observation, _ = env.reset(seed=0)
    observation, reward, terminated, _, _ = env.step(np.zeros(6))
    assert np.all(np.isfinite(observation)) and np.isfinite(reward) and not terminated


# ------------------------------------------------------------------ faults
def test_faults_are_off_by_default():
    for env_id in IDS:
        config = gym.make(env_id).unwrapped.config
        plan = sample_faults(np.random.default_rng(0), config)
        assert plan == FaultPlan()


def test_fault_draws_follow_their_probability_and_ranges():
    config = gym.make("ODQuad-Hover-v0", fault_rotor_probability=0.5, fault_rotor_loss_range=[0.2, 0.4],
                      fault_servo_probability=1.0, fault_servo_start_range=[1.0, 2.0]).unwrapped.config
    plans = [sample_faults(np.random.default_rng(seed), config) for seed in range(200)]
    rotors = [p.rotor for p in plans if p.rotor is not None]
    assert 70 < len(rotors) < 130
    assert all(0.2 <= r.loss <= 0.4 for r in rotors) and {r.rotor for r in rotors} == {0, 1, 2, 3}
    assert all(p.servo is not None and 1.0 <= p.servo.start <= 2.0 for p in plans)
    assert {p.servo.stuck for p in plans} == {True, False}


FAULT_CASES = {
    # name: (env id, overrides, expected info["faults"] key, episode s)
    "rotor_loss_30pct": ("ODQuad-Hover-v0", {"fault_rotor_probability": 1.0, "fault_rotor_loss_range": [0.3, 0.3],
                                             "fault_rotor_start_range": [0.2, 0.2]}, "rotor", 2.0),
    "rotor_dead": ("ODQuad-Track-v0", {"fault_rotor_probability": 1.0, "fault_rotor_loss_range": [1.0, 1.0],
                                       "fault_rotor_start_range": [0.2, 0.2]}, "rotor", 2.0),
    "servo_stuck": ("ODQuad-Track-v0", {"fault_servo_probability": 1.0, "fault_servo_stuck_probability": 1.0,
                                        "fault_servo_start_range": [0.2, 0.2]}, "servo", 2.0),
    "servo_weak_5pct": ("ODQuad-Hover-v0", {"fault_servo_probability": 1.0, "fault_servo_stuck_probability": 0.0,
                                            "fault_servo_strength_range": [0.05, 0.05],
                                            "fault_servo_start_range": [0.2, 0.2]}, "servo", 2.0),
    "gust_20N": ("ODQuad-Hover-v0", {"gust_probability": 1.0, "gust_force_max": 20.0, "gust_duration": 2.0}, "gust", 2.0),
    "heavy_object_1.25kg": ("ODQuad-GraspTransport-v0", {"fault_object_probability": 1.0,
                                                         "fault_object_mass_range": [1.25, 1.25]}, "heavy_object", 14.0),
}


@pytest.mark.parametrize("case", list(FAULT_CASES))
def test_fault_is_survived_or_terminates_with_a_reason(case):
    env_id, overrides, key, duration = FAULT_CASES[case]
    env = make(env_id, episode_duration=duration, **overrides)
    for seed in range(8):  # a seed whose gust starts within the episode (the onset is drawn)
        env.reset(seed=seed)
        if key != "gust" or env.unwrapped.episode.wind.gust_start < duration - 0.5:
            break
    seen = False
    while True:
        observation, reward, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        assert np.all(np.isfinite(observation)) and np.isfinite(reward)
        seen = seen or key in info["faults"]
        if terminated or truncated:
            break
    assert seen, f"info['faults'] never showed {key!r}"
    if terminated:
        assert info["termination_reason"] in REASONS
    else:
        assert truncated and info["termination_reason"] == ""
    if info["termination_reason"] != "plant_instability":
        assert env.unwrapped.plant.data.warning.number.sum() == 0


@pytest.mark.parametrize("faults", [{"dropout_probability": 0.5}, {"outlier_probability": 0.02, "outlier_magnitude": 0.2}])
def test_sensor_fault_is_survived_or_terminates_with_a_reason(faults):
    env = make("ODQuad-Track-v0", episode_duration=2.0, sensor_noise=faults)
    env.reset(seed=0)
    while True:
        observation, reward, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        assert np.all(np.isfinite(observation)) and np.isfinite(reward)
        if terminated or truncated:
            break
    assert (terminated and info["termination_reason"] in REASONS) or (truncated and not info["termination_reason"])


def test_faults_start_at_their_onset_and_reset_undoes_them():
    env = make(fault_rotor_probability=1.0, fault_rotor_start_range=[0.1, 0.1],
               fault_servo_probability=1.0, fault_servo_stuck_probability=1.0, fault_servo_start_range=[0.1, 0.1])
    plant = env.unwrapped.plant
    nominal = plant.model.actuator_gainprm.copy()
    env.reset(seed=0)
    plan = env.unwrapped.episode.faults
    assert isinstance(plan.rotor, RotorFault) and isinstance(plan.servo, ServoFault)
    onsets = []
    for _ in range(8):
        _, _, _, _, info = env.step(np.zeros(6))
        onsets.append(sorted(info["faults"]))
    # set at the start of the step from t = 0.10 to 0.12 s: first reported at t = 0.12 s
    assert onsets[:6] == [[]] * 5 + [["rotor", "servo"]]
    rotor = plant.rotor_actuator_ids[plan.rotor.rotor]
    assert plant.model.actuator_gainprm[rotor, 0] == pytest.approx(nominal[rotor, 0] * (1.0 - plan.rotor.loss))
    assert plant.joint_locked()[plan.servo.joint]
    _, info = env.reset(seed=0)
    assert info["faults"] == {} and not plant.joint_locked().any()
    assert np.array_equal(plant.model.actuator_gainprm, nominal)


# -------------------------------------------------------------------- soak
def test_short_soak_finds_no_problem():
    from odquad_gym.soak import main

    assert main(["--steps", "300", "--chunk", "25", "--seed", "1", "--episode-duration", "0.3"]) == 0
