"""Grasp and transport: the paper's case study 2 with a randomized, unknown object.

Per episode, from the env's generator: the object's centre on the table shifted by up
to ``object_xy_max`` (m) in x and y, its mass uniform in ``object_mass_range`` (kg,
inertia scaled with it) and its CoM offset uniform in ``+-object_com_offset_max`` (m,
object frame); with ``fault_object_probability`` the mass is drawn from
``fault_object_mass_range`` instead (a heavier-than-expected object, see
:mod:`odquad_gym.faults`; both ranges end at the carried limit, 1.25 kg, which
``python -m odquad_gym.scenarios.payload`` measures). The reference is
:func:`~odquad_gym.trajectories.grasp_transport_trajectory` to that object's grasp
position (hover, descend, grasp, lift, loaded hover, transport with attitude changes,
return: 43 s); the object is welded by :class:`~odquad_gym.plant.GraspRule` once
the gripper is within ``grasp_tolerance`` of it, from ``grasp_time -
grasp_earliest_before`` on, as in ``odquad_gym.scenarios.grasp_transport``. Default
episode: the trajectory's duration (``episode_duration: null``); a shorter one may be set.

A user ``trajectory=`` keeps the object where the scene puts it (nominal mass 0.5 kg,
CoM at the box centre; the heavy-object fault still applies); the
grasp rule uses the callable's ``grasp_time`` attribute when it has one, else allows the
grasp from t = 0.
"""

from __future__ import annotations

from dataclasses import replace
from typing import ClassVar

import numpy as np

from odquad_gym.config import interval, number, vector
from odquad_gym.params import ODQuadParams
from odquad_gym.plant import GraspRule, SceneGeometry, grasp_position
from odquad_gym.tasks.base import Task, TaskSample
from odquad_gym.trajectories import grasp_transport_trajectory

# kg, the heaviest object the analytic controller measurably carries with its CoM offset up to
# the bound (10 of 10 episodes at 1.25 kg, 8 of 10 at 1.5, none at 1.75:
# python -m odquad_gym.scenarios.payload --masses 1.25,1.5,1.75,2.0 --seeds 3000:3010 --out docs/payload);
# far below the static thrust bound, which leaves no authority to move
CARRIED_MASS_LIMIT = 1.25


class GraspTransportTask(Task):
    name = "grasp_transport"
    schema: ClassVar[dict] = {
        "object_mass_range": interval(0.01, CARRIED_MASS_LIMIT),
        "object_com_offset_max": vector(3, 0.0, 0.05),
        "object_xy_max": number(0.0, 0.2),
        "grasp_tolerance": number(0.0, 0.2, low_open=True),
        "grasp_earliest_before": number(0.0, 5.0),
        "fault_object_probability": number(0.0, 1.0),
        "fault_object_mass_range": interval(0.01, CARRIED_MASS_LIMIT),
    }

    def scene(self, config: dict) -> SceneGeometry:
        return SceneGeometry(with_object=True)

    def default_duration(self, config: dict) -> float:
        # the timeline does not depend on where the object is (43 s with the defaults);
        # computed once per task instance (reset asks for it every episode)
        if getattr(self, "_default_duration", None) is None:
            scene = self.scene(config)
            start = grasp_position(scene, ODQuadParams.default())
            self._default_duration = grasp_transport_trajectory(start, start=scene.vehicle_start).duration
        return self._default_duration

    def sample_trajectory(self, rng, config, params, scene) -> TaskSample:
        shift = config["object_xy_max"] * rng.uniform(-1.0, 1.0, 2)
        low, high = config["object_mass_range"]
        mass = float(low + (high - low) * rng.random())
        com = config["object_com_offset_max"] * rng.uniform(-1.0, 1.0, 3)
        moved = replace(scene, object_xy=(scene.object_xy[0] + shift[0], scene.object_xy[1] + shift[1]))
        trajectory = grasp_transport_trajectory(grasp_position(moved, params), start=scene.vehicle_start)
        centre = np.array([*moved.object_xy, scene.table_position[2] + scene.object_half_size[2]])
        rule = GraspRule(earliest=trajectory.grasp_time - config["grasp_earliest_before"], tolerance=config["grasp_tolerance"])
        return TaskSample(trajectory, rule, mass, com, centre)

    def user_sample(self, trajectory, config, params, scene) -> TaskSample:
        grasp_time = getattr(trajectory, "grasp_time", None)
        earliest = 0.0 if grasp_time is None else max(0.0, float(grasp_time) - config["grasp_earliest_before"])
        centre = np.array([*scene.object_xy, scene.table_position[2] + scene.object_half_size[2]])
        return TaskSample(trajectory, GraspRule(earliest, config["grasp_tolerance"]), scene.object_mass, np.array(scene.object_com_offset), centre)
