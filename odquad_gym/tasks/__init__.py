"""Tasks of the ODQuad envs: what to fly and what to randomize at reset.

``TASKS`` maps the env's ``task`` argument to the task class; see
:mod:`odquad_gym.tasks.base` for the interface.
"""

from __future__ import annotations

from odquad_gym.tasks.base import EpisodeSetup, Task, TaskSample, WindProfile
from odquad_gym.tasks.grasp_transport import GraspTransportTask
from odquad_gym.tasks.hover import HoverTask
from odquad_gym.tasks.track import TrackTask

TASKS: dict[str, type[Task]] = {
    HoverTask.name: HoverTask,
    TrackTask.name: TrackTask,
    GraspTransportTask.name: GraspTransportTask,
}

__all__ = ["TASKS", "EpisodeSetup", "GraspTransportTask", "HoverTask", "Task", "TaskSample", "TrackTask", "WindProfile"]
