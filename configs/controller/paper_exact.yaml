# The paper's controller with every departure of configs/controller/paper.yaml switched off
# (Nigro, Pierri, Caccavale 2021: Table 1 gains, Table 2 observer gains, eq. 31 allocation
# without rotor limits or priorities, no rotor-lag compensation). Keys left out keep the
# default file's values: the joint-reference filter, which the paper does not specify, and
# the integral limits. Use: gym.make(id, controller=yaml.safe_load(open(this file))), or
# ControllerConfig.from_yaml(this file); docs/fidelity.md lists each departure.
gains:
  position:
    kp: [25.0, 25.0, 25.0]               # 1/s^2
    kd: [6.3, 6.3, 6.3]                  # 1/s
    ki: [0.025, 0.025, 0.025]            # 1/s^3
  attitude:
    kp: [375.0, 375.0, 125.0]            # 1/s^2
    kd: [25.5, 25.5, 8.5]                # 1/s
    ki: [150.0, 150.0, 50.0]             # 1/s^3
  joints:
    kp: [375.0, 375.0]                   # 1/s^2
    kd: [25.5, 25.5]                     # 1/s
    ki: [150.0, 150.0]                   # 1/s^3
allocation:
  priority: false                        # each rotor clipped on its own (the paper has no limits)
  servo_achieved_moment: false           # servos react the commanded rotor moment
rotor_lag_compensation:
  enabled: false
observer:
  gain_scale: 1.0                        # Table 2 as published
  translational_delay: 0.0               # eta as applied
