"""Environment configuration: ``configs/env/<task>.yaml`` plus keyword overrides, validated.

Every key of an env file is a *top-level* key; ``gym.make(id, **overrides)`` replaces
any of them (the mappings ``sensor_noise`` and ``model_mismatch`` are merged key by key). Validation
happens on construction:

* an unknown key raises ``ValueError`` naming it and listing the allowed keys;
* a value outside its range raises ``ValueError`` giving the range (the messages of
  :mod:`odquad_gym.config`).

The schema below is the single list of keys; the YAML files carry the defaults and the
units (one key per line). Keys shared by every task are in :data:`COMMON_SCHEMA`; each
task adds its own (``odquad_gym.tasks``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from odquad_gym.config import (
    CONFIG_DIR,
    Validator,
    as_int,
    boolean,
    check_keys,
    choice,
    integer,
    interval,
    load_yaml,
    number,
    optional,
    quote,
)
from odquad_gym.control.config import ControllerConfig
from odquad_gym.mismatch import KEYS as MISMATCH_KEYS
from odquad_gym.mismatch import model_mismatch
from odquad_gym.sensors import SensorNoise

ENV_CONFIG_DIR = CONFIG_DIR / "env"
CONTROL_RATE_HZ = 1000  # physics and inner controller (plant timestep 1e-3 s)

# Nyquist frequency of the 1 kHz sensor samples: a joint-rate filter cut-off at or above it
# does not filter (its discretization aliases).
SENSOR_NYQUIST_HZ = CONTROL_RATE_HZ / 2
MAX_OBSERVATION_HISTORY = 32  # policy steps: 0.64 s at 50 Hz, room for a 0.5-s window (25 steps)


# ----------------------------------------------------------------- env-specific validators
def policy_rate(key: str, value: Any) -> int:
    rate = as_int(key, value, 1, CONTROL_RATE_HZ)
    if CONTROL_RATE_HZ % rate:
        divisors = [d for d in range(1, CONTROL_RATE_HZ + 1) if CONTROL_RATE_HZ % d == 0]
        raise ValueError(f"{key}: {rate} Hz must divide the {CONTROL_RATE_HZ} Hz control rate; allowed: {divisors}")
    return rate


def sensor_noise(key: str, value: Any) -> SensorNoise:
    if not isinstance(value, Mapping):
        raise ValueError(f"{key}: expected a mapping of SensorNoise fields, got {quote(value)}")
    noise = SensorNoise.from_dict(dict(value), where=key)
    if noise.joint_rate_cutoff_hz >= SENSOR_NYQUIST_HZ:
        raise ValueError(
            f"{key}.joint_rate_cutoff_hz: {noise.joint_rate_cutoff_hz} Hz is not below the Nyquist frequency "
            f"{SENSOR_NYQUIST_HZ} Hz of the {CONTROL_RATE_HZ} Hz sensor samples"
        )
    return noise


def controller_settings(key: str, value: Any) -> ControllerConfig:
    """Overrides of ``configs/controller/paper.yaml`` (nested keys), merged into its defaults."""
    return ControllerConfig.default_with({} if value is None else value, where=key)


# ----------------------------------------------------------------- schema
COMMON_SCHEMA: dict[str, Validator] = {
    # timing
    "policy_rate_hz": optional(policy_rate),  # None: the action mode's (odquad_gym.POLICY_RATE_HZ)
    "episode_duration": optional(number(0.0, 3600.0, low_open=True)),
    # vehicle, controller, sensors
    "motor_lag": boolean(),
    "wrench_compensation": boolean(),
    "controller": controller_settings,
    "sensor_noise": sensor_noise,
    "model_mismatch": model_mismatch,
    # actions
    "residual_scale": number(0.0, 1.0, low_open=True),
    "residual_servo_scale": optional(number(0.0, 1.0, low_open=True)),  # null: residual_scale
    "residual_filter_time_constant": number(0.0, 10.0),  # s, first-order low-pass of the residual; 0: off
    "residual_deadband": number(0.0, 1.0, high_open=True),  # of the action range: an entry with |a| <= it is the baseline; 0: off
    # the run-time shield (action_modes.ResidualActionMode): the controller alone while a measured error is large
    "residual_shield_attitude_deg": number(0.0, 180.0),  # deg; 0: off
    "residual_shield_position": number(0.0, 100.0),  # m; 0: off
    "residual_shield_hold": number(0.0, 3600.0),  # s after the last observation over a threshold
    # observation
    "lookahead": number(0.0, 10.0),
    "observation_clip": number(1.0, 1e6),
    # observations stacked per policy step, newest first (1: off); the reset observation fills the rest
    "observation_history": integer(1, MAX_OBSERVATION_HISTORY),
    # randomization at reset
    "initial_position_offset": number(0.0, 0.5),
    "initial_attitude_offset_deg": number(0.0, 20.0),
    "initial_offset_sampling": choice("uniform", "extreme"),
    "joint_friction_range": interval(0.0, 1.0),
    "sensor_noise_scale_range": interval(0.0, 10.0),
    "wind_force_max": number(0.0, 20.0),
    "gust_force_max": number(0.0, 20.0),
    "gust_probability": number(0.0, 1.0),
    "gust_duration": number(0.0, 60.0),
    # faults (odquad_gym.faults; off by default)
    "fault_rotor_probability": number(0.0, 1.0),
    "fault_rotor_loss_range": interval(0.0, 1.0),
    "fault_rotor_start_range": interval(0.0, 3600.0),
    "fault_servo_probability": number(0.0, 1.0),
    "fault_servo_stuck_probability": number(0.0, 1.0),
    "fault_servo_strength_range": interval(0.0, 1.0),
    "fault_servo_start_range": interval(0.0, 3600.0),
    # reward
    "reward_position_weight": number(0.0, 100.0),
    "reward_position_scale": number(0.0, 10.0, low_open=True),
    "reward_attitude_weight": number(0.0, 100.0),
    "reward_attitude_scale_deg": number(0.0, 180.0, low_open=True),
    "reward_joint_weight": number(0.0, 100.0),
    "reward_joint_scale_deg": number(0.0, 90.0, low_open=True),
    "reward_effort_weight": number(0.0, 100.0),
    "reward_action_rate_weight": number(0.0, 100.0),
    "reward_action_size_weight": number(0.0, 100.0),
    "reward_alive_bonus": number(0.0, 100.0),
    "reward_termination_penalty": number(0.0, 1e4),
    # termination
    "max_position_error": number(0.0, 100.0, low_open=True),
    "max_attitude_error_deg": number(0.0, 180.0, low_open=True),
    "min_height": number(-10.0, 10.0),
    "terminate_on_collision": boolean(),
    # rendering (the scene's offscreen buffer is 1280 x 960)
    "render_width": integer(16, 1280),
    "render_height": integer(16, 960),
    "render_camera": choice("tracking", "fixed"),
}


def load_env_config(
    name: str, task_schema: Mapping[str, Validator], overrides: Mapping[str, Any], where: str
) -> dict[str, Any]:
    """Defaults from ``configs/env/<name>.yaml``, then ``overrides``; every value validated.

    Returns a plain dict: floats, ints, bools, read-only arrays, a :class:`SensorNoise`.
    """
    schema = {**COMMON_SCHEMA, **task_schema}
    path = ENV_CONFIG_DIR / f"{name}.yaml"
    raw = load_yaml(path)
    check_keys(raw, schema, str(path), required=schema)
    check_keys(overrides, schema, f"{where} config override")
    merged = dict(raw)
    for key, value in overrides.items():
        if key == "sensor_noise" and isinstance(value, Mapping):
            check_keys(value, SensorNoise.__dataclass_fields__, f"{where} config override sensor_noise")
            value = {**raw["sensor_noise"], **value}
        elif key == "model_mismatch" and isinstance(value, Mapping):
            check_keys(value, MISMATCH_KEYS, f"{where} config override model_mismatch")
            value = {**raw["model_mismatch"], **value}
        merged[key] = value
    return {key: schema[key](key, merged[key]) for key in schema}

