"""MuJoCo plant: MJCF generation, stepping, grasp and sensors."""

from odquad_gym.plant.grasp import GraspRule, grasp_position
from odquad_gym.plant.mjcf import SceneGeometry, robot_mjcf, scene_mjcf
from odquad_gym.plant.plant import ODQuadPlant, PlantInstabilityError

__all__ = [
    "GraspRule", "ODQuadPlant", "PlantInstabilityError", "SceneGeometry", "grasp_position", "robot_mjcf", "scene_mjcf",
]
