"""Model mismatch: the plant of an episode differs from the nominal vehicle the controller knows.

Residual RL exists for the gap between a model and the real vehicle: the analytic part
carries the known model, the policy learns what the model gets wrong. With
``model_mismatch.enabled`` the env draws, per episode, a plant that differs from the
nominal :class:`~odquad_gym.params.ODQuadParams`; the controller, the observer and the
sensor model's noise keep the nominal values (they are built from ``ODQuadParams`` and
never see the MuJoCo model). Every effect is a change of the MuJoCo model (made at reset
through :class:`~odquad_gym.plant.ODQuadPlant` methods, undone by ``restore_nominal``)
or of the sensor's latency, so any loop that calls ``mj_step`` sees it:

===================  ============================================  ===============================
key (range)          what differs from the nominal model           physical meaning
===================  ============================================  ===============================
mass_scale           each vehicle body's mass (platform, mobile    weighing and CAD errors, cables,
                     frame, rotor frame) x a factor                battery, mounts
inertia_scale        each body's principal inertias x a factor     CAD inertias of a real build
                     per axis
com_offset_max       the platform's CoM moved by up to this per    payload/battery placement
                     axis (m)
thrust_gain          each rotor's thrust (and drag torque)         propeller/motor spread, battery
                     x a factor                                    voltage
drag_ratio_scale     each rotor's drag-to-thrust ratio c x a       propeller aerodynamics
                     factor
rotor_time_constant  each rotor's first-order lag (s), the         ESC and motor dynamics; the
                     controller's estimate stays 20 ms             controller assumes 20 ms
servo_gain           each gimbal servo's torque x a factor         servo calibration
mocap_latency        the motion capture (position, attitude,       camera processing, radio link
                     linear velocity) is this late (s)
linear_drag          platform translation damped by -c v           rotor and body drag
                     (c in N s/m, world frame)
===================  ============================================  ===============================

All are drawn uniformly in their ranges, independently, from one generator seeded by one
draw of ``env.np_random``, in a fixed order; the draw is made only when mismatch is on,
so an env with it off is bit for bit the env without it. ``docs/mismatch.md`` gives the
default ranges, their sources, and how much each effect degrades the analytic controller.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from odquad_gym.config import as_bool, check_keys, interval, number, quote
from odquad_gym.sensors import MAX_POSE_LATENCY, SensorNoise

N_BODIES = 3  # the vehicle's bodies: platform, mobile frame, rotor frame
N_ROTORS = 4
N_SERVOS = 2

# key -> validator of the ``model_mismatch`` block (configs/env/*.yaml)
RANGES = {
    "mass_scale": interval(0.5, 2.0),
    "inertia_scale": interval(0.5, 2.0),
    "thrust_gain": interval(0.5, 1.5),
    "drag_ratio_scale": interval(0.5, 1.5),
    # the plant's rotor lag (motor_lag) is a first-order filter: its time constants must be positive
    "rotor_time_constant": interval(0.0, 0.1, low_open=True),
    "servo_gain": interval(0.5, 1.5),
    "mocap_latency": interval(0.0, MAX_POSE_LATENCY),
    "linear_drag": interval(0.0, 5.0),
}
SWITCHES = ("enabled", "probability")  # whether and how often an episode draws its plant
KEYS = (*SWITCHES, "com_offset_max", *RANGES)


@dataclass(frozen=True)
class MismatchRanges:
    """The validated ``model_mismatch`` block."""

    enabled: bool
    probability: float  # of a drawn plant in an enabled episode; the others fly the nominal one
    com_offset_max: float
    ranges: dict[str, np.ndarray]

    @classmethod
    def from_dict(cls, key: str, value: Any) -> MismatchRanges:
        if not isinstance(value, Mapping):
            raise ValueError(f"{key}: expected a mapping with keys {list(KEYS)}, got {quote(value)}")
        # probability may be left out of a block built in code (the env files give every key): 1, always drawn
        check_keys(value, KEYS, key, required=tuple(name for name in KEYS if name != "probability"))
        ranges = {name: validate(f"{key}.{name}", value[name]) for name, validate in RANGES.items()}
        return cls(
            enabled=as_bool(f"{key}.enabled", value["enabled"]),
            probability=number(0.0, 1.0)(f"{key}.probability", value.get("probability", 1.0)),
            com_offset_max=number(0.0, 0.05)(f"{key}.com_offset_max", value["com_offset_max"]),
            ranges=ranges,
        )


@dataclass(frozen=True)
class Mismatch:
    """One episode's plant: factors and values per body, rotor and servo (SI units)."""

    mass_scale: np.ndarray  # (3,) platform, mobile frame, rotor frame
    inertia_scale: np.ndarray  # (3, 3) body x principal axis
    com_offset: np.ndarray  # (3,) m, platform CoM shift in its frame
    thrust_gain: np.ndarray  # (4,)
    drag_ratio_scale: np.ndarray  # (4,)
    rotor_time_constant: np.ndarray  # (4,) s
    servo_gain: np.ndarray  # (2,)
    mocap_latency: float  # s
    linear_drag: float  # N s/m

    def info(self) -> dict[str, Any]:
        """``info["mismatch"]``: every value, as lists and floats."""
        return {name: (value.tolist() if isinstance(value, np.ndarray) else float(value))
                for name, value in self.__dict__.items()}

    def apply(self, plant) -> None:
        """Change the plant's MuJoCo model (after ``plant.restore_nominal()``, before the loop's reset)."""
        plant.set_vehicle_inertials(self.mass_scale, self.inertia_scale, self.com_offset)
        plant.set_actuator_gains(self.thrust_gain, self.drag_ratio_scale, self.servo_gain)
        if plant.motor_lag:
            plant.set_rotor_time_constants(self.rotor_time_constant)
        plant.set_linear_drag(self.linear_drag)

    def sensor_noise(self, noise: SensorNoise) -> SensorNoise:
        """The episode's sensor model: ``noise`` with the motion-capture latency."""
        return replace(noise, pose_latency=self.mocap_latency)


def draw_plant(rng: np.random.Generator, ranges: MismatchRanges) -> Mismatch | None:
    """An enabled episode's plant: drawn with ``probability``, else None (the nominal plant). At
    probability 1 no draw decides it, so that the plant is the one drawn before the key existed."""
    if ranges.probability < 1.0 and rng.random() >= ranges.probability:
        return None
    return sample_mismatch(rng, ranges)


def sample_mismatch(rng: np.random.Generator, ranges: MismatchRanges) -> Mismatch:
    """Draw one episode's plant; the number and order of draws never depend on the ranges."""
    draws = rng.random(N_BODIES + N_BODIES * 3 + 3 + 3 * N_ROTORS + N_SERVOS + 2)
    cursor = 0

    def take(count: int, name: str | None = None, low: float = 0.0, high: float = 1.0) -> np.ndarray:
        nonlocal cursor
        if name is not None:
            low, high = ranges.ranges[name]
        values = low + (high - low) * draws[cursor : cursor + count]
        cursor += count
        return values

    limit = ranges.com_offset_max
    return Mismatch(
        mass_scale=take(N_BODIES, "mass_scale"),
        inertia_scale=take(N_BODIES * 3, "inertia_scale").reshape(N_BODIES, 3),
        com_offset=take(3, low=-limit, high=limit),
        thrust_gain=take(N_ROTORS, "thrust_gain"),
        drag_ratio_scale=take(N_ROTORS, "drag_ratio_scale"),
        rotor_time_constant=take(N_ROTORS, "rotor_time_constant"),
        servo_gain=take(N_SERVOS, "servo_gain"),
        mocap_latency=float(take(1, "mocap_latency")[0]),
        linear_drag=float(take(1, "linear_drag")[0]),
    )


def model_mismatch(key: str, value: Any) -> MismatchRanges:
    """The env config validator of the ``model_mismatch`` block."""
    return MismatchRanges.from_dict(key, value)
