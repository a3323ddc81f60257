# Issue "learned policies users can load and trust": the no-harm recipe under mismatch. The dead-band
# config that does no harm on the nominal plant (study_grasp_no_harm_deadband.yaml, db02_size10:
# residual_scale 0.1, residual_deadband 0.2, action_size reward term 10, 128x128 nets) trained on the
# default model mismatch at the mismatch studies' budget, 1M steps, over training seeds 0-4. Read against
# study_grasp_mismatch_net128.yaml (the same nets without band or action_size: -43.7 % position,
# 98 % success), and its policies flown on the nominal plant too (net128 there: +68.7 %).
# Run: python -m agents.sweep configs/sweeps/study_grasp_mismatch_deadband.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mismatch_deadband --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mismatch_deadband
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.4                            # all five trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  mismatch_db02_size10: {env_overrides.model_mismatch: {enabled: true}, env_overrides.residual_deadband: 0.2,
                         env_overrides.reward_action_size_weight: 10.0,
                         policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
