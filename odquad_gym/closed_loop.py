"""One control period of the whole system, the same for scenarios and environments.

    plant state -> sensor model -> measurement -> observer -> controller (+ correction)
    -> saturation -> plant

The environment decides when the policy acts and what it sees; this module does the
per-step work and nothing else. ``correction`` (residual mode) is added to the
baseline's actuator command; ``command`` (full mode) replaces it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from odquad_gym.control import MomentumObserver, TwoLoopController
from odquad_gym.plant import GraspRule, ODQuadPlant
from odquad_gym.sensors import Measurement, SensorModel, SensorNoise
from odquad_gym.trajectories import Reference, evaluate


@dataclass
class PeriodSummary:
    """What :meth:`ClosedLoop.run` did over several control steps."""

    steps: int  # control steps completed (fewer than asked only when the plant raised)
    applied_mean: np.ndarray  # (6,) mean applied command over the completed steps
    baseline: np.ndarray  # (6,) the controller's command at the last completed step
    applied: np.ndarray  # (6,) what was sent to the plant at the last completed step
    wrench_mean: np.ndarray  # (6,) mean of the observer's h_C estimate over the period's updates
    # (6,) share of the period's control steps in which the baseline's demand for each
    # actuator (4 rotors, 2 servos) was beyond its limits, before saturation
    saturation: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass
class StepRecord:
    time: float
    reference: Reference
    measurement: Measurement
    baseline: np.ndarray  # (6,) the controller's command, saturated
    applied: np.ndarray  # (6,) what was sent to the plant, saturated


class ClosedLoop:
    """Plant + sensors + observer + controller + trajectory at one control period."""

    def __init__(
        self,
        plant: ODQuadPlant,
        controller: TwoLoopController,
        observer: MomentumObserver,
        sensor: SensorModel,
        trajectory,
        grasp_rule: GraspRule | None = None,
        physics_substeps: int = 1,
    ) -> None:
        self.plant = plant
        self.controller = controller
        self.observer = observer
        self.sensor = sensor
        self.trajectory = trajectory
        self.grasp_rule = grasp_rule
        self.physics_substeps = physics_substeps
        self.model = controller.model
        params = plant.params
        self.control_period = plant.timestep * physics_substeps
        self._lower, self._upper = params.actuator_lower, params.actuator_upper
        self._rotor_estimate = controller.rotor_lag_model()
        self.time = 0.0
        self.measurement: Measurement | None = None
        self.grasp_time: float | None = None

    @property
    def actuator_lower(self) -> np.ndarray:
        return self._lower

    @property
    def actuator_upper(self) -> np.ndarray:
        return self._upper

    @property
    def joint_reference(self) -> np.ndarray:
        """The controller's filtered joint reference at the last step (rad, (2,))."""
        return self.controller.joint_reference

    @property
    def joint_reference_raw(self) -> np.ndarray:
        """The unfiltered, clipped joint reference from the force direction (rad, (2,))."""
        return self.controller.joint_reference_raw

    @property
    def wrench_estimate(self) -> np.ndarray:
        """The observer's contact wrench estimate h_C (world frame, (6,))."""
        return self.observer.wrench

    def seed_sensor(self, seed: int) -> None:
        """Give the sensor model fresh generators (the env draws the seed per episode)."""
        self.sensor.reseed(seed)

    def set_sensor_noise(self, noise: SensorNoise) -> None:
        """Change the noise levels and faults (e.g. per episode, before reset)."""
        self.sensor.set_noise(noise)

    @property
    def sensor_noise(self) -> SensorNoise:
        return self.sensor.noise

    def reset(self, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> Measurement:
        """Start at (q, qd), default: at rest at the reference's start, hover thrust."""
        if q is None:
            start = evaluate(self.trajectory, 0.0)
            q = np.concatenate([start.position, start.attitude, np.zeros(2)])
        self.plant.reset(q, qd)
        self.controller.reset(self.plant.applied_thrusts())
        self.observer.reset()
        self._rotor_estimate.reset(self.plant.applied_thrusts())
        self.time = 0.0
        self.grasp_time = None
        true_q, true_qd = self.plant.state()
        self.measurement = self.sensor.reset(true_q, true_qd)
        return self.measurement

    def step(self, correction: np.ndarray | None = None, command: np.ndarray | None = None) -> StepRecord:
        """Advance one control period; returns what happened at its start."""
        reference = evaluate(self.trajectory, self.time)
        measurement = self.measurement
        baseline = self.controller.compute(reference, measurement, self.observer.generalized_estimate).as_vector()
        if command is not None:
            applied = np.clip(command, self._lower, self._upper)
        elif correction is not None:
            applied = np.clip(baseline + correction, self._lower, self._upper)
        else:
            applied = baseline
        self.controller.advance_lead(applied[0:4] if command is not None else baseline[0:4])
        thrusts_acting = self._rotor_estimate.value.copy()
        self._rotor_estimate.update(applied[0:4])
        eta = self.model.generalized_force(measurement.q, thrusts_acting, applied[4:6])
        self.observer.update(measurement, eta)

        self.plant.set_command(applied[0:4], applied[4:6])
        self.plant.step(self.physics_substeps)
        self.time += self.control_period
        if (
            self.grasp_rule is not None
            and self.grasp_time is None
            and self.grasp_rule.allows(self.time, self.plant.gripper_to_object_distance())
        ):
            self.plant.grasp()
            self.grasp_time = self.time
        true_q, true_qd = self.plant.state()
        self.measurement = self.sensor.measure(true_q, true_qd)
        return StepRecord(self.time - self.control_period, reference, measurement, baseline, applied)

    def run(
        self, n_steps: int, correction: np.ndarray | None = None, command: np.ndarray | None = None
    ) -> PeriodSummary:
        """``n_steps`` control steps with the same input; a PlantInstabilityError propagates
        with ``self.last_period`` holding what was completed before it."""
        applied_sum = np.zeros(6)
        wrench_sum = np.zeros(6)
        saturation_sum = np.zeros(6)
        self.last_period = PeriodSummary(0, np.zeros(6), np.zeros(6), np.zeros(6), self.observer.wrench.copy())
        for done in range(1, n_steps + 1):
            record = self.step(correction, command)
            applied_sum += record.applied
            wrench_sum += self.observer.wrench
            saturation_sum += self.controller.saturated
            self.last_period = PeriodSummary(
                done, applied_sum / done, record.baseline, record.applied, wrench_sum / done, saturation_sum / done
            )
        return self.last_period
