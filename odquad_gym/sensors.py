"""Sensor model (the paper's §7, docs/model.md §7): what the controller and observer get instead of the true state.

- platform position: motion capture, white noise ``position_std`` (paper: 1e-2 m);
- platform orientation: IMU/mocap attitude, white noise ``attitude_std`` on each RPY
  angle (paper: 1e-2 rad);
- platform linear velocity: a state estimator's output, modelled as the true velocity
  plus white noise ``linear_velocity_std``; or, with ``mocap_velocity_cutoff_hz`` > 0,
  derived from the motion capture as the paper's joint rates are from the encoders: a
  first-order filtered finite difference of the measured (noisy, late) positions;
- platform angular velocity: a gyro (true body rate plus white noise
  ``angular_velocity_std``), converted to RPY rates with T(phi0)^-1 at the measured
  attitude;
- joint angles: servo encoders with white noise ``joint_angle_std``;
- joint rates: numerical filtering, a first-order filtered finite difference of the
  encoder angles (cut-off ``joint_rate_cutoff_hz``), as the paper says;
- latency of the motion capture, ``pose_latency`` (s, whole samples, default 0: none, as
  in the paper): position, attitude and linear velocity are those of ``pose_latency``
  earlier (the first samples of an episode repeat its start); the gyro and the encoders
  are on board and not delayed. A model-mismatch effect (``odquad_gym.mismatch``).

Faults of the pose sensor (motion capture), off by default:

- dropout: with probability ``dropout_probability`` per sample the pose (position and
  attitude) is not updated and the last reported pose is repeated;
- outliers: with probability ``outlier_probability`` per sample one position axis
  (uniform of three) is off by +-``outlier_magnitude`` m.

All noise comes from the generator passed in, so a seeded episode is reproducible. The
fault draws, four uniforms per sample, come from a second generator (``fault_rng``), so
enabling them leaves the noise stream unchanged.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from odquad_gym.config import as_float, check_keys
from odquad_gym.rotations import body_rate_matrix, euler_rate_matrix, rpy_to_matrix

# Upper bound of every noise level and of the outlier magnitude (in the field's unit: m,
# rad, m/s, rad/s): 1e3 is beyond any sensor worth simulating and far enough below
# float overflow that q + noise, its squares and the controller's gains stay finite.
MAX_NOISE_LEVEL = 1e3
MAX_POSE_LATENCY = 0.05  # s: 50 samples at 1 kHz, beyond the 0-20 ms of motion-capture systems
FIELD_LIMITS = {
    "joint_rate_cutoff_hz": np.inf,  # no overflow; SensorModel users bound it by their sample rate
    "mocap_velocity_cutoff_hz": np.inf,
    "pose_latency": MAX_POSE_LATENCY,
}


@dataclass(frozen=True)
class SensorNoise:
    position_std: float = 1e-2  # m
    attitude_std: float = 1e-2  # rad
    linear_velocity_std: float = 1e-2  # m/s
    angular_velocity_std: float = 1e-2  # rad/s
    joint_angle_std: float = 1e-3  # rad
    joint_rate_cutoff_hz: float = 50.0  # Hz
    dropout_probability: float = 0.0  # 1, per sample: the pose repeats its last value
    outlier_probability: float = 0.0  # 1, per sample: one position axis is off by the magnitude
    outlier_magnitude: float = 0.1  # m
    pose_latency: float = 0.0  # s, motion-capture delay of position, attitude and linear velocity
    # Hz; > 0: linear velocity = first-order filtered differences of the measured positions with this
    # cut-off (linear_velocity_std then unused); 0: an estimator's output, true + linear_velocity_std
    mocap_velocity_cutoff_hz: float = 0.0

    def __post_init__(self) -> None:
        for item in fields(self):
            low_open = item.name == "joint_rate_cutoff_hz"
            high = FIELD_LIMITS.get(item.name, 1.0 if item.name.endswith("_probability") else MAX_NOISE_LEVEL)
            value = as_float(item.name, getattr(self, item.name), low=0.0, low_open=low_open, high=high)
            object.__setattr__(self, item.name, value)

    @property
    def velocity_from_mocap(self) -> bool:
        return self.mocap_velocity_cutoff_hz > 0.0

    @property
    def has_faults(self) -> bool:
        return self.dropout_probability > 0.0 or self.outlier_probability > 0.0

    def latency_samples(self, sample_period: float) -> int:
        """``pose_latency`` in whole samples of ``sample_period``."""
        return round(self.pose_latency / sample_period)

    def scaled(self, factor: float) -> SensorNoise:
        """The white-noise levels times ``factor`` (cut-off and faults unchanged)."""
        stds = {f.name: getattr(self, f.name) * factor for f in fields(self) if f.name.endswith("_std")}
        return replace(self, **stds)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "sensor noise") -> SensorNoise:
        check_keys(data, [f.name for f in fields(cls)], where)
        return cls(**data)

    @classmethod
    def noiseless(cls) -> SensorNoise:
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 1e6)


def filtered_difference(rate: np.ndarray, previous: np.ndarray | None, sample: np.ndarray, blend: float,
                        period: float) -> np.ndarray:
    """One step of a first-order low-pass of the finite difference (the encoders' and the motion
    capture's rate filters): the new rate; at the first sample (no previous one) the rate stays."""
    if previous is None:
        return rate
    return rate + blend * ((sample - previous) / period - rate)


FAULT_DRAWS = 4  # uniforms per sample: dropout, outlier, outlier axis, outlier sign


def fault_generator(seed: int) -> np.random.Generator:
    """The sensor-fault stream of an episode whose noise stream is ``default_rng(seed)``."""
    return np.random.default_rng((seed, 1))


@dataclass
class Measurement:
    """What the sensors report at one sample, in the order of q."""

    q: np.ndarray  # (8,)
    qd: np.ndarray  # (8,)


class SensorModel:
    """Turns the true (q, qd) into a noisy :class:`Measurement` at a fixed sample period."""

    def __init__(
        self, noise: SensorNoise, sample_period: float, rng: np.random.Generator,
        fault_rng: np.random.Generator | None = None,
    ) -> None:
        self.sample_period = sample_period
        self.rng = rng
        self.fault_rng = fault_rng if fault_rng is not None else np.random.default_rng()
        self.set_noise(noise)
        self._previous_joints: np.ndarray | None = None
        self._previous_pose: np.ndarray | None = None
        self._previous_position: np.ndarray | None = None
        self._joint_rate = np.zeros(2)
        self._velocity = np.zeros(3)
        self._history: deque[np.ndarray] = deque()

    def reseed(self, seed: int) -> None:
        """Fresh noise and fault generators of an episode, both from ``seed``."""
        self.rng = np.random.default_rng(seed)
        self.fault_rng = fault_generator(seed)

    def set_noise(self, noise: SensorNoise) -> None:
        self.noise = noise
        self.rate_blend = self.difference_blend(noise.joint_rate_cutoff_hz)
        self.velocity_blend = self.difference_blend(noise.mocap_velocity_cutoff_hz) if noise.velocity_from_mocap else 0.0
        self.latency_samples = noise.latency_samples(self.sample_period)

    def difference_blend(self, cutoff_hz: float) -> float:
        """Blend of the exact discretization of a first-order low-pass (cut-off in Hz) of a finite difference."""
        tau = 1.0 / (2.0 * np.pi * cutoff_hz)
        return 1.0 - np.exp(-self.sample_period / tau)

    def reset(self, q: np.ndarray, qd: np.ndarray) -> Measurement:
        self._previous_joints = None
        self._previous_pose = None
        self._previous_position = None
        self._joint_rate = np.array(qd[6:8], dtype=float)
        self._velocity = np.array(qd[0:3], dtype=float)
        self._history = deque(maxlen=self.latency_samples + 1)
        return self.measure(q, qd)

    def _delayed_pose(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """True (position, attitude, linear velocity) ``latency_samples`` samples ago (9,)."""
        current = np.concatenate([q[0:6], qd[0:3]])
        if self.latency_samples == 0:
            return current
        if self._history.maxlen != self.latency_samples + 1:
            self._history = deque(self._history, maxlen=self.latency_samples + 1)
        self._history.append(current)
        return self._history[0]

    def measure(self, q: np.ndarray, qd: np.ndarray) -> Measurement:
        n = self.noise
        rng = self.rng
        pose = self._delayed_pose(q, qd)
        q_meas = np.empty(8)
        q_meas[0:3] = pose[0:3] + n.position_std * rng.standard_normal(3)
        q_meas[3:6] = pose[3:6] + n.attitude_std * rng.standard_normal(3)
        q_meas[6:8] = q[6:8] + n.joint_angle_std * rng.standard_normal(2)
        if n.has_faults:
            dropout, outlier, axis, sign = self.fault_rng.random(FAULT_DRAWS)
            if outlier < n.outlier_probability:
                q_meas[int(3.0 * axis)] += n.outlier_magnitude if sign < 0.5 else -n.outlier_magnitude
            if dropout < n.dropout_probability and self._previous_pose is not None:
                q_meas[0:6] = self._previous_pose
            self._previous_pose = q_meas[0:6].copy()
        qd_meas = np.empty(8)
        qd_meas[0:3] = pose[6:9] + n.linear_velocity_std * rng.standard_normal(3)  # drawn either way: one stream
        if n.velocity_from_mocap:
            self._velocity = filtered_difference(self._velocity, self._previous_position, q_meas[0:3],
                                                 self.velocity_blend, self.sample_period)
            self._previous_position = q_meas[0:3].copy()
            qd_meas[0:3] = self._velocity
        body_rate = body_rate_matrix(q[3:6]) @ qd[3:6] + n.angular_velocity_std * rng.standard_normal(3)
        # the gyro measures body rates; RPY rates follow from the *measured* attitude
        world_rate = rpy_to_matrix(q_meas[3:6]) @ body_rate
        qd_meas[3:6] = np.linalg.solve(euler_rate_matrix(q_meas[3:6]), world_rate)
        self._joint_rate = filtered_difference(self._joint_rate, self._previous_joints, q_meas[6:8], self.rate_blend,
                                               self.sample_period)
        self._previous_joints = q_meas[6:8].copy()
        qd_meas[6:8] = self._joint_rate
        return Measurement(q_meas, qd_meas)
