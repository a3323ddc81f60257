"""Controller and observer settings as data (``configs/controller/*.yaml``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from odquad_gym.config import CONFIG_DIR, as_array, as_bool, as_float, check_keys, load_yaml
from odquad_gym.sensors import MAX_POSE_LATENCY

DEFAULT_CONTROLLER_FILE = CONFIG_DIR / "controller" / "paper.yaml"


def merge_settings(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in, nested mappings key by key."""
    merged = dict(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = merge_settings(merged[key], value)
        else:
            merged[key] = value
    return merged


@dataclass(frozen=True, eq=False)
class LoopGains:
    """Diagonal PID gains of one loop (paper eqs. 19, 20, 27)."""

    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray

    @classmethod
    def from_dict(cls, data: dict[str, Any], size: int, where: str) -> LoopGains:
        check_keys(data, ("kp", "kd", "ki"), where, required=("kp", "kd", "ki"))
        gains = {key: as_array(f"{where}.{key}", data[key], (size,)) for key in ("kp", "kd", "ki")}
        for key, value in gains.items():
            if np.any(value < 0):
                raise ValueError(f"{where}.{key}: gains must be non-negative, got {value.tolist()}")
        return cls(**gains)


@dataclass(frozen=True, eq=False)
class ObserverConfig:
    """The momentum observer's settings (paper eqs. 49-53); their values live in the controller file only."""

    gains: np.ndarray  # 1/s, K_o (Table 2), ordered as q
    gain_scale: float  # 1, multiplies every K_o
    coriolis: bool  # C^T qd in the observer's model rate
    translational_delay: float  # s, translational eta delayed to meet the motion capture's late momentum

    @property
    def effective_gains(self) -> np.ndarray:
        return self.gains * self.gain_scale

    @classmethod
    def default(cls) -> ObserverConfig:
        return ControllerConfig.default().observer

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "observer") -> ObserverConfig:
        keys = ("gains", "gain_scale", "coriolis", "translational_delay")
        check_keys(data, keys, where, required=keys)
        gains = as_array(f"{where}.gains", data["gains"], (8,))
        if np.any(gains <= 0):
            raise ValueError(f"{where}.gains: K_o must be positive definite, got {gains.tolist()}")
        return cls(
            gains=gains,
            gain_scale=as_float(f"{where}.gain_scale", data["gain_scale"], low=0.0, low_open=True),
            coriolis=as_bool(f"{where}.coriolis", data["coriolis"]),
            translational_delay=as_float(f"{where}.translational_delay", data["translational_delay"], low=0.0,
                                         high=MAX_POSE_LATENCY),
        )


@dataclass(frozen=True, eq=False)
class ControllerConfig:
    """The two-loop controller's settings. The controller file is their one definition:
    every file or override is merged over ``configs/controller/paper.yaml``, so no value
    has a second default here."""

    position: LoopGains
    attitude: LoopGains
    joints: LoopGains
    anti_windup: bool
    integral_limit_position: float  # m s
    integral_limit_attitude: float  # rad s
    integral_limit_joints: float  # rad s
    coriolis: bool
    wrench_compensation: bool
    filter_natural_frequency: float  # rad/s
    filter_damping: float  # 1
    joint_reference_margin: float  # rad
    allocation_priority: bool
    servo_achieved_moment: bool
    rotor_lag_compensation: bool
    rotor_lag_target: float  # s, the lag the compensated rotors show
    observer: ObserverConfig

    @classmethod
    def default(cls) -> ControllerConfig:
        return cls.from_yaml(DEFAULT_CONTROLLER_FILE)

    @classmethod
    def from_yaml(cls, path: str | Path) -> ControllerConfig:
        """A controller file; keys it leaves out keep the default file's values."""
        return cls.default_with(load_yaml(path), where=str(path))

    @classmethod
    def default_with(cls, overrides: Mapping[str, Any], where: str = "controller") -> ControllerConfig:
        """The default file's settings with ``overrides`` (the same nested keys) merged in,
        e.g. ``{"allocation": {"priority": False}}``; every key is validated as in the file."""
        if not isinstance(overrides, Mapping):
            raise ValueError(f"{where}: expected a mapping of controller settings, got {type(overrides).__name__}")
        return cls.from_dict(merge_settings(load_yaml(DEFAULT_CONTROLLER_FILE), overrides), where=where)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "controller") -> ControllerConfig:
        """A complete settings mapping (every key of the default file)."""
        top = (
            "gains", "anti_windup", "integral_limit", "coriolis", "wrench_compensation",
            "joint_reference_filter", "joint_reference_margin_deg", "observer", "allocation", "rotor_lag_compensation",
        )
        check_keys(data, top, where, required=top)
        gains = data["gains"]
        if not isinstance(gains, dict):
            raise ValueError(f"{where}.gains: expected a mapping, got {gains!r}")
        loops = ("position", "attitude", "joints")
        check_keys(gains, loops, f"{where}.gains", required=loops)
        limits = data["integral_limit"]
        check_keys(limits, loops, f"{where}.integral_limit", required=loops)
        filt = data["joint_reference_filter"]
        check_keys(filt, ("natural_frequency", "damping"), f"{where}.joint_reference_filter",
                   required=("natural_frequency", "damping"))
        allocation = data["allocation"]
        check_keys(allocation, ("priority", "servo_achieved_moment"), f"{where}.allocation",
                   required=("priority", "servo_achieved_moment"))
        lag = data["rotor_lag_compensation"]
        check_keys(lag, ("enabled", "target_time_constant"), f"{where}.rotor_lag_compensation",
                   required=("enabled", "target_time_constant"))

        def positive(key: str, value: Any) -> float:
            return as_float(f"{where}.{key}", value, low=0.0, low_open=True)

        return cls(
            position=LoopGains.from_dict(gains["position"], 3, f"{where}.gains.position"),
            attitude=LoopGains.from_dict(gains["attitude"], 3, f"{where}.gains.attitude"),
            joints=LoopGains.from_dict(gains["joints"], 2, f"{where}.gains.joints"),
            anti_windup=as_bool(f"{where}.anti_windup", data["anti_windup"]),
            integral_limit_position=positive("integral_limit.position", limits["position"]),
            integral_limit_attitude=positive("integral_limit.attitude", limits["attitude"]),
            integral_limit_joints=positive("integral_limit.joints", limits["joints"]),
            coriolis=as_bool(f"{where}.coriolis", data["coriolis"]),
            wrench_compensation=as_bool(f"{where}.wrench_compensation", data["wrench_compensation"]),
            filter_natural_frequency=positive("joint_reference_filter.natural_frequency", filt["natural_frequency"]),
            filter_damping=positive("joint_reference_filter.damping", filt["damping"]),
            joint_reference_margin=np.radians(
                as_float(f"{where}.joint_reference_margin_deg", data["joint_reference_margin_deg"], low=0.0, high=10.0)
            ),
            allocation_priority=as_bool(f"{where}.allocation.priority", allocation["priority"]),
            servo_achieved_moment=as_bool(f"{where}.allocation.servo_achieved_moment", allocation["servo_achieved_moment"]),
            rotor_lag_compensation=as_bool(f"{where}.rotor_lag_compensation.enabled", lag["enabled"]),
            rotor_lag_target=positive("rotor_lag_compensation.target_time_constant", lag["target_time_constant"]),
            observer=ObserverConfig.from_dict(data["observer"], f"{where}.observer"),
        )

    def replace(self, **changes: Any) -> ControllerConfig:
        names = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(f"unknown controller setting {unknown[0]!r}; allowed: {sorted(names)}")
        return replace(self, **changes)
