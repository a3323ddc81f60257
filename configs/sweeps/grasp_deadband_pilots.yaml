# Issue "learned policies users can load and trust", a residual that does no harm: the residual's dead
# band (env key residual_deadband d: a policy output within +-d is the controller bit for bit, beyond it
# (|a| - d) / (1 - d)). The nominal residual's harm comes from its output moving with the observation
# noise (docs/results.md); inside the band that motion reaches no actuator. One training seed each at
# 300k on the nominal plant, read against the no-harm study's nominal_small_net128 seed 0 (same budget):
#   db02, db02_size10: the default residual_scale 0.1 (the one that corrects a mismatch) with a band of
#     0.2, without and with the action_size reward term 10;
#   small_db01, small_db02: nominal_small_net128 (residual_scale 0.02, action_size 10) with a band of 0.1, 0.2.
# Run: python -m agents.sweep configs/sweeps/grasp_deadband_pilots.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_deadband_pilots --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/grasp_deadband_pilots
seeds: [0]
total_timesteps: 300000                        # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  db02: {env_overrides.residual_deadband: 0.2, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  db02_size10: {env_overrides.residual_deadband: 0.2, env_overrides.reward_action_size_weight: 10.0,
                policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  small_db01: {env_overrides.residual_deadband: 0.1, env_overrides.residual_scale: 0.02,
               env_overrides.reward_action_size_weight: 10.0, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  small_db02: {env_overrides.residual_deadband: 0.2, env_overrides.residual_scale: 0.02,
               env_overrides.reward_action_size_weight: 10.0, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
