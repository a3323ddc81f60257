"""The grasp, as the scenarios and the tasks both need it: where the platform must be, and when the weld closes.

Both live here, below the closed loop (which applies the rule every control step) and
the tasks and case studies (which plan the approach to :func:`grasp_position` and choose
the rule), so that neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odquad_gym.params import ODQuadParams
from odquad_gym.plant.mjcf import SceneGeometry

DEFAULT_GRASP_TOLERANCE = 0.03  # m, gripper-to-grasp-point distance at which the weld closes


@dataclass(frozen=True)
class GraspRule:
    """Weld the object once the gripper is within ``tolerance`` (m) of it, after ``earliest`` (s)."""

    earliest: float
    tolerance: float = DEFAULT_GRASP_TOLERANCE

    def allows(self, time: float, gripper_distance: float) -> bool:
        return time >= self.earliest and gripper_distance <= self.tolerance


def grasp_position(scene: SceneGeometry, params: ODQuadParams) -> np.ndarray:
    """Platform origin O when the gripper touches the top of the object (level platform)."""
    top = np.array([scene.object_xy[0], scene.object_xy[1], scene.table_position[2] + 2 * scene.object_half_size[2]])
    return top - params.contact_offset


__all__ = ["DEFAULT_GRASP_TOLERANCE", "GraspRule", "grasp_position"]
