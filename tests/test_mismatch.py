"""Model mismatch: sampling, the nominal controller, the latency buffer, off = today's env."""

import gymnasium as gym
import numpy as np
import pytest

import odquad_gym  # noqa: F401
from odquad_gym.fast.loop_kernels import CONSTANTS
from odquad_gym.mismatch import MismatchRanges, sample_mismatch
from odquad_gym.model_kernel import pack_params
from odquad_gym.params import ODQuadParams
from odquad_gym.scenarios.mismatch import NEUTRAL
from odquad_gym.sensors import SensorModel, SensorNoise

ON = {"enabled": True}
NOMINAL_LAG = ODQuadParams.default().motor_time_constant


def _block(**changes):
    env = gym.make("ODQuad-Hover-v0").unwrapped
    ranges = env.config["model_mismatch"]
    block = {key: value.tolist() for key, value in ranges.ranges.items()}
    block.update(enabled=True, probability=1.0, com_offset_max=ranges.com_offset_max, **changes)
    return block


def test_draws_stay_in_their_ranges_and_repeat_for_a_seed():
    block = _block()
    ranges = MismatchRanges.from_dict("model_mismatch", block)
    for seed in range(20):
        m = sample_mismatch(np.random.default_rng(seed), ranges)
        for name in ("mass_scale", "inertia_scale", "thrust_gain", "drag_ratio_scale", "rotor_time_constant",
                     "servo_gain"):
            low, high = block[name]
            assert np.all((getattr(m, name) >= low) & (getattr(m, name) <= high)), name
        assert np.all(np.abs(m.com_offset) <= block["com_offset_max"])
        assert block["mocap_latency"][0] <= m.mocap_latency <= block["mocap_latency"][1]
        assert block["linear_drag"][0] <= m.linear_drag <= block["linear_drag"][1]
    again = sample_mismatch(np.random.default_rng(3), ranges)
    assert again.info() == sample_mismatch(np.random.default_rng(3), ranges).info()
    # a range changes only its own effect: the draws do not depend on the ranges
    narrow = MismatchRanges.from_dict("model_mismatch", {**block, "thrust_gain": [1.0, 1.0]})
    changed = sample_mismatch(np.random.default_rng(3), narrow)
    assert np.array_equal(changed.mass_scale, again.mass_scale) and np.all(changed.thrust_gain == 1.0)


def test_a_mismatch_probability_mixes_nominal_episodes_in_and_keeps_the_drawn_plants_at_one():
    always = gym.make("ODQuad-Hover-v0", model_mismatch=ON)
    mixed = gym.make("ODQuad-Hover-v0", model_mismatch={**ON, "probability": 0.5})
    explicit = gym.make("ODQuad-Hover-v0", model_mismatch={**ON, "probability": 1.0})
    drawn = 0
    for seed in range(40):
        plant = always.reset(seed=seed)[1]["mismatch"]
        assert explicit.reset(seed=seed)[1]["mismatch"] == plant  # probability 1: the plants drawn without the key
        mixed_plant = mixed.reset(seed=seed)[1]["mismatch"]
        drawn += bool(mixed_plant)
        if not mixed_plant:  # a nominal episode: the vehicle the controller knows
            assert np.array_equal(mixed.unwrapped.plant.model.body_mass, gym.make("ODQuad-Hover-v0").unwrapped.plant.model.body_mass)
    assert 10 <= drawn <= 30  # about half of 40
    with pytest.raises(ValueError, match="model_mismatch.probability"):
        gym.make("ODQuad-Hover-v0", model_mismatch={**ON, "probability": 1.5})


def test_env_reset_reproduces_the_episode_plant_and_reports_it():
    env = gym.make("ODQuad-GraspTransport-v0", model_mismatch=ON)
    _, first = env.reset(seed=5)
    masses = env.unwrapped.plant.model.body_mass.copy()
    _, other = env.reset(seed=6)
    _, again = env.reset(seed=5)
    assert first["mismatch"] == again["mismatch"] != other["mismatch"]
    assert np.array_equal(env.unwrapped.plant.model.body_mass, masses)
    assert set(first["mismatch"]) == {"mass_scale", "inertia_scale", "com_offset", "thrust_gain", "drag_ratio_scale",
                                      "rotor_time_constant", "servo_gain", "mocap_latency", "linear_drag"}
    info = env.step(np.zeros(6))[4]
    assert info["mismatch"] == first["mismatch"]


def test_the_controller_and_observer_keep_the_nominal_vehicle():
    nominal = gym.make("ODQuad-GraspTransport-v0").unwrapped
    mismatched = gym.make("ODQuad-GraspTransport-v0", model_mismatch=ON).unwrapped
    nominal.reset(seed=2)
    mismatched.reset(seed=2)
    assert np.array_equal(mismatched.loop.packed_params, pack_params(ODQuadParams.default()))
    for field in CONSTANTS.fields:  # every constant but the sensor group (the episode's latency)
        if field.group != "sensor":
            assert np.array_equal(CONSTANTS.view(mismatched.loop.constants, field.name),
                                  CONSTANTS.view(nominal.loop.constants, field.name)), field.name
    plant, reference = mismatched.plant.model, nominal.plant.model
    assert not np.array_equal(plant.body_mass, reference.body_mass)
    assert not np.array_equal(plant.actuator_gainprm[:, 0], reference.actuator_gainprm[:, 0])
    assert not np.array_equal(plant.actuator_dynprm[:, 0], reference.actuator_dynprm[:, 0])
    assert plant.dof_damping[0] > 0.0 == reference.dof_damping[0]


def test_off_is_todays_env_and_neutral_ranges_are_the_nominal_plant():
    """Off: no draw, the env of v0. On with every effect at its nominal value: the same plant, so the
    same first episode (the mismatch draw comes after every other draw of the reset)."""
    neutral = {"enabled": True, **NEUTRAL, "rotor_time_constant": [NOMINAL_LAG, NOMINAL_LAG]}
    envs = [gym.make("ODQuad-GraspTransport-v0"), gym.make("ODQuad-GraspTransport-v0", model_mismatch=neutral)]
    observations = [env.reset(seed=9)[0] for env in envs]
    assert np.array_equal(*observations)
    rng = np.random.default_rng(0)
    for _ in range(150):
        action = rng.uniform(-0.5, 0.5, 6)
        results = [env.step(action) for env in envs]
        assert np.array_equal(results[0][0], results[1][0]) and results[0][1] == results[1][1]


def test_mismatch_off_draws_nothing_from_the_episode_stream():
    """Off, whatever the ranges: the reset consumes exactly today's draws; on: one more."""
    states = []
    for block in ({}, {"enabled": False, "mass_scale": [0.5, 2.0]}, {"enabled": True}):
        env = gym.make("ODQuad-Track-v0", **({"model_mismatch": block} if block else {}))
        env.reset(seed=3)
        states.append(env.unwrapped.np_random.bit_generator.state["state"])
    assert states[0] == states[1] != states[2]


def test_restore_nominal_undoes_every_effect():
    env = gym.make("ODQuad-GraspTransport-v0", model_mismatch=ON).unwrapped
    plant = env.plant
    names = ("body_mass", "body_inertia", "body_ipos", "actuator_gainprm", "actuator_gear", "actuator_dynprm",
             "dof_damping")
    env.reset(seed=1)
    changed = {name: getattr(plant.model, name).copy() for name in names}
    plant.restore_nominal()
    for name in names:
        assert np.array_equal(getattr(plant.model, name), plant._nominal[name]), name
    assert any(not np.array_equal(changed[name], plant._nominal[name]) for name in names)


def test_the_latency_buffer_delays_the_pose_by_whole_samples():
    dt = 1e-3
    noise = SensorNoise(0.0, 0.0, 0.0, 0.0, 0.0, 1e6, pose_latency=0.004)
    sensor = SensorModel(noise, dt, np.random.default_rng(0))
    assert sensor.latency_samples == 4
    truth = [(np.concatenate([[k, -k, 2 * k], np.full(3, 0.01 * k), [0.0, 0.0]]), np.full(8, float(k)))
             for k in range(12)]
    measured = [sensor.reset(*truth[0]) if k == 0 else sensor.measure(*truth[k]) for k in range(12)]
    for k, m in enumerate(measured):
        delayed = max(k - 4, 0)
        assert np.array_equal(m.q[0:3], truth[delayed][0][0:3])  # the first samples repeat the start
        assert np.allclose(m.q[3:6], truth[delayed][0][3:6])
        assert np.array_equal(m.qd[0:3], truth[delayed][1][0:3])
        assert np.array_equal(m.q[6:8], truth[k][0][6:8])  # encoders: not delayed


@pytest.mark.parametrize("block, key", [
    ({"mass_scale": [1.2, 1.0]}, "model_mismatch.mass_scale"),
    ({"mocap_latency": [0.0, 0.2]}, "model_mismatch.mocap_latency"),
    ({"enabled": "yes"}, "model_mismatch.enabled"),
    ({"not_a_key": 1}, "model_mismatch"),
    ({"com_offset_max": -0.01}, "model_mismatch.com_offset_max"),
])
def test_a_bad_block_is_a_value_error_naming_the_key(block, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        gym.make("ODQuad-Hover-v0", model_mismatch=block)


def test_the_vector_env_reports_each_envs_plant():
    vector = gym.make_vec("ODQuad-Hover-v0", num_envs=3, model_mismatch=ON)
    _, infos = vector.reset(seed=4)
    single = [gym.make("ODQuad-Hover-v0", model_mismatch=ON).reset(seed=4 + e)[1]["mismatch"] for e in range(3)]
    assert list(infos["mismatch"]) == single
