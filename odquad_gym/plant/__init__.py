"""MuJoCo plant: MJCF generation, stepping, grasp and sensors."""

from odquad_gym.plant.mjcf import SceneGeometry, robot_mjcf, scene_mjcf
from odquad_gym.plant.plant import ODQuadPlant, PlantInstabilityError

__all__ = ["ODQuadPlant", "PlantInstabilityError", "SceneGeometry", "robot_mjcf", "scene_mjcf"]
