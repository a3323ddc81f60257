"""The paper's hierarchical two-loop model-based controller (§4, §6; docs/model.md §5).

Outer loop: position PID with feedforward -> force f0 on the vehicle -> total thrust
f_z and joint references (alpha_des, beta_des). Inner loop: attitude and joint PID ->
desired generalized forces eta_phi, eta_delta. Allocation: rotor thrusts and servo
torques, saturated. Works on measurements only and imports no simulator: ``model`` is
any object with ``mass_matrix``, ``coriolis_matrix``, ``gravity_vector``,
``rotations``, ``rotational_axes`` and ``params`` (the reference model or the fast one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odquad_gym.control.config import ControllerConfig
from odquad_gym.control.filters import FirstOrderLag, StateVariableDifferentiator
from odquad_gym.rotations import euler_rate_matrix, wrap_angle
from odquad_gym.sensors import Measurement
from odquad_gym.trajectories import Reference


@dataclass
class ActuatorCommand:
    """Rotor thrusts (N, 4) and gimbal servo torques (N m, 2)."""

    thrusts: np.ndarray
    joint_torques: np.ndarray

    def as_vector(self) -> np.ndarray:
        return np.concatenate([self.thrusts, self.joint_torques])

    @classmethod
    def from_vector(cls, vector: np.ndarray) -> ActuatorCommand:
        return cls(np.array(vector[0:4], dtype=float), np.array(vector[4:6], dtype=float))


class TwoLoopController:
    """docs/model.md §5 at a fixed control period ``dt`` (s).

    ``rotor_time_constant`` is the controller's model of the rotor lag (s; default the
    vehicle's nominal one, 0 for a plant without lag): it sets the rotor-lag estimate that
    the loop keeps (:meth:`rotor_lag_model`) and the lead of ``rotor_lag_compensation``.
    """

    def __init__(
        self, model, config: ControllerConfig | None = None, dt: float = 1e-3, rotor_time_constant: float | None = None
    ) -> None:
        self.model = model
        self.params = model.params
        self.config = config if config is not None else ControllerConfig.default()
        self.dt = dt
        cfg = self.config
        self.rotor_time_constant = (
            self.params.motor_time_constant if rotor_time_constant is None else float(rotor_time_constant)
        )
        # the lead g of sigma + g (sigma - x): the estimated rotors x then follow sigma with the target's lag
        self.lag_lead_gain = (
            max(self.rotor_time_constant / cfg.rotor_lag_target - 1.0, 0.0) if cfg.rotor_lag_compensation else 0.0
        )
        # the lag model run on the controller's own thrust commands (advance_lead): what they make
        # now. The lead works on it, not on the applied command, so that a residual passes whole.
        self.lead_state = self.rotor_lag_model()
        # the gains and bounds as 8-vectors in q order, read by the compiled loop too
        self.kp = np.concatenate([cfg.position.kp, cfg.attitude.kp, cfg.joints.kp])
        self.kd = np.concatenate([cfg.position.kd, cfg.attitude.kd, cfg.joints.kd])
        self.ki = np.concatenate([cfg.position.ki, cfg.attitude.ki, cfg.joints.ki])
        self.integral_limit = np.concatenate([
            np.full(3, cfg.integral_limit_position),
            np.full(3, cfg.integral_limit_attitude),
            np.full(2, cfg.integral_limit_joints),
        ])
        self.joint_reference_limit = self.params.joint_limit - cfg.joint_reference_margin
        self.joint_filter = StateVariableDifferentiator(2, cfg.filter_natural_frequency, cfg.filter_damping, dt)
        self._allocation_inverse = self.params.allocation_inverse
        self._actuator_lower, self._actuator_upper = self.params.actuator_lower, self.params.actuator_upper
        self.integral = np.zeros(8)
        # diagnostics of the last step, for logs and observations
        self.joint_reference_raw = np.zeros(2)
        self.joint_reference = np.zeros(2)
        self.force_world = np.zeros(3)
        self.desired_generalized_force = np.zeros(8)
        self.allocation_demand = np.zeros(4)  # N^-1 [f_z; mu2] before saturation
        self.saturated = np.zeros(6, dtype=bool)  # each actuator's demand beyond its limits
        self._started = False

    def rotor_lag_model(self) -> FirstOrderLag:
        """The controller-side rotor-lag estimate of the thrusts acting, which the loop keeps
        (the observer's eta and the lead both need the thrust that acts, not the one commanded)."""
        return FirstOrderLag(4, self.rotor_time_constant, self.dt)

    def reset(self, thrusts: np.ndarray | None = None) -> None:
        """Clear integrators; the joint filter starts at the first step's reference; the
        lead's lag model starts at ``thrusts`` (the rotors' thrusts at reset, default 0)."""
        self.integral[:] = 0.0
        self._started = False
        self.lead_state.reset(np.zeros(4) if thrusts is None else thrusts)

    def compute(
        self,
        reference: Reference,
        measurement: Measurement,
        external_generalized_force: np.ndarray | None = None,
    ) -> ActuatorCommand:
        """One control step. ``external_generalized_force`` is J_C^T h_C estimated (8,)."""
        cfg = self.config
        q, qd = measurement.q, measurement.qd
        compensation = (
            external_generalized_force
            if cfg.wrench_compensation and external_generalized_force is not None
            else np.zeros(8)
        )
        mass = self.model.mass_matrix(q)
        bias = self.model.gravity_vector(q)
        if cfg.coriolis:
            bias = bias + self.model.coriolis_matrix(q, qd) @ qd

        # --- outer loop: position (and attitude feedforward into f0), eq. (18)-(20)
        error = np.empty(8)
        error_rate = np.empty(8)
        error[0:3] = reference.position - q[0:3]
        error[3:6] = wrap_angle(reference.attitude - q[3:6])
        error_rate[0:3] = reference.velocity - qd[0:3]
        error_rate[3:6] = reference.attitude_rate - qd[3:6]
        gamma = np.empty(8)
        gamma[0:3] = reference.acceleration
        gamma[3:6] = reference.attitude_acceleration
        # integrate before using, so each loop sees the same error sample
        self.integral[0:6] += error[0:6] * self.dt
        force = mass[0:3, 0:3] @ self._pid(gamma, error, error_rate, 0, 3) + mass[0:3, 3:6] @ self._pid(
            gamma, error, error_rate, 3, 6
        )
        force += bias[0:3] - compensation[0:3]
        self.force_world = force

        # --- joint references from the force direction, eq. (21)-(26)
        rotation0, _, rotation2 = self.model.rotations(q)
        force_platform = rotation0.T @ force
        thrust_total = float(np.linalg.norm(force))
        safe_thrust = max(thrust_total, 1e-6)
        raw = np.array([
            np.arctan2(-force_platform[1], force_platform[2]),
            np.arcsin(np.clip(force_platform[0] / safe_thrust, -1.0, 1.0)),
        ])
        self.joint_reference_raw = np.clip(raw, -self.joint_reference_limit, self.joint_reference_limit)
        if not self._started:
            self.joint_filter.reset(self.joint_reference_raw)
            self._started = True
        joint_ref, joint_ref_rate, joint_ref_acc = self.joint_filter.update(self.joint_reference_raw)
        self.joint_reference = joint_ref

        # --- inner loop: attitude and joints, eq. (27)-(29)
        error[6:8] = joint_ref - q[6:8]
        error_rate[6:8] = joint_ref_rate - qd[6:8]
        gamma[6:8] = joint_ref_acc
        self.integral[6:8] += error[6:8] * self.dt
        if cfg.anti_windup:
            np.clip(self.integral, -self.integral_limit, self.integral_limit, out=self.integral)
        gamma_full = gamma + self.kd * error_rate + self.kp * error + self.ki * self.integral
        desired = mass @ gamma_full + bias - compensation
        desired[0:3] = force
        self.desired_generalized_force = desired

        # --- allocation, eq. (30)-(31)
        return self.allocate(q, thrust_total, desired[3:6], desired[6:8], rotation2, self.lead_state.value)

    def advance_lead(self, thrusts: np.ndarray) -> None:
        """Advance the lead's lag model by one period with the thrusts that stood for this
        controller: its own command, also when a residual is added (so the residual is not
        cancelled), or the command that replaced it (full actions), whose rotors are the ones there."""
        self.lead_state.update(thrusts)

    def _pid(self, gamma: np.ndarray, error: np.ndarray, error_rate: np.ndarray, start: int, stop: int) -> np.ndarray:
        window = slice(start, stop)
        return (
            gamma[window]
            + self.kd[window] * error_rate[window]
            + self.kp[window] * error[window]
            + self.ki[window] * self.integral[window]
        )

    def allocate(
        self, q: np.ndarray, thrust_total: float, eta_attitude: np.ndarray, eta_joints: np.ndarray,
        rotation2: np.ndarray | None = None, thrusts_acting: np.ndarray | None = None,
    ) -> ActuatorCommand:
        """Paper eqs. (28)-(31): mu_w = T^-T eta_phi; mu2 = R2^T mu_w (eq. 30, without its
        S(r2) f2 term: our moments are about O, see docs/fidelity.md); sigma = N^-1 [f_z; mu2]
        (eq. 31) within [0, max] by priority; tau_c = eta_delta - [x0, y1]^T mu_w (eq. 29)
        with the moment the saturated rotors make.

        ``rotor_lag_compensation`` (a deviation; the paper's rotors have no lag): the rotor
        wrench w = [f_z; mu2] is led by g (w - N x), x the thrusts that the controller's own
        past commands make now (``thrusts_acting``: the nominal lag model run on them), so
        that rotors of the nominal lag tau follow w with the target's lag tau / (1 + g). The
        first-order lag x' = (u - x) / tau with u = x + (1 + g)(sigma - x) gives
        x' = (sigma - x) (1 + g) / tau. A residual added after this step is not led, and
        not cancelled.

        ``allocation_priority`` (a deviation from the paper, which has no saturation): see
        :func:`prioritized_thrusts`. Off: each thrust is clipped on its own, which tilts the
        moment and the thrust with the clip. ``servo_achieved_moment``: the servos react the
        rotor moment that the saturated thrusts really make (without the lead, which the
        lagged rotors do not pass on), so the gimbal loop sees the joint force it asked for;
        off: the commanded one.
        """
        cfg = self.config
        if rotation2 is None:
            rotation2 = self.model.rotations(q)[2]
        moment_world = np.linalg.solve(euler_rate_matrix(q[3:6]).T, eta_attitude)
        wrench_rotor = np.concatenate([[thrust_total], rotation2.T @ moment_world])
        lead = self.lag_lead_gain if thrusts_acting is not None else 0.0
        if lead > 0.0:
            wrench_acting = self.params.allocation_matrix @ thrusts_acting
            wrench_rotor = wrench_rotor + lead * (wrench_rotor - wrench_acting)
        self.allocation_demand = self._allocation_inverse @ wrench_rotor
        demand = self.allocation_demand
        lower, upper = self._actuator_lower, self._actuator_upper
        rotor_beyond = (demand < lower[0:4]) | (demand > upper[0:4])
        if cfg.allocation_priority and rotor_beyond.any():
            thrusts = prioritized_thrusts(self._allocation_inverse, wrench_rotor, self.params.max_thrust)
        else:
            thrusts = demand
        thrusts = np.clip(thrusts, lower[0:4], upper[0:4])
        if cfg.servo_achieved_moment:
            rotor_moment = self.params.allocation_matrix[1:4] @ thrusts
            if lead > 0.0:  # undo the lead: the moment the compensated rotors will make
                rotor_moment = (rotor_moment + lead * wrench_acting[1:4]) / (1.0 + lead)
            moment_world = rotation2 @ rotor_moment
        axes = self.model.rotational_axes(q)
        torques = eta_joints - axes[6:8] @ moment_world
        self.saturated = np.concatenate([rotor_beyond, (torques < lower[4:6]) | (torques > upper[4:6])])
        return ActuatorCommand(thrusts, np.clip(torques, lower[4:6], upper[4:6]))


def largest_step(start: np.ndarray, direction: np.ndarray, upper: float) -> float:
    """The largest k in [0, 1] with start + k direction inside [0, upper] (start is inside)."""
    k = 1.0
    for value, slope in zip(start, direction):
        if slope > 0.0:
            k = min(k, (upper - value) / slope)
        elif slope < 0.0:
            k = min(k, -value / slope)
    return max(k, 0.0)


def prioritized_thrusts(allocation_inverse: np.ndarray, wrench_rotor: np.ndarray, max_thrust: float) -> np.ndarray:
    """Rotor thrusts for [f_z, m_x, m_y, m_z] (rotor frame) inside [0, max_thrust], by priority.

    Used where N^-1 [f_z; mu2] itself is outside the limits. The order is PX4's multicopter
    allocator's with air mode off (``ControlAllocationSequentialDesaturation::mixAirmodeDisabled``):
    roll and pitch first, then the collective thrust, which may only be lowered, and the
    drag (yaw) moment last. Near the thrust limit (a heavy object) the vehicle keeps its
    attitude and gives up climb; the drag channel has the least authority (about +-4 c
    hover thrust, 0.35 N m here) and the vehicle survives a short loss of yaw.

    With p = N^-1 e_fz (thrust per newton of collective, > 0) and t = N^-1 [0, m_x, m_y, 0]:
    roll/pitch get the largest k in [0, 1] for which some collective c in [0, f_z] keeps
    c p + k t inside the limits; c is then the largest such collective; the drag moment
    adds the largest share of its thrusts that still fits.
    """
    per_newton = allocation_inverse[:, 0]
    tilt = allocation_inverse[:, 1:3] @ wrench_rotor[1:3]
    thrust = wrench_rotor[0]
    ratio = tilt / per_newton  # collective each rotor's tilt share stands for
    room = max_thrust / per_newton  # collective that fills each rotor
    k = 1.0
    for i in range(len(ratio)):
        if ratio[i] < 0.0:  # c >= -k ratio_i must fit under the demanded collective
            k = min(k, max(thrust, 0.0) / -ratio[i])
        for j in range(len(ratio)):  # and under every rotor's top: -k ratio_i <= room_j - k ratio_j
            slope = ratio[j] - ratio[i]
            if slope > 0.0:
                k = min(k, room[j] / slope)
    k = max(k, 0.0)
    collective = min(thrust, float(np.min(room - k * ratio)))
    collective = max(collective, float(np.max(-k * ratio)), 0.0)
    thrusts = collective * per_newton + k * tilt
    yaw = allocation_inverse[:, 3] * wrench_rotor[3]
    return thrusts + largest_step(thrusts, yaw, max_thrust) * yaw
