# Issue "learned policies users can load and trust", residual GraspTransport: pilots of a residual with
# its own, smaller servo scale (residual_servo_scale; the no-harm pilots put the harm in the gimbal),
# 1 training seed x 200k steps each, on the nominal plant and with the default model mismatch.
# Run: python -m agents.sweep configs/sweeps/grasp_servo_scale_pilots.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_servo_scale_pilots --episodes 10 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/grasp_servo_scale_pilots
seeds: [0]                                     # training seeds; every config runs once per seed
total_timesteps: 200000                        # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  nominal_servo002: {env_overrides.residual_servo_scale: 0.02}
  mismatch_servo002: {env_overrides.residual_servo_scale: 0.02, env_overrides.model_mismatch: {enabled: true}}
  nominal_servo002_size10: {env_overrides.residual_servo_scale: 0.02, env_overrides.reward_action_size_weight: 10.0}
  mismatch_servo002_size10: {env_overrides.residual_servo_scale: 0.02, env_overrides.reward_action_size_weight: 10.0,
                             env_overrides.model_mismatch: {enabled: true}}
