# Issue "learned policies users can load and trust", residual under mismatch and no harm: one training
# seed per config at 1M, seed 0 as in study_grasp_mismatch_tuning.yaml (its net128 trial, -48.9 % on seed 0,
# is the reference these pilots are read against). From 64x64 to 128x128 nets gained the most of the
# tuning knobs, so the next steps are:
#   net256: 256x256 policy and value nets under mismatch;
#   net256_gamma995: the same with the 4-s discount horizon (gamma 0.995, gae_lambda 0.98);
#   net128_gamma995: 128x128 nets with the 4-s horizon (alone it was -28.4 % at 64x64);
#   nominal_small_net128_1m: the no-harm study's nominal_small_net128 (300k) trained to 1M.
# Run: python -m agents.sweep configs/sweeps/grasp_mismatch_net_pilots.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_mismatch_net_pilots --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/grasp_mismatch_net_pilots
seeds: [0]
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  net256: {env_overrides.model_mismatch: {enabled: true}, policy_kwargs.net_arch: {pi: [256, 256], vf: [256, 256]}}
  net256_gamma995: {env_overrides.model_mismatch: {enabled: true}, gamma: 0.995, gae_lambda: 0.98,
                    policy_kwargs.net_arch: {pi: [256, 256], vf: [256, 256]}}
  net128_gamma995: {env_overrides.model_mismatch: {enabled: true}, gamma: 0.995, gae_lambda: 0.98,
                    policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  nominal_small_net128_1m: {env_overrides.residual_scale: 0.02, env_overrides.reward_action_size_weight: 10.0,
                            policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
