# Issue "learned policies users can load and trust", residual under mismatch: the best of the one-seed
# tuning configs at 1M (study_grasp_mismatch_tuning.yaml: 128x128 policy and value nets, the 1M study's
# config otherwise) over training seeds 0-4. For the study, seeds 1-4 were trained here first; seed 0 is the
# tuning study's trial (the same resolved config), its run folder copied into this output, and a second run
# of this file found all five done and wrote the index of the five.
# Run: python -m agents.sweep configs/sweeps/study_grasp_mismatch_net128.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mismatch_net128 --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mismatch_net128
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  net128: {env_overrides.model_mismatch: {enabled: true}, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
