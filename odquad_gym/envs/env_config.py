"""Environment configuration: ``configs/env/<task>.yaml`` plus keyword overrides, validated.

Every key of an env file is a *top-level* key; ``gym.make(id, **overrides)`` replaces
any of them (``sensor_noise``, the only mapping, is merged key by key). Validation
happens on construction:

* an unknown key raises ``ValueError`` naming it and listing the allowed keys;
* a value outside its range raises ``ValueError`` giving the range (the messages of
  :mod:`odquad_gym.config`).

The schema below is the single list of keys; the YAML files carry the defaults and the
units (one key per line). Keys shared by every task are in :data:`COMMON_SCHEMA`; each
task adds its own (``odquad_gym.tasks``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from odquad_gym.config import CONFIG_DIR, as_array, as_bool, as_float, as_int, check_keys, load_yaml
from odquad_gym.control.config import ControllerConfig
from odquad_gym.sensors import SensorNoise

ENV_CONFIG_DIR = CONFIG_DIR / "env"
CONTROL_RATE_HZ = 1000  # physics and inner controller (plant timestep 1e-3 s)

Validator = Callable[[str, Any], Any]


# ----------------------------------------------------------------- validators
# Every message names the key and the allowed values: a mistyped value ("0.1" for 0.1,
# a list of the wrong length) gets the same range text as an out-of-range one.
def _with_allowed(check: Callable[[str, Any], Any], allowed: str) -> Validator:
    def validate(key: str, value: Any) -> Any:
        try:
            return check(key, value)
        except ValueError as error:
            message = str(error)
            if "allowed" not in message:
                message = f"{message}; allowed: {allowed}"
            raise ValueError(message) from None

    validate.allowed = allowed
    validate.raw = check  # unwrapped, for validators built on others
    return validate


def _range_text(low: float, high: float, low_open: bool = False, high_open: bool = False) -> str:
    return f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"


def number(low: float = -np.inf, high: float = np.inf, low_open: bool = False, high_open: bool = False) -> Validator:
    return _with_allowed(
        lambda key, value: as_float(key, value, low, high, low_open, high_open),
        f"a number in {_range_text(low, high, low_open, high_open)}",
    )


def optional(inner: Validator) -> Validator:
    """``None`` (null in YAML) or what ``inner`` accepts."""
    raw = getattr(inner, "raw", inner)
    return _with_allowed(
        lambda key, value: None if value is None else raw(key, value),
        f"null or {getattr(inner, 'allowed', 'a valid value')}",
    )


def boolean() -> Validator:
    return _with_allowed(as_bool, "true or false")


def vector(size: int, low: float = -np.inf, high: float = np.inf) -> Validator:
    def check(key: str, value: Any) -> np.ndarray:
        array = as_array(key, value, (size,))
        if np.any(array < low) or np.any(array > high):
            raise ValueError(f"{key}: {array.tolist()} has elements outside the allowed range [{low}, {high}]")
        array.setflags(write=False)
        return array

    return _with_allowed(check, f"{size} numbers, each in [{low}, {high}]")


def interval(low: float = -np.inf, high: float = np.inf) -> Validator:
    """A pair [a, b] with low <= a <= b <= high."""
    inner = vector(2, low, high).raw

    def check(key: str, value: Any) -> np.ndarray:
        pair = inner(key, value)
        if pair[0] > pair[1]:
            raise ValueError(f"{key}: expected [low, high] with low <= high, got {pair.tolist()}")
        return pair

    return _with_allowed(check, f"[a, b] with {low} <= a <= b <= {high}")


def integer(low: int = 0, high: int | None = None) -> Validator:
    return _with_allowed(lambda key, value: as_int(key, value, low, high), f"an integer in [{low}, {high}]")


def choice(*options: str) -> Validator:
    def check(key: str, value: Any) -> str:
        if value not in options:
            raise ValueError(f"{key}: {value!r} is not one of the allowed values {list(options)}")
        return value

    return _with_allowed(check, f"one of {list(options)}")


def policy_rate(key: str, value: Any) -> int:
    rate = as_int(key, value, 1, CONTROL_RATE_HZ)
    if CONTROL_RATE_HZ % rate:
        divisors = [d for d in range(1, CONTROL_RATE_HZ + 1) if CONTROL_RATE_HZ % d == 0]
        raise ValueError(f"{key}: {rate} Hz must divide the {CONTROL_RATE_HZ} Hz control rate; allowed: {divisors}")
    return rate


def sensor_noise(key: str, value: Any) -> SensorNoise:
    if not isinstance(value, Mapping):
        raise ValueError(f"{key}: expected a mapping of SensorNoise fields, got {value!r}")
    return SensorNoise.from_dict(dict(value), where=key)


def controller_settings(key: str, value: Any) -> ControllerConfig:
    """Overrides of ``configs/controller/paper.yaml`` (nested keys), merged into its defaults."""
    return ControllerConfig.default_with({} if value is None else value, where=key)


# ----------------------------------------------------------------- schema
COMMON_SCHEMA: dict[str, Validator] = {
    # timing
    "policy_rate_hz": policy_rate,
    "episode_duration": optional(number(0.0, 3600.0, low_open=True)),
    # vehicle, controller, sensors
    "motor_lag": boolean(),
    "wrench_compensation": boolean(),
    "controller": controller_settings,
    "sensor_noise": sensor_noise,
    # actions
    "residual_scale": number(0.0, 1.0, low_open=True),
    # observation
    "lookahead": number(0.0, 10.0),
    "observation_clip": number(1.0, 1e6),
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
        merged[key] = value
    return {key: schema[key](key, merged[key]) for key in schema}


def check_box(config: Mapping[str, Any], low_key: str, high_key: str) -> None:
    """``config[low_key] <= config[high_key]`` element-wise, else ValueError naming both."""
    low, high = config[low_key], config[high_key]
    if np.any(low > high):
        raise ValueError(f"{low_key} {np.asarray(low).tolist()} must be <= {high_key} {np.asarray(high).tolist()} element-wise")
