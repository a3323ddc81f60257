# Named plants of the test protocol (agents.protocol; `python -m agents.evaluate --condition NAME`).
# Every condition first sets the `neutral` keys (the nominal plant: no mismatch, no faults), then its own:
# a row's plant is its condition's alone, whatever the runs were trained on. Keys an env lacks are dropped
# from `neutral`; a condition that needs one (fault_object_* on Hover) is not applicable there.
neutral:                                 # the configs/env/*.yaml defaults of every plant, disturbance and fault key
  model_mismatch: {enabled: false}
  sensor_noise: {pose_latency: 0.0}      # s, motion capture on time
  wind_force_max: 0.5                    # N, the default steady wind and gusts of the task
  gust_force_max: 1.0                    # N
  gust_probability: 0.5                  # 1
  gust_duration: 0.5                     # s
  fault_rotor_probability: 0.0           # 1, no rotor fault
  fault_rotor_loss_range: [0.1, 0.3]     # 1
  fault_rotor_start_range: [0.0, 10.0]   # s
  fault_servo_probability: 0.0           # 1, no servo fault
  fault_servo_stuck_probability: 0.5     # 1
  fault_servo_strength_range: [0.3, 0.7]  # 1
  fault_servo_start_range: [0.0, 10.0]   # s
  fault_object_probability: 0.0          # 1, no heavier-than-expected object (GraspTransport)
  fault_object_mass_range: [1.0, 1.25]   # kg
conditions:
  nominal: {}                            # the plant the controller knows
  mismatch:                              # the default model_mismatch ranges (docs/mismatch.md)
    model_mismatch: {enabled: true}
  rotor_lag_45ms:                        # the default mismatch with every rotor's lag at 45 ms (nominal 20 ms)
    model_mismatch: {enabled: true, rotor_time_constant: [0.045, 0.045]}
  mocap_30ms:                            # the default mismatch with the motion capture 30 ms late
    model_mismatch: {enabled: true, mocap_latency: [0.03, 0.03]}
  object_1250g:                          # the default mismatch carrying a 1.25 kg object (the carried limit)
    model_mismatch: {enabled: true}
    fault_object_probability: 1.0
    fault_object_mass_range: [1.25, 1.25]
  rotor_fault:                           # the default mismatch with one rotor losing 10-30 % of its thrust
    model_mismatch: {enabled: true}
    fault_rotor_probability: 1.0
    fault_rotor_loss_range: [0.1, 0.3]
