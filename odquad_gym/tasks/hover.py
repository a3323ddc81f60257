"""Hover: hold a randomized pose (position and attitude) from a randomized initial offset.

Per episode, from the env's generator: the hover position uniform in
[``hover_position_low``, ``hover_position_high``] (m) and the hover attitude uniform in
``+-hover_attitude_max_deg`` (roll, pitch, yaw, deg; roll and pitch at most the 25 deg
joint limit, the steepest hover the gimbal can hold); the vehicle starts at that pose
plus the common initial offset (see :mod:`odquad_gym.tasks.base`). Default episode: 10 s.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from odquad_gym.config import check_box, vector
from odquad_gym.tasks.base import Task, TaskSample, check_tilt, uniform_box
from odquad_gym.trajectories import Hover


class HoverTask(Task):
    name = "hover"
    schema: ClassVar[dict] = {
        "hover_position_low": vector(3, -50.0, 50.0),
        "hover_position_high": vector(3, -50.0, 50.0),
        "hover_attitude_max_deg": vector(3, 0.0, 180.0),
    }

    def default_duration(self, config: dict) -> float:
        return 10.0

    def check_config(self, config: dict) -> None:
        check_box(config, "hover_position_low", "hover_position_high")
        check_tilt("hover_attitude_max_deg", config["hover_attitude_max_deg"][0:2])

    def sample_trajectory(self, rng, config, params, scene) -> TaskSample:
        position = uniform_box(rng, config["hover_position_low"], config["hover_position_high"])
        attitude = np.radians(config["hover_attitude_max_deg"]) * rng.uniform(-1.0, 1.0, 3)
        return TaskSample(Hover(position, attitude))
