# Issue "learned policies users can load and trust", residual under mismatch: PPO's own knobs at the
# issue's largest residual budget. The 1M study's config (study_grasp_mismatch_1m.yaml: -42.3 % position,
# 97 % success) still gains about 7 points per doubling of the budget (300k -23.8 %, 500k -35.1 %,
# 1M -42.3 %), so what -50 % needs at 1M is a more sample-efficient PPO. One factor per config:
#   lr6: a learning rate from 6e-4 (3e-4 in the base), linear to 0 as in the base;
#   epochs20: 20 passes over each rollout (10);
#   gamma995: a 4-s discount horizon (gamma 0.995, 2 s in the base) and gae_lambda 0.98 (0.95);
#   net128: 128x128 policy and value nets (64x64).
# First one training seed per config (this file), then the best config over seeds 0-4 in the same output
# folder (study_grasp_mismatch_net128.yaml: its seed 0 is this file's, done, not trained again).
# Run: python -m agents.sweep configs/sweeps/study_grasp_mismatch_tuning.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mismatch_tuning --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mismatch_tuning
seeds: [0]
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  lr6: {env_overrides.model_mismatch: {enabled: true}, learning_rate: {type: linear, initial: 6.0e-4, final: 0.0}}
  epochs20: {env_overrides.model_mismatch: {enabled: true}, n_epochs: 20}
  gamma995: {env_overrides.model_mismatch: {enabled: true}, gamma: 0.995, gae_lambda: 0.98}
  net128: {env_overrides.model_mismatch: {enabled: true}, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
