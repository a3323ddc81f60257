# ODQuad-Hover-v0: hold a randomized hover pose (odquad_gym.tasks.hover). Units on every line.
# --- timing
policy_rate_hz: null                     # Hz, policy (action) rate, dividing the 1000 Hz control rate; null: 50 residual, 500 full
episode_duration: 10.0                   # s, episode length (500 policy steps at 50 Hz, 5000 at 500 Hz)
# --- vehicle, controller, sensors
motor_lag: true                          # plant models the 20 ms rotor thrust lag
wrench_compensation: true                # baseline feeds the observer's wrench estimate back
controller: {}                           # overrides of configs/controller/paper.yaml keys, e.g. {allocation: {priority: false}}
sensor_noise:                            # white measurement noise (odquad_gym.sensors.SensorNoise)
  position_std: 0.01                     # m
  attitude_std: 0.01                     # rad
  linear_velocity_std: 0.01              # m/s
  angular_velocity_std: 0.01             # rad/s
  joint_angle_std: 0.001                 # rad
  joint_rate_cutoff_hz: 50.0             # Hz, joint-rate numerical filter cut-off
  dropout_probability: 0.0               # 1, per 1 kHz sample: the mocap pose repeats its last value (fault)
  outlier_probability: 0.0               # 1, per sample: one position axis off by +-outlier_magnitude (fault)
  outlier_magnitude: 0.1                 # m
  pose_latency: 0.0                      # s, motion-capture delay of position, attitude, linear velocity (<= 0.05)
# --- actions
residual_scale: 0.1                      # 1, residual action 1 = 0.1 x (12 N per rotor, 7 N m per servo); (0, 1]
residual_servo_scale: null               # 1, the servos' own residual scale, (0, 1]; null: residual_scale
residual_filter_time_constant: 0.0       # s, first-order low-pass of the residual action, one step per policy period; 0: off
residual_deadband: 0.0                   # 1, dead band of the residual action: |a| <= it is the baseline, beyond it (|a| - d) / (1 - d); [0, 1)
residual_shield_attitude_deg: 0.0        # deg, shield: above this measured attitude-error norm the controller flies alone; 0: off
residual_shield_position: 0.0            # m, shield: the same for the measured position-error norm; 0: off
residual_shield_hold: 1.0                # s, shield: the controller keeps authority this long after the last error above a threshold
# --- observation
lookahead: 0.5                           # s, look-ahead of the reference-offset observation
observation_clip: 10.0                   # 1, normalized observations are clipped to +-this
observation_history: 1                   # policy steps of observations stacked, newest first (1: off)
# --- randomization at reset (uniform draws from env.np_random)
initial_position_offset: 0.05            # m, max |offset| per axis of the initial position from the reference
initial_attitude_offset_deg: 3.0         # deg, max |offset| per roll/pitch/yaw from the reference
initial_offset_sampling: uniform         # uniform in +-max per axis, or extreme: +-max, random sign (worst case)
joint_friction_range: [0.015, 0.025]     # N m s/rad, viscous gimbal friction of the episode (plant only)
sensor_noise_scale_range: [1.0, 1.0]     # 1, every sensor_noise std times a uniform draw per episode
wind_force_max: 0.5                      # N, steady horizontal wind on the platform, magnitude in [0, max]; max <= 20
gust_force_max: 1.0                      # N, horizontal gust magnitude in [0, max], random heading; max <= 20
gust_probability: 0.5                    # 1, chance of one gust per episode
gust_duration: 0.5                       # s, gust length; start uniform over the episode
# --- faults (odquad_gym.faults): off by default; probability per episode, parameters uniform in [low, high]
fault_rotor_probability: 0.0             # 1, chance that one rotor (uniform of 4) loses thrust
fault_rotor_loss_range: [0.1, 0.3]       # 1, fraction of its thrust (and drag torque) lost; within [0, 1]
fault_rotor_start_range: [0.0, 10.0]     # s, onset (first policy step at or after it)
fault_servo_probability: 0.0             # 1, chance that one gimbal servo (alpha or beta) fails
fault_servo_stuck_probability: 0.5       # 1, chance that a failed servo is stuck (joint locked) rather than weak
fault_servo_strength_range: [0.3, 0.7]   # 1, torque fraction a weak servo keeps; within [0, 1]
fault_servo_start_range: [0.0, 10.0]     # s, onset (first policy step at or after it)
# --- model mismatch (odquad_gym.mismatch, docs/mismatch.md): the plant differs from the nominal vehicle the
#     controller and observer know; off by default; each value uniform in [low, high] per episode (per body/rotor/servo)
model_mismatch:
  enabled: false                         # true: draw an episode's plant; false: the nominal plant (v0)
  probability: 1.0                       # 1, chance that an enabled episode draws its plant; else the nominal one
  mass_scale: [0.9, 1.1]                 # 1, each vehicle body's mass (platform, mobile frame, rotor frame)
  inertia_scale: [0.8, 1.2]              # 1, each body's principal inertias, per axis
  com_offset_max: 0.01                   # m, platform CoM shift per axis in [-max, max]; <= 0.05
  thrust_gain: [0.9, 1.1]                # 1, each rotor's thrust and drag torque
  drag_ratio_scale: [0.8, 1.2]           # 1, each rotor's drag-to-thrust ratio c (paper eq. 12)
  rotor_time_constant: [0.01, 0.04]      # s, each rotor's thrust lag (controller's estimate: 0.02); needs motor_lag
  servo_gain: [0.9, 1.1]                 # 1, each gimbal servo's torque
  mocap_latency: [0.0, 0.02]             # s, motion-capture delay (position, attitude, linear velocity); <= 0.05
  linear_drag: [0.0, 1.0]                # N s/m, drag -c v on the platform's translation (world frame)
# --- reward (terms in info["reward_terms"])
reward_position_weight: 1.0              # 1, w_pos of w_pos * exp(-|e_p| / s_pos)
reward_position_scale: 0.1               # m, s_pos
reward_attitude_weight: 0.5              # 1, w_att of w_att * exp(-|e_att| / s_att)
reward_attitude_scale_deg: 5.0           # deg, s_att
reward_joint_weight: 0.25                # 1, w_joint of w_joint * exp(-|e_delta| / s_joint)
reward_joint_scale_deg: 5.0              # deg, s_joint
reward_effort_weight: 0.05               # 1, w_effort of -w_effort * mean(((u - u_hover) / span)^2)
reward_action_rate_weight: 0.05          # 1, w_rate of -w_rate * mean((a_t - a_t-1)^2) / 4
reward_action_size_weight: 0.0           # 1, w_size of -w_size * mean(a_t^2): the residual's size in residual mode
reward_alive_bonus: 0.1                  # 1, per policy step
reward_termination_penalty: 0.0          # 1, subtracted on a terminating step
# --- termination (true state)
max_position_error: 1.0                  # m, |p_d - p| above this ends the episode
max_attitude_error_deg: 45.0             # deg, |wrap(phi_d - phi)| above this ends the episode
min_height: 0.05                         # m, platform origin below this = crash
terminate_on_collision: true             # vehicle body or rotors touching the ground or the table = crash
# --- rendering
render_width: 480                        # px, at most 1280
render_height: 360                       # px, at most 960
render_camera: tracking                  # tracking (follows the vehicle) or fixed
# --- task: hover
hover_position_low: [-0.5, -0.5, 0.8]    # m, hover point drawn uniformly in [low, high]
hover_position_high: [0.5, 0.5, 1.5]     # m
hover_attitude_max_deg: [10.0, 10.0, 180.0]  # deg, hover roll/pitch/yaw uniform in +-this; roll, pitch <= 25 (joint limit)
