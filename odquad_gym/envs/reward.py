"""The reward terms and the termination reasons, from the TRUE state: their names and their spec.

The compiled step kernel (:mod:`odquad_gym.envs.step_kernel`) is their one definition;
``tests/test_vector.py`` holds it equal to a readable oracle of the formulas below.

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

Termination, the first that holds, in :data:`TERMINATION_REASONS` order: ``plant_instability``
(MuJoCo warned during the period), ``non_finite_state`` (a NaN/inf in qpos or qvel), ``crash``
(platform origin below ``min_height``), ``collision`` (a vehicle collision geom touches the ground
or the table, with ``terminate_on_collision``), ``position_error`` (|e_p| > ``max_position_error``),
``attitude_error`` (|e_att| > ``max_attitude_error_deg``). The norms of non-finite errors are inf.
"""

from __future__ import annotations

REWARD_TERMS = ("position", "attitude", "joint", "effort", "action_rate", "action_size", "alive", "termination")

# every reason an episode can end with, in the order they are checked (the module docstring)
TERMINATION_REASONS = ("plant_instability", "non_finite_state", "crash", "collision", "position_error",
                       "attitude_error")
