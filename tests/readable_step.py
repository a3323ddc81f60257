"""A readable oracle of the policy step's observation, reward terms and termination.

The package defines each policy-rate quantity once, in the compiled step kernel
(``odquad_gym.envs.step_kernel``), from the spec in the docstrings of ``odquad_gym/envs/reward.py``
and ``observation.py``. This is that spec written out in plain NumPy, one env at a time, so that
``tests/test_vector.py`` can hold the kernel to it; nothing in the package imports it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from odquad_gym.envs.reward import TERMINATION_REASONS
from odquad_gym.params import ODQuadParams
from odquad_gym.rotations import rpy_to_matrix, wrap_angle
from odquad_gym.trajectories import Reference


@dataclass(frozen=True)
class TrueErrors:
    """Tracking errors of the true state at one instant (SI, world frame)."""

    position: np.ndarray  # (3,) m
    attitude: np.ndarray  # (3,) rad, wrapped
    joint: np.ndarray  # (2,) rad
    height: float  # m, platform origin z
    finite: bool
    collision: bool = False  # a vehicle collision geom touches the ground or the table


class RewardFunction:
    def __init__(self, config: dict, params: ODQuadParams) -> None:
        self.w_pos = config["reward_position_weight"]
        self.s_pos = config["reward_position_scale"]
        self.w_att = config["reward_attitude_weight"]
        self.s_att = np.radians(config["reward_attitude_scale_deg"])
        self.w_joint = config["reward_joint_weight"]
        self.s_joint = np.radians(config["reward_joint_scale_deg"])
        self.w_effort = config["reward_effort_weight"]
        self.w_rate = config["reward_action_rate_weight"]
        self.w_size = config["reward_action_size_weight"]
        self.alive = config["reward_alive_bonus"]
        self.termination_penalty = config["reward_termination_penalty"]
        self.hover = params.hover_command
        self.span = params.actuator_upper  # the largest magnitude of each actuator: max thrust, max servo torque

    def terms(
        self,
        errors: TrueErrors,
        mean_applied: np.ndarray,
        action: np.ndarray,
        previous_action: np.ndarray,
        terminated: bool,
    ) -> dict[str, float]:
        effort = np.mean(((mean_applied - self.hover) / self.span) ** 2)
        rate = np.mean((action - previous_action) ** 2) / 4.0
        return {
            "position": float(self.w_pos * np.exp(-_norm(errors.position) / self.s_pos)),
            "attitude": float(self.w_att * np.exp(-_norm(errors.attitude) / self.s_att)),
            "joint": float(self.w_joint * np.exp(-_norm(errors.joint) / self.s_joint)),
            "effort": float(-self.w_effort * min(effort, 1.0)) if np.isfinite(effort) else float(-self.w_effort),
            "action_rate": float(-self.w_rate * rate),
            "action_size": float(-self.w_size * np.mean(action**2)),
            "alive": float(self.alive),
            "termination": float(-self.termination_penalty) if terminated else 0.0,
        }


def _norm(vector: np.ndarray) -> float:
    value = float(np.linalg.norm(vector))
    return value if np.isfinite(value) else np.inf


# Termination: (reason, predicate) in priority order; the first that holds names the end.
TerminationCheck = tuple[str, Callable[[TrueErrors, dict], bool]]

TERMINATION_CHECKS: tuple[TerminationCheck, ...] = (
    ("non_finite_state", lambda e, c: not e.finite),
    ("crash", lambda e, c: e.height < c["min_height"]),
    ("collision", lambda e, c: e.collision and c["terminate_on_collision"]),
    ("position_error", lambda e, c: _norm(e.position) > c["max_position_error"]),
    ("attitude_error", lambda e, c: _norm(e.attitude) > np.radians(c["max_attitude_error_deg"])),
)


def termination_reason(errors: TrueErrors, config: dict) -> str:
    """The first check that holds, or ``""``."""
    for reason, check in TERMINATION_CHECKS:
        if check(errors, config):
            return reason
    return ""


assert TERMINATION_REASONS == ("plant_instability", *(reason for reason, _ in TERMINATION_CHECKS))


def observation_values(
    measurement,
    reference: Reference,
    reference_ahead: Reference,
    joint_reference: np.ndarray,
    wrench_estimate: np.ndarray,
    baseline_normalized: np.ndarray,
    previous_action: np.ndarray,
) -> dict[str, np.ndarray]:
    """Raw (SI) blocks of :func:`default_layout` from measured quantities."""
    q, qd = measurement.q, measurement.qd
    to_platform = rpy_to_matrix(q[3:6]).T
    return {
        "pos_error": to_platform @ (reference.position - q[0:3]),
        "vel_error": to_platform @ (reference.velocity - qd[0:3]),
        "att_error": wrap_angle(reference.attitude - q[3:6]),
        "rate_error": reference.attitude_rate - qd[3:6],
        "roll_pitch": q[3:5],
        "joint_angles": q[6:8],
        "joint_rates": qd[6:8],
        "joint_reference": joint_reference,
        "lookahead_pos": to_platform @ (reference_ahead.position - reference.position),
        "lookahead_att": wrap_angle(reference_ahead.attitude - reference.attitude),
        "wrench_force": to_platform @ wrench_estimate[0:3],
        "wrench_moment": to_platform @ wrench_estimate[3:6],
        "baseline_command": baseline_normalized,
        "previous_action": previous_action,
    }
