"""Reward terms and termination checks, from the TRUE state (``plant.state()``).

Reward at policy step t (every term bounded; weights and scales are config keys):

    position    = w_pos   * exp(-|e_p| / s_pos)                 in [0, w_pos]
    attitude    = w_att   * exp(-|e_att| / s_att)               in [0, w_att]
    joint       = w_joint * exp(-|e_delta| / s_joint)           in [0, w_joint]
    effort      = -w_effort * mean_i(((u_i - u_hover,i) / span_i)^2)   in [-w_effort, 0]
    action_rate = -w_rate * mean_i((a_t,i - a_t-1,i)^2) / 4     in [-w_rate, 0]
    action_size = -w_size * mean_i(a_t,i^2)                     in [-w_size, 0]
    alive       = alive_bonus                                   (every step, also the last)
    termination = -termination_penalty if terminated else 0

e_p = p_d - p (m), e_att = wrap(phi_d - phi) (rad), e_delta = delta_ref - delta (rad,
delta_ref the controller's filtered joint reference), u the applied command averaged
over the policy period, u_hover = [hover thrust x4, 0, 0], span = [max_thrust x4,
max_joint_torque x2]. ``reward == sum(terms.values())`` exactly (same order).

``action_size`` (weight 0 by default) is the size of the action itself: in residual mode
the size of the correction, so a weight > 0 pulls the residual to zero wherever the
controller needs no correction (a nominal plant) while a correction that pays off in
tracking is kept (docs/results.md, "a residual that does no harm").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from odquad_gym.params import ODQuadParams


@dataclass(frozen=True)
class TrueErrors:
    """Tracking errors of the true state at one instant (SI, world frame)."""

    position: np.ndarray  # (3,) m
    attitude: np.ndarray  # (3,) rad, wrapped
    joint: np.ndarray  # (2,) rad
    height: float  # m, platform origin z
    finite: bool
    collision: bool = False  # a vehicle collision geom touches the ground or the table


REWARD_TERMS = ("position", "attitude", "joint", "effort", "action_rate", "action_size", "alive", "termination")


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


# every reason an episode can end with: the plant's own warning first, then the checks
TERMINATION_REASONS = ("plant_instability", *(reason for reason, _ in TERMINATION_CHECKS))


def termination_reason(errors: TrueErrors, config: dict) -> str:
    """The first check that holds, or ``""``."""
    for reason, check in TERMINATION_CHECKS:
        if check(errors, config):
            return reason
    return ""
