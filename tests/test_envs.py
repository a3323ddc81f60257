"""Gymnasium environments: API checkers, determinism, reward bookkeeping, baseline equivalence, config errors.

Episodes are kept short (``episode_duration`` overrides, a handful of policy steps):
each policy step is 20 control steps of the 1 kHz closed loop.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import odquad_gym
from odquad_gym.envs.action_modes import ATTITUDE_ERROR, ResidualActionMode
from odquad_gym.envs.odquad_env import ODQuadEnv
from odquad_gym.envs.reward import REWARD_TERMS
from odquad_gym.fast.closed_loop import build_loop
from odquad_gym.fast.loop_kernels import MODE_BASELINE, MODE_CORRECTION
from odquad_gym.rotations import rpy_to_matrix
from odquad_gym.trajectories import Hover

IDS = list(odquad_gym.ENVIRONMENTS)
MODES = ["residual", "full"]
SHORT = {"episode_duration": 1.0}


def make(env_id: str, mode: str = "residual", **overrides) -> gym.Env:
    return gym.make(env_id, action_mode=mode, **{**SHORT, **overrides})


def rollout(env: gym.Env, seed: int, actions: np.ndarray):
    observation, _ = env.reset(seed=seed)
    observations, rewards, infos = [observation], [], []
    for action in actions:
        observation, reward, terminated, truncated, info = env.step(action)
        observations.append(observation)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), infos


# ------------------------------------------------------------------ checkers
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", IDS)
def test_env_checkers_pass_without_warnings(env_id, mode):
    """gymnasium's and SB3's check_env, every warning (deprecations included) an error."""
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make(env_id, mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # gymnasium's render check makes every declared mode, "human" too, which needs a
        # display: rgb_array is checked in test_rgb_array_render_has_the_configured_size
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_registry_matches_config():
    for env_id, (task, duration) in odquad_gym.ENVIRONMENTS.items():
        for id_, mode in ((env_id, "residual"), (odquad_gym.full_action_id(env_id), "full")):
            rate = odquad_gym.POLICY_RATE_HZ[mode]
            env = gym.make(id_)
            spec = gym.spec(id_)
            assert spec.entry_point == "odquad_gym.envs.odquad_env:ODQuadEnv"
            assert spec.kwargs == {"task": task, "action_mode": mode, "env_id": id_}
            assert env.unwrapped.episode_duration == pytest.approx(duration)
            assert spec.max_episode_steps == env.unwrapped.max_episode_steps == round(duration * rate)
            assert env.unwrapped.dt == pytest.approx(1.0 / rate)
            assert env.metadata["render_fps"] == rate
            env.close()
    assert odquad_gym.POLICY_RATE_HZ == {"residual": 50, "full": 500}


def test_policy_rate_defaults_to_the_action_modes_and_an_explicit_rate_wins():
    full = gym.make("ODQuad-Hover-Full-v0").unwrapped
    assert full.policy_rate_hz == full.config["policy_rate_hz"] == 500
    assert full.control_steps_per_action == 2
    chosen = gym.make("ODQuad-Hover-Full-v0", policy_rate_hz=250).unwrapped
    assert chosen.policy_rate_hz == 250 and chosen.max_episode_steps == 2500
    residual = gym.make("ODQuad-Hover-v0").unwrapped
    assert residual.policy_rate_hz == 50 and residual.action_mode.name == "residual"


def test_a_time_limit_shorter_than_the_episode_warns_in_the_vector_env_and_stops_a_run():
    from agents.ppo import make_env

    short = r"TimeLimit \(500 steps\) ends episodes before their 1000 steps"
    with pytest.warns(UserWarning, match=short):  # the residual id's 500 steps for a 20 s episode
        gym.make_vec("ODQuad-Hover-v0", num_envs=2, episode_duration=20.0).close()
    with pytest.raises(ValueError, match=r"max_episode_steps: the TimeLimit \(5000 steps\) ends episodes before"):
        make_env("ODQuad-Hover-Full-v0", "full", {"policy_rate_hz": 1000})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym.make_vec("ODQuad-Hover-Full-v0", num_envs=2).close()
        gym.make_vec("ODQuad-Hover-v0", num_envs=2).close()
    assert make_env("ODQuad-Hover-v0", "full", max_episode_steps=5000).unwrapped.max_episode_steps == 5000
    # agents names the task and the mode: the residual id's task with full actions is the Full id
    assert make_env("ODQuad-Hover-v0", "full").spec.id == "ODQuad-Hover-Full-v0"
    assert make_env("ODQuad-Hover-Full-v0", "residual").spec.id == "ODQuad-Hover-v0"
    assert make_env("ODQuad-Hover-Full-v0", "full").unwrapped.policy_rate_hz == 500


def test_docstring_documents_the_layout():
    env = make("ODQuad-Hover-v0")
    layout = env.unwrapped.layout
    assert layout.size == env.observation_space.shape[0] == 44
    for name, window in layout.slices.items():
        assert f"{window.start}-{window.stop - 1}" in ODQuadEnv.__doc__
        assert name in ODQuadEnv.__doc__
    assert layout.slices["pos_error"] == slice(0, 3)


def test_package_import_does_not_load_mujoco():
    code = "import sys, odquad_gym; assert 'mujoco' not in sys.modules, 'mujoco imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_observation_comes_from_measurements():
    noiseless = {"position_std": 0.0, "attitude_std": 0.0, "linear_velocity_std": 0.0,
                 "angular_velocity_std": 0.0, "joint_angle_std": 0.0}
    for noise, exact in ((noiseless, True), ({}, False)):
        env = make("ODQuad-Hover-v0", sensor_noise=noise)
        env.reset(seed=0)
        observation, _, _, _, info = env.step(np.zeros(6))
        layout = env.unwrapped.layout
        measured = observation[layout.slices["pos_error"]] * 0.2
        q, _ = env.unwrapped.plant.state()
        true = rpy_to_matrix(q[3:6]).T @ info["pos_error"]
        assert np.allclose(measured, true, atol=1e-6) == exact


# ------------------------------------------------------------- determinism
def random_actions(seed: int, steps: int = 8) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (steps, 6)).astype(np.float32)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_gives_the_same_episode(env_id, mode):
    actions = random_actions(0)
    obs_a, rew_a, _ = rollout(make(env_id, mode), 11, actions)
    obs_b, rew_b, _ = rollout(make(env_id, mode), 11, actions)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    obs_c, _, _ = rollout(make(env_id, mode), 12, actions[:1])
    assert not np.array_equal(obs_a[:2], obs_c)


FAULTS_ON = {  # every fault at once, from the first step: the model edits must be undone at reset
    "fault_rotor_probability": 1.0, "fault_rotor_start_range": [0.0, 0.1],
    "fault_servo_probability": 1.0, "fault_servo_start_range": [0.0, 0.1],
    "gust_probability": 1.0, "gust_force_max": 5.0,
}


@pytest.mark.parametrize("env_id", IDS)
def test_reset_seed_reproduces_the_episode_on_a_used_env(env_id):
    """A used env (other episodes, faults, a grasp attempt) replays a seed like a fresh one."""
    overrides = dict(FAULTS_ON, **({"fault_object_probability": 1.0} if "Grasp" in env_id else {}))
    actions = random_actions(1)
    fresh = rollout(make(env_id, **overrides), 4, actions)
    used = make(env_id, **overrides)
    for seed in (1, 2):
        rollout(used, seed, random_actions(seed, 30))
    again = rollout(used, 4, actions)
    np.testing.assert_array_equal(fresh[0], again[0])
    np.testing.assert_array_equal(fresh[1], again[1])
    assert [i["faults"] for i in fresh[2]] == [i["faults"] for i in again[2]]


def test_make_vec_sync_is_seeded_and_deterministic():
    def episode():
        envs = gym.make_vec("ODQuad-Hover-v0", num_envs=2, vectorization_mode="sync", episode_duration=0.1)
        observations = [envs.reset(seed=0)[0]]
        rewards = []
        for action in random_actions(2, 8):  # past the 5-step episode: autoreset included
            observation, reward, _, _, _ = envs.step(np.stack([action, -action]))
            observations.append(observation)
            rewards.append(reward)
        envs.close()
        return np.array(observations), np.array(rewards)

    first, second = episode(), episode()
    assert first[0].shape == (9, 2, 44) and first[1].shape == (8, 2)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert not np.array_equal(first[0][:, 0], first[0][:, 1])  # the sub-envs get different seeds


@pytest.mark.parametrize("env_id", IDS)
def test_pickled_env_continues_identically(env_id):
    """What SubprocVecEnv relies on: a pickled copy (render_mode set, no renderer yet) steps the same."""
    env = make(env_id, render_mode="rgb_array")
    env.reset(seed=2)
    env.step(np.zeros(6))
    clone = pickle.loads(pickle.dumps(env))
    for action in random_actions(3, 4):
        a, b = env.step(action), clone.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", IDS)
def test_reward_is_the_sum_of_its_terms(env_id, mode):
    _, rewards, infos = rollout(make(env_id, mode), 3, random_actions(4, 6))
    for reward, info in zip(rewards, infos):
        assert set(info["reward_terms"]) == set(REWARD_TERMS)
        assert reward == sum(info["reward_terms"].values())


@pytest.mark.parametrize("env_id", IDS)
def test_info_has_the_documented_entries(env_id):
    _, _, infos = rollout(make(env_id), 3, random_actions(5, 2))
    shapes = {"pos_error": (3,), "att_error": (3,), "joint_error": (2,), "wrench_true": (6,),
              "wrench_estimate": (6,), "baseline_action": (6,), "applied_action": (6,)}
    for info in infos:
        assert {key: np.shape(info[key]) for key in shapes} == shapes
        assert isinstance(info["time"], float) and isinstance(info["termination_reason"], str)
        assert isinstance(info["faults"], dict) and isinstance(info["grasped"], bool)


# ----------------------------------------------------- baseline equivalence
# policy steps: the grasp-transport run goes past the grasp (9.5 s), where the env also
# reads the weld force (an extra mj_forward per step) for info["wrench_true"]
ZERO_RESIDUAL_STEPS = {"ODQuad-Hover-v0": 25, "ODQuad-Track-v0": 25, "ODQuad-GraspTransport-v0": 500}


@pytest.mark.parametrize("env_id", IDS)
def test_zero_residual_is_the_closed_loop_bit_for_bit(env_id):
    """All-zero actions fly the same trajectory as the closed loop run directly, step by step."""
    policy_steps = ZERO_RESIDUAL_STEPS[env_id]
    env = gym.make(env_id, action_mode="residual")
    env.reset(seed=5)
    unwrapped = env.unwrapped
    setup = unwrapped.episode
    flown = []
    for _ in range(policy_steps):
        env.step(np.zeros(6, dtype=np.float32))
        flown.append(unwrapped.plant.data.qpos.tobytes() + unwrapped.plant.data.qvel.tobytes())

    # the same episode, run by a loop built without the env (scenario builder)
    loop = build_loop(
        setup.trajectory, setup.sensor_seed, scene=unwrapped.scene, grasp_rule=setup.grasp_rule,
        noise=unwrapped.config["sensor_noise"], fast=True,
    )  # the env's loop; tests/test_fast_loop.py holds it equal to the Python ClosedLoop
    setup.configure_model(loop.plant)
    loop.reset(setup.initial_q, setup.initial_qd)
    setup.place_objects(loop.plant)
    direct = []
    for _ in range(policy_steps):
        loop.plant.set_platform_disturbance(setup.wind.force(loop.time))
        loop.run(unwrapped.control_steps_per_action, correction=None)
        direct.append(loop.plant.data.qpos.tobytes() + loop.plant.data.qvel.tobytes())
    assert flown == direct
    if env_id == "ODQuad-GraspTransport-v0":
        assert unwrapped.plant.grasped


def test_nonzero_residual_changes_the_flight():
    env = make("ODQuad-Hover-v0")
    zero = rollout(env, 5, np.zeros((10, 6), np.float32))[0]
    pushed = rollout(env, 5, np.full((10, 6), 0.5, np.float32))[0]
    assert not np.array_equal(zero, pushed)


def test_the_servo_scale_changes_only_the_servo_correction():
    """residual_servo_scale scales the servo torques' residual (null: residual_scale), never the rotors'."""
    default, smaller = make("ODQuad-Hover-v0"), make("ODQuad-Hover-v0", residual_servo_scale=0.02)
    gain, small_gain = default.unwrapped.action_mode.gain, smaller.unwrapped.action_mode.gain
    np.testing.assert_array_equal(small_gain[:4], gain[:4])
    np.testing.assert_allclose(small_gain[4:], gain[4:] * 0.02 / default.unwrapped.config["residual_scale"])
    rotors_only = np.tile(np.array([0.5, -0.5, 0.5, -0.5, 0.0, 0.0], np.float32), (10, 1))
    assert np.array_equal(rollout(default, 5, rotors_only)[0], rollout(smaller, 5, rotors_only)[0])
    servos = np.tile(np.array([0.0, 0.0, 0.0, 0.0, 1.0, -1.0], np.float32), (10, 1))
    assert not np.array_equal(rollout(default, 5, servos)[0], rollout(smaller, 5, servos)[0])


def test_the_residual_filter_low_passes_the_action_and_restarts_at_reset():
    """residual_filter_time_constant tau: one first-order step per policy period, from 0 at reset."""
    tau = 0.1
    env = make("ODQuad-Hover-v0", residual_filter_time_constant=tau)
    mode, period = env.unwrapped.action_mode, env.unwrapped.dt
    step = 1.0 - np.exp(-period / tau)
    ones = np.ones(6)
    for episode in range(2):  # the second episode starts from 0 again
        env.reset(seed=episode)
        for k in range(1, 4):
            _, correction = mode.loop_input(ones)
            np.testing.assert_allclose(correction, mode.gain * (1.0 - (1.0 - step) ** k))
    _, after_zero = mode.loop_input(np.zeros(6))  # a zero action decays the filtered residual, no jump to 0
    assert np.all(after_zero > 0)
    unfiltered = make("ODQuad-Hover-v0").unwrapped.action_mode
    np.testing.assert_array_equal(unfiltered.loop_input(ones)[1], unfiltered.gain)
    pushed = np.full((10, 6), 0.5, np.float32)
    assert not np.array_equal(rollout(env, 5, pushed)[0], rollout(make("ODQuad-Hover-v0"), 5, pushed)[0])


def test_the_residual_deadband_is_the_baseline_inside_and_continuous_beyond():
    """residual_deadband d: an action within +-d is the baseline bit for bit (in every world of a batch), beyond
    it each entry is sign(a) (|a| - d) / (1 - d) of the gain, reaching the full gain at |a| = 1."""
    d = 0.2
    env = make("ODQuad-Hover-v0", residual_deadband=d)
    mode = env.unwrapped.action_mode
    inside = np.array([0.2, -0.2, 0.1, 0.0, -0.15, 0.05])
    assert mode.loop_input(inside) == (MODE_BASELINE, pytest.approx(np.zeros(6)))
    action = np.array([1.0, -1.0, 0.6, -0.3, 0.2, 0.21])
    _, correction = mode.loop_input(action)
    np.testing.assert_allclose(correction, mode.gain * np.sign(action) * np.maximum(np.abs(action) - d, 0) / (1 - d))
    modes, inputs = mode.loop_inputs(np.stack([inside, action]), np.arange(2))
    assert modes.tolist() == [MODE_BASELINE, MODE_CORRECTION] and not inputs[0].any()
    # inside the band: the same flight as the zero residual (the observation differs in its last-action block only)
    small = np.full((10, 6), 0.1, np.float32)
    gated, baseline = rollout(env, 5, small)[2], rollout(make("ODQuad-Hover-v0"), 5, np.zeros((10, 6)))[2]
    for key in ("applied_action", "pos_error", "att_error"):
        np.testing.assert_array_equal([info[key] for info in gated], [info[key] for info in baseline])
    with pytest.raises(ValueError, match="residual_deadband"):
        make("ODQuad-Hover-v0", residual_deadband=1.0)


def test_the_residual_shield_hands_large_errors_to_the_controller_and_holds():
    """residual_shield_*: above a threshold of the measured error the period is the baseline bit for bit, for the
    tripping period and shield_hold s after; below every threshold the residual acts as without a shield."""
    pushed = np.full((20, 6), 0.5, np.float32)
    free = rollout(make("ODQuad-Hover-v0"), 4, pushed)
    wide = rollout(make("ODQuad-Hover-v0", residual_shield_attitude_deg=179.0, residual_shield_position=99.0), 4, pushed)
    for key in ("applied_action", "pos_error", "att_error"):
        np.testing.assert_array_equal([i[key] for i in wide[2]], [i[key] for i in free[2]])
    assert not any(i["shielded"] for i in wide[2])
    # a threshold every measured error exceeds: the controller flies every period, the residual reaches nothing
    always = rollout(make("ODQuad-Hover-v0", residual_shield_position=1e-9), 4, pushed)
    baseline = rollout(make("ODQuad-Hover-v0"), 4, np.zeros((20, 6)))
    assert all(i["shielded"] for i in always[2])
    for key in ("applied_action", "pos_error", "att_error"):
        np.testing.assert_array_equal([i[key] for i in always[2]], [i[key] for i in baseline[2]])
    # the hold, per world of a batch: world 0 trips once, world 1 never; hold 0.1 s = 5 periods of 20 ms
    env = make("ODQuad-Hover-v0", residual_shield_attitude_deg=5.0, residual_shield_hold=0.1)
    assert env.unwrapped.action_mode.shield_hold_periods == round(0.1 / env.unwrapped.dt) == 5
    mode = ResidualActionMode(0.1, np.zeros(6), np.ones(6), policy_period=env.unwrapped.dt, num_worlds=2,
                              shield_attitude=np.radians(5.0), shield_hold=0.1)
    window, scale = ATTITUDE_ERROR
    calm = np.zeros((2, env.observation_space.shape[0]), np.float32)
    large = calm.copy()
    large[0, window] = np.radians(6.0) / scale / np.sqrt(3.0) + 1e-3  # a 6 deg norm in world 0
    actions, rows = np.full((2, 6), 0.5), np.arange(2)
    seen = [mode.loop_inputs(actions, rows, large if k == 0 else calm)[0].tolist() for k in range(8)]
    held = mode.shield_hold_periods
    assert seen[: held + 1] == [[MODE_BASELINE, MODE_CORRECTION]] * (held + 1)
    assert seen[held + 1:] == [[MODE_CORRECTION, MODE_CORRECTION]] * (8 - held - 1)
    mode.loop_inputs(actions, rows, large)
    mode.reset(np.array([0]))  # a new episode reopens the shield
    assert mode.loop_inputs(actions, rows, calm)[0].tolist() == [MODE_CORRECTION, MODE_CORRECTION]
    with pytest.raises(ValueError, match="residual_shield_attitude_deg"):
        make("ODQuad-Hover-v0", residual_shield_attitude_deg=-1.0)


# ---------------------------------------------------------------- actions
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", IDS)
def test_extreme_actions_stay_inside_actuator_limits(env_id, mode):
    env = make(env_id, mode)
    loop = env.unwrapped.loop
    env.reset(seed=0)
    for value in (1.0, -1.0, 1.0, 7.5, -3.0):
        _, _, terminated, _, info = env.step(np.full(6, value, dtype=np.float32))
        applied = info["applied_action"]
        assert np.all(applied >= loop.actuator_lower) and np.all(applied <= loop.actuator_upper)
        if mode == "full":
            np.testing.assert_array_equal(applied, loop.actuator_upper if value > 0 else loop.actuator_lower)
        if terminated:
            env.reset(seed=1)


@pytest.mark.parametrize("bad", [np.full(6, np.nan), np.array([0, 0, np.inf, 0, 0, 0]), [0, 0, 0, 0, 0, -np.inf]])
def test_non_finite_action_raises(bad):
    env = make("ODQuad-Hover-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action: values must be finite"):
        env.unwrapped.step(bad)


@pytest.mark.parametrize("bad, shape", [(np.zeros(5), r"\(5,\)"), (np.zeros((1, 6)), r"\(1, 6\)"), (0.5, r"\(\)")])
def test_wrongly_shaped_action_raises_with_the_shape(bad, shape):
    env = make("ODQuad-Hover-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=rf"action: expected shape \(6,\), got shape {shape}"):
        env.unwrapped.step(bad)


def test_non_numeric_action_raises():
    env = make("ODQuad-Hover-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action: expected 6 numbers"):
        env.unwrapped.step("go")


@pytest.mark.parametrize(
    "hover_point, reason",
    [((0.0, 0.0, 0.8), "collision"), ((2.0, 0.0, 1.8), "position_error")],  # above the table / in the open
)
def test_thrust_cut_terminates(hover_point, reason):
    env = make("ODQuad-Hover-v0", "full", trajectory=Hover(hover_point), wind_force_max=0.0, gust_force_max=0.0)
    env.reset(seed=0)
    no_thrust = np.array([-1, -1, -1, -1, 0, 0], dtype=np.float32)  # 0 N per rotor, 0 N m per servo
    for _ in range(round(1.0 / env.unwrapped.dt)):  # 1 s: a fall from 0.8 m takes 0.4 s
        _, _, terminated, truncated, info = env.step(no_thrust)
        if terminated:
            break
    assert terminated and not truncated
    assert info["termination_reason"] == reason


def test_plant_instability_terminates_then_needs_reset(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to ./MUJOCO_LOG.TXT
    env = make("ODQuad-Hover-v0")
    env.reset(seed=0)
    env.unwrapped.plant.data.qvel[0] = np.nan  # MuJoCo warns (BADQVEL) in the next step
    _, _, terminated, truncated, info = env.step(np.zeros(6))
    assert terminated and not truncated and info["termination_reason"] == "plant_instability"
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.zeros(6))


def test_time_limit_truncates_at_episode_duration():
    env = make("ODQuad-Hover-v0", episode_duration=0.1)
    env.reset(seed=0)
    flags = [env.step(np.zeros(6))[3] for _ in range(5)]
    assert flags == [False, False, False, False, True]


# ---------------------------------------------------------------- config
def test_unknown_override_is_named():
    with pytest.raises(ValueError, match="unknown key 'residual_scal'.*allowed keys"):
        gym.make("ODQuad-Hover-v0", residual_scal=0.2)
    with pytest.raises(ValueError, match="object_mass_range"):
        gym.make("ODQuad-Hover-v0", object_mass_range=[0.2, 0.5])  # a grasp-transport key only


@pytest.mark.parametrize(
    "override, message",
    [
        ({"residual_scale": 2.0}, r"residual_scale: 2.0 is outside the allowed range \(0.0, 1.0\]"),
        ({"policy_rate_hz": 30}, "must divide"),
        ({"max_attitude_error_deg": -5.0}, "outside the allowed range"),
        ({"sensor_noise": {"position_std": -1.0}}, "position_std"),
        ({"hover_position_low": [0.0, 0.0, 2.0]}, "hover_position_low"),
        ({"render_width": 5000}, "render_width"),
    ],
)
def test_out_of_range_override_raises(override, message):
    with pytest.raises(ValueError, match=message):
        gym.make("ODQuad-Hover-v0", **override)


def test_bad_mode_and_trajectory_raise():
    with pytest.raises(ValueError, match="action_mode"):
        gym.make("ODQuad-Hover-v0", action_mode="torque")
    with pytest.raises(ValueError, match="trajectory"):
        gym.make("ODQuad-Hover-v0", trajectory=3)
    env = make("ODQuad-Track-v0", trajectory=lambda t: (np.zeros(3),) * 5)
    with pytest.raises(ValueError, match="6 arrays"):
        env.reset(seed=0)


def test_user_trajectory_is_flown():
    env = make("ODQuad-Hover-v0", trajectory=Hover([0.2, -0.1, 1.3], [0.0, 0.0, 0.5]))
    env.reset(seed=0)
    for _ in range(5):
        _, _, terminated, _, info = env.step(np.zeros(6))
    assert not terminated
    assert np.linalg.norm(info["pos_error"]) < 0.2


def test_grasp_task_randomizes_the_object():
    env = make("ODQuad-GraspTransport-v0")
    masses = []
    for seed in range(3):
        env.reset(seed=seed)
        task = env.unwrapped.episode.task
        assert 0.2 <= task.object_mass <= 1.0
        assert np.all(np.abs(task.object_com_offset) <= [0.03, 0.03, 0.02])
        masses.append(env.unwrapped.plant.model.body_mass[env.unwrapped.plant.model.body("object").id])
    assert len(set(masses)) == 3


# -------------------------------------------------------------- rendering
def test_rgb_array_render_has_the_configured_size():
    try:
        env = make("ODQuad-GraspTransport-v0", render_mode="rgb_array", render_width=160, render_height=120)
        env.reset(seed=0)
        image = env.render()
    except RuntimeError as error:
        if "offscreen renderer" in str(error):
            pytest.skip(f"no OpenGL backend for MuJoCo on this machine: {error}")
        raise
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert image.std() > 0  # not a blank frame
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env_render_passive_checker(env.unwrapped)
    env.close()


def test_human_render_without_display_raises_clearly(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(RuntimeError, match="needs a display"):
        gym.make("ODQuad-Hover-v0", render_mode="human")


def _record_or_skip(*args, **kwargs):
    from odquad_gym.envs.record import record

    try:
        return record(*args, progress_bar=False, **kwargs)
    except RuntimeError as error:
        if "offscreen renderer" in str(error):
            pytest.skip(f"no OpenGL backend for MuJoCo on this machine: {error}")
        raise


@pytest.mark.integration  # the record script end to end (the MP4 through ffmpeg)
def test_record_script_writes_a_gif(tmp_path):
    frames = _record_or_skip("ODQuad-Hover-v0", tmp_path / "episode.gif", seconds=0.1, every=1, width=64, height=48)
    from PIL import Image

    with Image.open(tmp_path / "episode.gif") as image:
        assert image.size == (64, 48) and image.n_frames == frames == 6


@pytest.mark.integration  # the record script end to end (the MP4 through ffmpeg)
def test_record_script_writes_an_mp4_with_every_policy_step(tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "episode.mp4"
    frames = _record_or_skip("ODQuad-Hover-v0", out, seconds=0.2, width=64, height=48)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)  # the first item is the stream's metadata
    decoded = sum(1 for _ in reader)
    assert tuple(meta["size"]) == (64, 48) and meta["fps"] == pytest.approx(50.0)
    assert decoded == frames == 11  # the reset frame and one per policy step (0.2 s at 50 Hz)


def test_rendered_floor_has_no_shadow_speckles():
    """The floor behind the vehicle is plain checker: no near-black texels of the floor shadowing itself.

    With MuJoCo's default shadow box (shadowclip 1) this band has black speckles (7 such pixels on this
    machine at reset, many more later in the episode, as the README's image had); plant/mjcf.py's SHADOW_CLIP
    removes them."""
    env = gym.make("ODQuad-GraspTransport-v0", action_mode="residual", render_mode="rgb_array",
                   render_width=400, render_height=260)
    env.reset(seed=0)
    try:
        image = env.render().astype(int)
    except RuntimeError as error:
        if "offscreen renderer" in str(error):
            pytest.skip(f"no OpenGL backend for MuJoCo on this machine: {error}")
        raise
    finally:
        env.close()
    floor_band = image[40:100]  # rows below the horizon and above the vehicle, table and object: floor only
    dark = floor_band.max(axis=2) < 60  # the checker squares are ~100-140 in every channel
    assert floor_band.mean() > 100 and dark.sum() == 0


def test_record_refuses_an_unknown_format_before_rendering(tmp_path):
    from odquad_gym.envs.record import record

    with pytest.raises(ValueError, match="ending in one of"):
        record("ODQuad-Hover-v0", tmp_path / "episode.avi", seconds=0.1)


def test_the_envs_page_is_the_generated_reference_of_every_id():
    """docs/envs.md is `python -m odquad_gym.envs.reference --out docs/envs.md`: every registered
    id with its spaces, rates and episode length, and the class docstring (the spec)."""
    from pathlib import Path

    from odquad_gym.envs import reference

    page = (Path(__file__).resolve().parent.parent / "docs" / "envs.md").read_text()
    assert page == reference.render(), "docs/envs.md is stale: python -m odquad_gym.envs.reference --out docs/envs.md"
    assert all(f"`{env_id}`" in page for env_id in reference.registered_ids()) and len(reference.registered_ids()) == 6


def test_the_readme_quick_api_runs_as_written(capsys):
    """The README's quick API is a script that runs in seconds; here it runs verbatim."""
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    section = readme[readme.index("## Quick API"):]
    code = re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)
    exec(compile(code, "README.md quick API", "exec"), {})  # noqa: S102 - the README's own code
    printed = capsys.readouterr().out
    assert "(44,)" in printed and "(4, 44)" in printed
