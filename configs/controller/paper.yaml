# The paper's two-loop controller (Nigro, Pierri, Caccavale 2021, Table 1) and
# momentum observer (Table 2). Gains are diagonal, ordered x, y, z / phi, theta, psi / alpha, beta.
gains:
  position:
    kp: [25.0, 25.0, 25.0]               # 1/s^2
    kd: [6.3, 6.3, 6.3]                  # 1/s
    ki: [0.025, 0.025, 0.025]            # 1/s^3
  attitude:
    kp: [375.0, 375.0, 125.0]            # 1/s^2
    kd: [25.5, 25.5, 8.5]                # 1/s
    ki: [150.0, 150.0, 50.0]             # 1/s^3
  joints:                                # Table 1: kp 375, kd 25.5; lowered for rotor-lag margin (docs/fidelity.md):
    kp: [300.0, 300.0]                   # 1/s^2, natural frequency 17.3 rad/s (Table 1: 19.4)
    kd: [22.8, 22.8]                     # 1/s, damping ratio 0.66, Table 1's
    ki: [150.0, 150.0]                   # 1/s^3
anti_windup: true                        # clamp the integrators to integral_limit
integral_limit:
  position: 0.5                          # m s
  attitude: 0.05                         # rad s
  joints: 0.05                           # rad s
coriolis: false                          # the paper's simulations neglect C(q, qd) qd
wrench_compensation: true                # feed the observer's estimate back (paper eq. 48)
joint_reference_filter:                  # third-order state-variable filter for alpha_des, beta_des (filters.py)
  natural_frequency: 40.0                # rad/s
  damping: 0.8                           # 1
joint_reference_margin_deg: 1.0          # deg, references saturate this far inside the hard stops
allocation:                              # rotor limits (the paper has none; docs/fidelity.md, a deviation)
  priority: true                         # roll/pitch, then collective thrust (only lowered), then the drag moment, as
                                         # PX4's allocator; false: clip each rotor
  servo_achieved_moment: true            # servos react the moment the saturated rotors make; false: the commanded one
rotor_lag_compensation:                  # lead on the rotor wrench from the nominal lag (a deviation, docs/fidelity.md)
  enabled: true                          # command = x + (tau / target)(sigma - x), x the controller's rotor-lag estimate
  target_time_constant: 0.005            # s, the lag the compensated rotors show (tau: the vehicle's 20 ms)
observer:
  gains: [1000.0, 1000.0, 1000.0, 400.0, 400.0, 35.0, 200.0, 200.0]   # 1/s, K_o (Table 2), ordered as q
  gain_scale: 0.05                       # 1, multiplies every K_o: Table 2 diverges under the paper's noise (docs/fidelity.md)
  coriolis: false                        # the paper's observer neglects C^T qd
  translational_delay: 0.01              # s, translational eta delayed to meet the motion capture's late velocity
                                         # (a deviation, docs/fidelity.md); latency: 0 nominal, 0-20 ms with mismatch
