"""Controller and observer settings as data (``configs/controller/*.yaml``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from odquad_gym.config import CONFIG_DIR, as_array, as_bool, as_float, check_keys, load_yaml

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
    gains: np.ndarray = field(default_factory=lambda: np.array([1000.0, 1000, 1000, 400, 400, 35, 200, 200]))
    gain_scale: float = 1.0
    coriolis: bool = False

    @property
    def effective_gains(self) -> np.ndarray:
        return self.gains * self.gain_scale

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "observer") -> ObserverConfig:
        check_keys(data, ("gains", "gain_scale", "coriolis"), where)
        gains = as_array(f"{where}.gains", data.get("gains", cls().gains), (8,))
        if np.any(gains <= 0):
            raise ValueError(f"{where}.gains: K_o must be positive definite, got {gains.tolist()}")
        return cls(
            gains=gains,
            gain_scale=as_float(f"{where}.gain_scale", data.get("gain_scale", 1.0), low=0.0, low_open=True),
            coriolis=as_bool(f"{where}.coriolis", data.get("coriolis", False)),
        )


@dataclass(frozen=True, eq=False)
class ControllerConfig:
    position: LoopGains
    attitude: LoopGains
    joints: LoopGains
    anti_windup: bool = True
    integral_limit_position: float = 0.5  # m s
    integral_limit_attitude: float = 0.05  # rad s
    integral_limit_joints: float = 0.05  # rad s
    coriolis: bool = False
    wrench_compensation: bool = True
    filter_natural_frequency: float = 60.0  # rad/s
    filter_damping: float = 0.9
    joint_reference_margin: float = np.radians(1.0)  # rad
    allocation_priority: bool = True
    servo_achieved_moment: bool = True
    observer: ObserverConfig = field(default_factory=ObserverConfig)

    @classmethod
    def default(cls) -> ControllerConfig:
        return cls.from_yaml(DEFAULT_CONTROLLER_FILE)

    @classmethod
    def from_yaml(cls, path: str | Path) -> ControllerConfig:
        return cls.from_dict(load_yaml(path), where=str(path))

    @classmethod
    def default_with(cls, overrides: Mapping[str, Any], where: str = "controller") -> ControllerConfig:
        """The default file's settings with ``overrides`` (the same nested keys) merged in,
        e.g. ``{"allocation": {"priority": False}}``; every key is validated as in the file."""
        if not isinstance(overrides, Mapping):
            raise ValueError(f"{where}: expected a mapping of controller settings, got {type(overrides).__name__}")
        return cls.from_dict(merge_settings(load_yaml(DEFAULT_CONTROLLER_FILE), overrides), where=where)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "controller") -> ControllerConfig:
        top = (
            "gains", "anti_windup", "integral_limit", "coriolis", "wrench_compensation",
            "joint_reference_filter", "joint_reference_margin_deg", "observer", "allocation",
        )
        check_keys(data, top, where, required=("gains",))
        gains = data["gains"]
        if not isinstance(gains, dict):
            raise ValueError(f"{where}.gains: expected a mapping, got {gains!r}")
        check_keys(gains, ("position", "attitude", "joints"), f"{where}.gains", required=("position", "attitude", "joints"))
        limits = data.get("integral_limit", {})
        check_keys(limits, ("position", "attitude", "joints"), f"{where}.integral_limit")
        filt = data.get("joint_reference_filter", {})
        allocation = data.get("allocation", {})
        check_keys(allocation, ("priority", "servo_achieved_moment"), f"{where}.allocation")
        check_keys(filt, ("natural_frequency", "damping"), f"{where}.joint_reference_filter")
        return cls(
            position=LoopGains.from_dict(gains["position"], 3, f"{where}.gains.position"),
            attitude=LoopGains.from_dict(gains["attitude"], 3, f"{where}.gains.attitude"),
            joints=LoopGains.from_dict(gains["joints"], 2, f"{where}.gains.joints"),
            anti_windup=as_bool(f"{where}.anti_windup", data.get("anti_windup", True)),
            integral_limit_position=as_float(f"{where}.integral_limit.position", limits.get("position", 0.5), low=0.0, low_open=True),
            integral_limit_attitude=as_float(f"{where}.integral_limit.attitude", limits.get("attitude", 0.05), low=0.0, low_open=True),
            integral_limit_joints=as_float(f"{where}.integral_limit.joints", limits.get("joints", 0.05), low=0.0, low_open=True),
            coriolis=as_bool(f"{where}.coriolis", data.get("coriolis", False)),
            wrench_compensation=as_bool(f"{where}.wrench_compensation", data.get("wrench_compensation", True)),
            filter_natural_frequency=as_float(
                f"{where}.joint_reference_filter.natural_frequency", filt.get("natural_frequency", 60.0), low=0.0, low_open=True
            ),
            filter_damping=as_float(f"{where}.joint_reference_filter.damping", filt.get("damping", 0.9), low=0.0, low_open=True),
            joint_reference_margin=np.radians(
                as_float(f"{where}.joint_reference_margin_deg", data.get("joint_reference_margin_deg", 1.0), low=0.0, high=10.0)
            ),
            allocation_priority=as_bool(f"{where}.allocation.priority", allocation.get("priority", True)),
            servo_achieved_moment=as_bool(
                f"{where}.allocation.servo_achieved_moment", allocation.get("servo_achieved_moment", True)
            ),
            observer=ObserverConfig.from_dict(data.get("observer", {}), f"{where}.observer"),
        )

    def replace(self, **changes: Any) -> ControllerConfig:
        names = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(f"unknown controller setting {unknown[0]!r}; allowed: {sorted(names)}")
        return replace(self, **changes)
