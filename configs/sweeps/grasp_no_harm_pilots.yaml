# The pilots of the no-harm study (docs/results.md, "a residual that does no harm"): one training seed,
# 200k steps, residual PPO on ODQuad-GraspTransport-v0, on the nominal plant and with the default
# mismatch, over the residual's scale (residual_scale), the action_size reward term
# (reward_action_size_weight) and a stronger action_rate term (reward_action_rate_weight).
# Run: python -m agents.sweep configs/sweeps/grasp_no_harm_pilots.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_no_harm_pilots --episodes 10 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml
output: runs/sweeps/grasp_no_harm_pilots
seeds: [0]
total_timesteps: 200000
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  nominal: {}
  nominal_size1: {env_overrides.reward_action_size_weight: 1.0}
  nominal_size10: {env_overrides.reward_action_size_weight: 10.0}
  nominal_rate5: {env_overrides.reward_action_rate_weight: 5.0}
  nominal_scale002: {env_overrides.residual_scale: 0.02}
  nominal_scale002_size10: {env_overrides.residual_scale: 0.02, env_overrides.reward_action_size_weight: 10.0}
  nominal_scale005_size10: {env_overrides.residual_scale: 0.05, env_overrides.reward_action_size_weight: 10.0}
  mismatch: {env_overrides.model_mismatch: {enabled: true}}
  mismatch_rate5: {env_overrides.reward_action_rate_weight: 5.0, env_overrides.model_mismatch: {enabled: true}}
  mismatch_scale002: {env_overrides.residual_scale: 0.02, env_overrides.model_mismatch: {enabled: true}}
  mismatch_scale005_size10: {env_overrides.residual_scale: 0.05, env_overrides.reward_action_size_weight: 10.0,
                             env_overrides.model_mismatch: {enabled: true}}
