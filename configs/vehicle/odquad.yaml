# ODQuad default airframe: an x500-class quadrotor with a two-axis gimbal (docs/model.md; the paper's own values are not published).
# The paper's own values are in its reference [17], not available; these are our choice.
# Body order everywhere: [platform, mobile frame, rotor frame].
mass: [1.10, 0.25, 0.85]                 # kg
com:                                     # m, CoM offset r_i from O in body i's own frame
  - [0.0, 0.0, -0.06]
  - [0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.03]
inertia:                                 # kg m^2, principal inertias about each CoM (diagonal)
  - [0.012, 0.012, 0.010]
  - [0.004, 0.003, 0.006]
  - [0.018, 0.018, 0.034]
arm_length: 0.246                        # m, rotor distance from O2 in the x2-y2 plane
drag_ratio: 0.016                        # m, rotor drag torque / thrust (c = gamma_d / gamma_t)
max_thrust: 12.0                         # N, per rotor
max_joint_torque: 7.0                    # N m, per gimbal servo
joint_limit_deg: 25.0                    # deg, symmetric hard stop on alpha and beta
gravity: 9.81                            # m/s^2
contact_offset: [0.0, 0.0, -0.15]        # m, gripper (contact) point in the platform frame
motor_time_constant: 0.02                # s, rotor thrust first-order lag (plant)
joint_friction: 0.02                     # N m s/rad, viscous gimbal friction (plant only)
