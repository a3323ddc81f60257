# Issue "learned policies users can load and trust", residual under mismatch: clip_range 0.05, the next step
# after 0.1 (study_grasp_mismatch_clip01.yaml: -50.6 % on the held-out episodes 1000-1019, -48.0 % on
# 2000-2019; 0.2: -43.7 %), the 128x128 config otherwise, over training seeds 0-4 at 1M, all five at once.
# Run: python -m agents.sweep configs/sweeps/study_grasp_mismatch_clip005.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mismatch_clip005 --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mismatch_clip005
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.4                            # all five trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  clip005: {env_overrides.model_mismatch: {enabled: true}, clip_range: 0.05,
            policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
