"""Track: follow a randomized smooth 6-DoF trajectory, a sum of sines on every coordinate.

Per episode, from the env's generator: a centre uniform in
[``track_center_low``, ``track_center_high``] (m), and for each of ``track_components``
sinusoids and each coordinate (x, y, z, roll, pitch, yaw) an amplitude uniform in
[0, max] (``track_position_amplitude_max`` m, ``track_attitude_amplitude_max_deg``
deg), a frequency uniform in ``track_frequency_range_hz`` and a phase uniform in
[0, 2 pi). The amplitudes are then scaled down, if needed, so that the analytic bounds
on the peak speed, acceleration, attitude rate and attitude acceleration (sum over the
components of |A| w and |A| w^2, norm over the axes) stay within the limits the paper's
case studies respect (``odquad_gym.trajectories.MAX_*``): the gimbal saturates at about
2 m/s^2 of horizontal acceleration. ``track_components`` x the roll and pitch amplitude
maxima may not exceed the 25 deg joint limit (the steepest attitude the gimbal can fly
with the thrust vertical). The vehicle starts on the reference (plus the
common initial offset) with the reference's velocity. Default episode: 20 s.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from odquad_gym import trajectories
from odquad_gym.config import check_box, integer, interval, vector
from odquad_gym.tasks.base import Task, TaskSample, check_tilt, uniform_box
from odquad_gym.trajectories import SumOfSines


def _peak_bound(amplitudes: np.ndarray, omega: np.ndarray, power: int) -> float:
    """Upper bound on the norm of the derivative of order ``power`` of a 3-axis sum of sines."""
    per_axis = np.sum(np.abs(amplitudes) * omega[:, None] ** power, axis=0)
    return float(np.linalg.norm(per_axis))


def limit_scale(amplitudes: np.ndarray, omega: np.ndarray) -> float:
    """Largest factor <= 1 that keeps the bounds within the trajectories module's limits."""
    scale = 1.0
    for columns, speed_limit, accel_limit in (
        (slice(0, 3), trajectories.MAX_SPEED, trajectories.MAX_ACCELERATION),
        (slice(3, 6), trajectories.MAX_ATTITUDE_RATE, trajectories.MAX_ATTITUDE_ACCELERATION),
    ):
        for power, limit in ((1, speed_limit), (2, accel_limit)):
            bound = _peak_bound(amplitudes[:, columns], omega, power)
            if bound > limit:
                scale = min(scale, limit / bound)
    return scale


class TrackTask(Task):
    name = "track"
    schema: ClassVar[dict] = {
        "track_center_low": vector(3, -50.0, 50.0),
        "track_center_high": vector(3, -50.0, 50.0),
        "track_components": integer(1, 8),
        "track_position_amplitude_max": vector(3, 0.0, 5.0),
        "track_attitude_amplitude_max_deg": vector(3, 0.0, 90.0),
        "track_frequency_range_hz": interval(0.0, 2.0),
    }

    def default_duration(self, config: dict) -> float:
        return 20.0

    def check_config(self, config: dict) -> None:
        check_box(config, "track_center_low", "track_center_high")
        peak = config["track_components"] * config["track_attitude_amplitude_max_deg"][0:2]
        check_tilt("track_attitude_amplitude_max_deg", peak, f"peak (x {config['track_components']} components) ")

    def sample_trajectory(self, rng, config, params, scene) -> TaskSample:
        k = config["track_components"]
        center = uniform_box(rng, config["track_center_low"], config["track_center_high"])
        maximum = np.concatenate(
            [config["track_position_amplitude_max"], np.radians(config["track_attitude_amplitude_max_deg"])]
        )
        amplitudes = maximum * rng.random((k, 6))
        low, high = config["track_frequency_range_hz"]
        frequencies = low + (high - low) * rng.random(k)
        phases = 2.0 * np.pi * rng.random((k, 6))
        amplitudes = amplitudes * limit_scale(amplitudes, 2.0 * np.pi * frequencies)
        return TaskSample(SumOfSines(center, np.zeros(3), amplitudes, frequencies, phases))
