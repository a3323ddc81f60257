"""What every task shares: the episode record, the wind, and the reset-time randomization.

A task is a small strategy object (dm_control style) that the env composes with the
plant, controller, observer and sensor. It owns

* ``schema``: its own config keys (validators), on top of the env's common keys;
* ``scene(config)``: the MuJoCo scene it needs (with or without the object);
* ``default_duration(config)``: the episode length when ``episode_duration`` is null;
* ``sample_trajectory(rng, config, params, scene)``: the episode's reference, drawn
  from the env's generator, and task extras (object mass and pose, grasp rule).

:meth:`Task.sample_episode` adds what every task randomizes in the same way, in a
fixed order, from the same generator (``env.np_random``), so ``reset(seed=s)`` gives
the same episode: the initial pose offset, the joint friction, the wind and gust, the
seed of the sensor-noise generator and the seed of the fault draws
(:func:`odquad_gym.faults.sample_faults`). A user ``trajectory=`` replaces the task's
own and is validated with :func:`~odquad_gym.trajectories.validate_trajectory` at reset.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from odquad_gym.faults import FaultPlan, sample_faults
from odquad_gym.mismatch import Mismatch, draw_plant
from odquad_gym.params import ODQuadParams
from odquad_gym.plant import GraspRule, ODQuadPlant, SceneGeometry
from odquad_gym.rotations import rpy_to_matrix
from odquad_gym.trajectories import evaluate, validate_trajectory


@dataclass(frozen=True)
class WindProfile:
    """World-frame force (N) on the platform: a steady wind plus at most one gust."""

    mean: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gust: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gust_start: float = np.inf  # s
    gust_end: float = np.inf  # s

    def gust_active(self, t: float) -> bool:
        return self.gust_start <= t < self.gust_end

    def force(self, t: float) -> np.ndarray:
        if self.gust_active(t):
            return self.mean + self.gust
        return self.mean.copy()


@dataclass
class TaskSample:
    """What a task's own randomization produces."""

    trajectory: Any
    grasp_rule: GraspRule | None = None
    object_mass: float | None = None  # kg
    object_com_offset: np.ndarray | None = None  # m, in the object's frame
    object_position: np.ndarray | None = None  # m, box centre, world


@dataclass
class EpisodeSetup:
    """Everything reset drew for one episode; applying it to a plant reproduces the episode."""

    task: TaskSample
    duration: float  # s
    initial_q: np.ndarray  # (8,)
    initial_qd: np.ndarray  # (8,)
    joint_friction: float  # N m s / rad
    wind: WindProfile
    sensor_seed: int
    faults: FaultPlan = field(default_factory=FaultPlan)
    mismatch: Mismatch | None = None  # the episode's plant differs from the nominal model (odquad_gym.mismatch)

    @property
    def trajectory(self):
        return self.task.trajectory

    @property
    def grasp_rule(self) -> GraspRule | None:
        return self.task.grasp_rule

    def configure_model(self, plant: ODQuadPlant) -> None:
        """Model-level changes, before ``ClosedLoop.reset``: the nominal model back (undoing
        the previous episode's faults), then this episode's joint friction and object."""
        plant.restore_nominal()
        plant.set_joint_friction(self.joint_friction)
        if self.task.object_mass is not None:
            plant.set_object_mass(self.task.object_mass, self.task.object_com_offset)
        if self.mismatch is not None:
            self.mismatch.apply(plant)

    def place_objects(self, plant: ODQuadPlant) -> None:
        """Data-level changes, after ``ClosedLoop.reset`` (which resets the MuJoCo data)."""
        if self.task.object_position is not None:
            plant.set_object_pose(self.task.object_position)


def equilibrium_joints(attitude: np.ndarray, joint_limit: float) -> np.ndarray:
    """Gimbal angles that point the thrust straight up at ``attitude`` (paper eqs. 21–26, docs/model.md §5 step 3)."""
    up = rpy_to_matrix(attitude).T @ np.array([0.0, 0.0, 1.0])
    joints = np.array([np.arctan2(-up[1], up[2]), np.arcsin(np.clip(up[0], -1.0, 1.0))])
    return np.clip(joints, -joint_limit, joint_limit)


def check_tilt(key: str, peak_roll_pitch_deg: np.ndarray, what: str = "") -> None:
    """Roll and pitch the gimbal can hold level thrust at: |phi|, |theta| <= the joint limit.

    With R0 = Rz Ry Rx the thrust-up gimbal angles are alpha = -phi, beta = -theta (docs/model.md
    §5 step 3), so a steady roll or pitch beyond the +-25 deg stops cannot be flown.
    """
    limit = float(np.degrees(ODQuadParams.default().joint_limit))
    peak = np.asarray(peak_roll_pitch_deg, dtype=float)
    if np.any(peak > limit + 1e-9):
        raise ValueError(
            f"{key}: roll/pitch {what}{peak.tolist()} deg is outside the allowed range [0, {limit:g}] deg "
            "(the gimbal holds the thrust vertical only up to its joint limit)"
        )


def offset_draw(rng: np.random.Generator, config: dict) -> np.ndarray:
    """Three initial-offset factors in [-1, 1]: uniform, or ``extreme`` (+-1, the worst case
    of the envelope scenario) from the same draws, so both keep the episode's random stream."""
    draw = rng.uniform(-1.0, 1.0, 3)
    return np.where(draw < 0.0, -1.0, 1.0) if config["initial_offset_sampling"] == "extreme" else draw


def uniform_box(rng: np.random.Generator, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return low + (high - low) * rng.random(len(low))


def horizontal_force(rng: np.random.Generator, magnitude_max: float) -> np.ndarray:
    heading = rng.uniform(-np.pi, np.pi)
    magnitude = magnitude_max * rng.random()
    return magnitude * np.array([np.cos(heading), np.sin(heading), 0.0])


class Task:
    """Base of the tasks; subclasses set ``name`` and ``schema`` and the three hooks."""

    name = "task"
    schema: ClassVar[dict] = {}

    def scene(self, config: dict) -> SceneGeometry:
        return SceneGeometry(with_object=False)

    def default_duration(self, config: dict) -> float:
        raise NotImplementedError

    def check_config(self, config: dict) -> None:
        """Cross-key checks (low <= high ...), after every key passed its own validator."""

    def sample_trajectory(
        self, rng: np.random.Generator, config: dict, params: ODQuadParams, scene: SceneGeometry
    ) -> TaskSample:
        raise NotImplementedError

    def user_sample(self, trajectory, config: dict, params: ODQuadParams, scene: SceneGeometry) -> TaskSample:
        """The task extras around a user trajectory (default: nothing else)."""
        return TaskSample(trajectory)

    def duration(self, config: dict) -> float:
        value = config["episode_duration"]
        return self.default_duration(config) if value is None else value

    def sample_episode(
        self,
        rng: np.random.Generator,
        config: dict,
        params: ODQuadParams,
        scene: SceneGeometry,
        user_trajectory=None,
    ) -> EpisodeSetup:
        """Draw one episode. The order of the draws is part of the v0 definition."""
        duration = self.duration(config)
        if user_trajectory is None:
            sample = self.sample_trajectory(rng, config, params, scene)
        else:
            sample = self.user_sample(user_trajectory, config, params, scene)
        # the look-ahead observation samples the reference past the end, too
        validate_trajectory(sample.trajectory, duration + config["lookahead"])
        start = evaluate(sample.trajectory, 0.0)
        offset_p = config["initial_position_offset"] * offset_draw(rng, config)
        offset_phi = np.radians(config["initial_attitude_offset_deg"]) * offset_draw(rng, config)
        attitude = start.attitude + offset_phi
        initial_q = np.concatenate([start.position + offset_p, attitude, equilibrium_joints(attitude, params.joint_limit)])
        initial_qd = np.concatenate([start.velocity, start.attitude_rate, np.zeros(2)])
        low, high = config["joint_friction_range"]
        friction = float(low + (high - low) * rng.random())
        mean = horizontal_force(rng, config["wind_force_max"])
        gust = horizontal_force(rng, config["gust_force_max"])
        gust_start = float(duration * rng.random())
        has_gust = rng.random() < config["gust_probability"] and config["gust_duration"] > 0
        wind = WindProfile(
            mean,
            gust if has_gust else np.zeros(3),
            gust_start if has_gust else np.inf,
            gust_start + config["gust_duration"] if has_gust else np.inf,
        )
        sensor_seed = int(rng.integers(2**63))
        faults = sample_faults(np.random.default_rng(int(rng.integers(2**63))), config)
        if faults.object_mass is not None and sample.object_mass is not None:
            sample = replace(sample, object_mass=faults.object_mass)
        mismatch = None
        ranges = config["model_mismatch"]
        if ranges.enabled:  # one draw, only when on: with it off the stream is the one without it
            mismatch = draw_plant(np.random.default_rng(int(rng.integers(2**63))), ranges)
        return EpisodeSetup(sample, duration, initial_q, initial_qd, friction, wind, sensor_seed, faults, mismatch)
